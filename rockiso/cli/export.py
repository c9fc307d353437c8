"""``rockiso export``: write a scenario as a self-contained .ssp (FMUs inside)."""
from __future__ import annotations

from pathlib import Path

from .params import case_scenario, folder, whole_number
from ..errors import RockisoError


def register(subparsers) -> None:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from .run import add_scenario_options
    p = subparsers.add_parser(
        "export", help="export a scenario as a self-contained .ssp with the FMUs inside",
        description="Write SCENARIO (with any --set/--stop-time/--step applied) as an SSP 1.0 archive "
                    "that other SSP tools (libcosim, OMSimulator, Ecos) can open.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario name, folder or .ssp")
    p.add_argument("--out", type=folder, required=True, metavar="FILE.ssp|DIR",
                   help="the .ssp file to write (--format ssp), or the folder (--format osp)")
    p.add_argument("--format", choices=("ssp", "osp"), default="ssp",
                   help="ssp (default): an SSP 1.0 archive; osp: a folder with OspSystemStructure.xml, "
                        "the FMUs and their <Model>_OspModelDescription.xml (OSP-IS), for libcosim")
    p.add_argument("--fmi", type=whole_number, choices=(2, 3), default=2,
                   help="the FMI version of the FMUs put inside: 2 (default) or 3 (the FMI 3.0 builds, "
                        "--format ssp only; rockiso run runs such an .ssp with the fmpy engine)")
    add_scenario_options(p)
    p.set_defaults(func=run)


def exported_bytes(bound) -> int:
    """What an export of ``bound`` takes: its FMUs' files (stored whole: an FMU is a zip already)
    and 1 MiB for the scenario's own files (16-26 kB measured)."""
    return sum(Path(c.fmu).stat().st_size for c in bound.components) + (1 << 20)


def run(args) -> int:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..files import check_writable_folder
    from ..run import prepare
    from ..export import check_ssp_target, write_ssp

    out = Path(args.out)
    if args.format == "osp":
        if args.fmi == 3:
            raise RockisoError("--fmi 3 --format osp: libcosim (OSP's engine) runs FMI 2.0 FMUs only; "
                               "--fmi 3 exports an .ssp")
        return _run_osp(args, out)
    if out.suffix != ".ssp":
        raise RockisoError(f"--out {out}: the file name must end in .ssp")
    check_ssp_target(out)
    check_writable_folder(out.parent, f"--out {out}")
    fmus = None
    if args.fmi == 3:
        from ..build import built_fmus

        fmus = built_fmus(args.fmu_dir, fmi=3)
    bound = prepare(case_scenario(args.scenario, args.rao), stop_time=args.stop_time, step=args.step,
                    sets=args.set, fmus=fmus, fmu_dir=args.fmu_dir)
    check_writable_folder(out.parent, f"--out {out}", exported_bytes(bound), "the archive and its FMUs")
    try:
        write_ssp(bound, out)
    except OSError as exc:
        raise RockisoError(f"--out {out}: cannot write the archive: {exc.strerror or exc}") from None
    print(f"wrote {out} ({bound.scenario.name}: {', '.join(c.name for c in bound.components)})")
    return 0


def _run_osp(args, out: Path) -> int:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from ..files import check_writable_folder
    from ..osp import check_osp_folder, write_osp_folder
    from ..run import prepare

    if out.suffix == ".ssp":
        raise RockisoError(f"--out {out}: --format osp writes a folder, not an .ssp file")
    check_osp_folder(out)
    check_writable_folder(out.parent, f"--out {out}")
    bound = prepare(case_scenario(args.scenario, args.rao), stop_time=args.stop_time, step=args.step,
                    sets=args.set, fmu_dir=args.fmu_dir)
    check_writable_folder(out.parent, f"--out {out}", exported_bytes(bound), "the folder and its FMUs")
    try:
        write_osp_folder(bound, out)
    except OSError as exc:
        raise RockisoError(f"--out {out}: cannot write the folder: {exc.strerror or exc}") from None
    print(f"wrote {out}/OspSystemStructure.xml ({bound.scenario.name}: "
          f"{', '.join(c.name for c in bound.components)})")
    return 0
