"""``rockiso build --out DIR``: build every FMU of fmu_src/ (or the named ones) into DIR."""
from __future__ import annotations

import argparse
from pathlib import Path

from .params import check_out_folder, folder, whole_number
from ..errors import RockisoError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "build", help="build the FMUs (QzsIsolator.fmu, ...) into a folder",
        description="Build every FMU folder fmu_src/<ModelIdentifier>/ into DIR/<ModelIdentifier>.fmu "
                    "with pythonfmu, with its OSP-IS description DIR/<ModelIdentifier>_OspModelDescription.xml "
                    "beside it (where libcosim looks for it). Builds are cached by the content of their "
                    "sources ($ROCKISO_CACHE, default ~/.cache/rockiso).")
    p.add_argument("--out", type=folder, required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--force", action="store_true", help="rebuild even if the cache holds the build")
    p.add_argument("--fmi", type=whole_number, choices=(2, 3), default=2,
                   help="FMI version: 2 (default, pythonfmu) or 3 (FMI 3.0, pythonfmu3), built from the "
                        "same slaves; an FMI 3.0 set goes in a folder of its own")
    p.add_argument("names", nargs="*", metavar="MODEL",
                   help="model identifiers to build (default: all)")
    p.set_defaults(func=run)


#: the room one FMU takes on disk, with its OSP-IS description: about twice the 0.85-0.96 MB the
#: three measured (FMI 2.0)
FMU_BYTES = 2 << 20


def run(args: argparse.Namespace) -> int:
    # imported here, not at the top: start-up time (the command line imports every command's module)
    from fmpy import read_model_description

    from ..build import build_fmu, check_build_target, fmu_names, is_cached
    from ..errors import BuildError
    from ..files import atomic_write_bytes
    from ..osp import is_own_osp_file, model_description_bytes, model_description_name

    known = fmu_names()
    names = args.names or known
    unknown = [n for n in names if n not in known]
    if unknown:
        raise RockisoError(f"unknown FMU {', '.join(unknown)}: known are {', '.join(known)}")
    check_out_folder(args.out, need=len(names) * FMU_BYTES, what=f"{len(names)} FMUs")
    for name in names:  # nothing of the user's is replaced, and that is known before any build
        try:
            check_build_target(Path(args.out) / f"{name}.fmu")
        except BuildError as exc:
            raise RockisoError(f"--out {args.out}: {exc}") from None
        description = Path(args.out) / f"{name}_OspModelDescription.xml"
        if (description.exists() or description.is_symlink()) and not is_own_osp_file(description):
            raise RockisoError(f"--out {args.out}: {description} exists and is not an OSP model description "
                               f"rockiso wrote; rockiso replaces only its own files: move it or build into "
                               f"another folder")
    for name in names:
        cached = not args.force and is_cached(name, fmi=args.fmi)
        path = build_fmu(name, args.out, force=args.force, fmi=args.fmi)
        md = read_model_description(str(path))
        atomic_write_bytes(path.parent / model_description_name(md), model_description_bytes(md))
        print(f"{path}{'  (cached)' if cached else ''}")
    return 0
