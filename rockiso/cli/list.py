"""``rockiso list``: the scenarios, one line each."""
from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser("list", help="list the scenarios, one line each",
                              description="List the scenarios under scenarios/ with their description.")
    p.set_defaults(func=run)


def run(args) -> int:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    import sys

    from ..errors import RockisoError
    from ..scenario import DEFAULT_SCENARIO, list_scenarios, read_scenario, scenarios_dir

    folders = list_scenarios()
    if not folders:
        raise RockisoError(f"no scenarios in {scenarios_dir()} (no */SystemStructure.ssd)")
    width = max(len(f.name) for f in folders)
    broken = 0
    for folder in folders:
        try:
            scn = read_scenario(folder)
        except RockisoError as exc:  # one bad scenario does not hide the others
            print(f"{folder.name:{width}s}  {'?':>6s}    (unreadable: the error is on stderr)")
            print(f"rockiso list: error: {exc}", file=sys.stderr)
            broken += 1
            continue
        mark = " (default)" if folder.name == DEFAULT_SCENARIO else ""
        print(f"{folder.name:{width}s}  {scn.stop_time:6g} s  {scn.description}{mark}")
    return 2 if broken else 0
