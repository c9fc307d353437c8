"""``rockiso export``: write a scenario as a self-contained .ssp (FMUs inside)."""
from __future__ import annotations

from pathlib import Path

from ..errors import RockisoError


def register(subparsers) -> None:
    from .run import add_scenario_options
    p = subparsers.add_parser(
        "export", help="export a scenario as a self-contained .ssp with the FMUs inside",
        description="Write SCENARIO (with any --set/--stop-time/--step applied) as an SSP 1.0 archive "
                    "that other SSP tools (libcosim, OMSimulator, Ecos) can open.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario name, folder or .ssp")
    p.add_argument("--out", required=True, metavar="FILE.ssp|DIR",
                   help="the .ssp file to write (--format ssp), or the folder (--format osp)")
    p.add_argument("--format", choices=("ssp", "osp"), default="ssp",
                   help="ssp (default): an SSP 1.0 archive; osp: a folder with OspSystemStructure.xml, "
                        "the FMUs and their <Model>_OspModelDescription.xml (OSP-IS), for libcosim")
    add_scenario_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files import check_writable_folder
    from ..run import prepare
    from ..export import write_ssp

    out = Path(args.out)
    if args.format == "osp":
        return _run_osp(args, out)
    if out.suffix != ".ssp":
        raise RockisoError(f"--out {out}: the file name must end in .ssp")
    if out.is_dir():
        raise RockisoError(f"--out {out}: is a folder")
    check_writable_folder(out.parent, f"--out {out}")
    bound = prepare(args.scenario, stop_time=args.stop_time, step=args.step, sets=args.set,
                    fmu_dir=args.fmu_dir)
    try:
        write_ssp(bound, out)
    except OSError as exc:
        raise RockisoError(f"--out {out}: cannot write the archive: {exc.strerror or exc}") from None
    print(f"wrote {out} ({bound.scenario.name}: {', '.join(c.name for c in bound.components)})")
    return 0


def _run_osp(args, out: Path) -> int:
    from ..files import check_writable_folder
    from ..osp import write_osp_folder
    from ..run import prepare

    if out.suffix == ".ssp":
        raise RockisoError(f"--out {out}: --format osp writes a folder, not an .ssp file")
    check_writable_folder(out.parent, f"--out {out}")
    bound = prepare(args.scenario, stop_time=args.stop_time, step=args.step, sets=args.set,
                    fmu_dir=args.fmu_dir)
    try:
        write_osp_folder(bound, out)
    except OSError as exc:
        raise RockisoError(f"--out {out}: cannot write the folder: {exc.strerror or exc}") from None
    print(f"wrote {out}/OspSystemStructure.xml ({bound.scenario.name}: "
          f"{', '.join(c.name for c in bound.components)})")
    return 0
