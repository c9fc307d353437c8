"""The ``rockiso`` command line: a thin argparse layer over the API.

Each command lives in its own module ``rockiso/cli/<name>.py`` exposing ``register(subparsers)``,
which adds one sub-parser whose ``func(args) -> int`` does the work. Errors meant for the user are
raised as :class:`rockiso.errors.RockisoError` and printed as one line with a non-zero exit.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import warnings

from .. import signals
from ..errors import RockisoError, RockisoWarning
from ..models.validation import ParameterError
from ..files import check_temp_dir, remove_live_temporaries
from ..version import __version__

INTERRUPTED = 130  # the exit code after Ctrl-C (128 + SIGINT)

# Order is the order shown by --help.
COMMAND_MODULES = (
    "rockiso.cli.statics",
    "rockiso.cli.simulate",
    "rockiso.cli.paper",
    "rockiso.cli.build",
    "rockiso.cli.run",
    "rockiso.cli.sweep",
    "rockiso.cli.assess",
    "rockiso.cli.design",
    "rockiso.cli.operability",
    "rockiso.cli.frf",
    "rockiso.cli.linear",
    "rockiso.cli.calibrate",
    "rockiso.cli.export",
    "rockiso.cli.list",
)


class OneLineErrorParser(argparse.ArgumentParser):
    """Usage errors as one line (the full usage is one --help away)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="rockiso",
        description="QZS rocking isolator: physics, FMUs, SSP scenarios and co-simulation.",
    )
    parser.add_argument("--version", action="version", version=f"rockiso {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineErrorParser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None, *, keep_signal_handlers: bool = False) -> int:
    """Run one command; its exit code. SIGINT and SIGTERM stop it cleanly (rockiso.signals: the
    first one stops the command, later ones are ignored while it cleans up): 130 and 143. The
    previous signal handlers are back on return, unless ``keep_signal_handlers`` (the console
    command, which exits right after: a late Ctrl-C must not interrupt its exit)."""
    restore = signals.install()  # first: a Ctrl-C while the command modules load is handled too
    # imported after that, not at the top: it loads most of rockiso (0.3 s), and this module is
    # what the console command imports before main() runs
    from ..provenance import record_command_line

    record_command_line(["rockiso", *(sys.argv[1:] if argv is None else argv)])
    try:
        try:
            args = build_parser().parse_args(argv)
        except KeyboardInterrupt:
            return _interrupted(_command_named(argv))
        return _run(args)
    finally:
        if not keep_signal_handlers:
            restore()


#: the commands that write no file, not even a temporary one: the others check $TMPDIR up front
WRITES_NOTHING = ("statics", "simulate", "list")


def _run(args) -> int:
    try:
        if args.command not in WRITES_NOTHING:
            check_temp_dir()
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warnings(args.command, warnings.showwarning)
            return int(args.func(args) or 0)
    except (RockisoError, ParameterError) as exc:
        if signals.received() is not None:  # the error is the interruption's consequence
            return _interrupted(args.command)
        print(f"rockiso {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # a batch's SweepInterrupted says what it kept
        return _interrupted(args.command, getattr(exc, "message", None))
    except BrokenPipeError:
        # the reader went away (rockiso list | head): not an error of ours; silence the final flush
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        # the environment, not the input: a full disk, a read-only folder (one line, no traceback)
        where = f": {exc.filename}" if exc.filename else ""
        print(f"rockiso {args.command}: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


def _command_named(argv) -> str | None:
    """The command the arguments name (before they are parsed), or None."""
    args = sys.argv[1:] if argv is None else argv
    names = {m.rsplit(".", 1)[1] for m in COMMAND_MODULES}
    return next((a for a in args if a in names), None)


def _interrupted(command: str | None, message: str | None = None) -> int:
    """The one line and the exit code of a command stopped by SIGINT (130) or SIGTERM (143), for
    every command alike; ``message`` (a batch's: what it kept) replaces the bare word."""
    sig = signals.received() or signal.SIGINT
    what = "terminated" if sig == signal.SIGTERM else "interrupted"
    if message:
        what = message if sig != signal.SIGTERM else message.replace("interrupted:", "terminated:", 1)
    print(f"rockiso {command}: {what}" if command else f"rockiso: {what}", file=sys.stderr)
    return signals.EXIT_CODES.get(sig, INTERRUPTED)


def _one_line_warnings(command: str, show):
    """warnings.showwarning that prints rockiso's own warnings as one line on stderr (no file name,
    no source line); other libraries' warnings go to ``show`` as usual."""
    def showwarning(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, RockisoWarning):
            print(f"rockiso {command}: warning: {message}", file=sys.stderr)
        else:
            show(message, category, filename, lineno, file, line)
    return showwarning


def console() -> None:
    """The ``rockiso`` console command: :func:`main`, then exit with its code.

    After Ctrl-C (or SIGTERM) it leaves without the interpreter's finalization: once a libcosim run
    was cut short, tearing down libcosim's and pythonfmu's objects at exit corrupted the heap now and
    then ("corrupted double-linked list", 2 runs in 16). Everything the command owned is released by
    then (the engines free their FMUs and remove their temporary folders on the way out; whatever a
    ``finally`` did not reach is removed here, rockiso.files.remove_live_temporaries).
    """
    code = main(keep_signal_handlers=True)
    if code in signals.EXIT_CODES.values():
        remove_live_temporaries()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    console()
