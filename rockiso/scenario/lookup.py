"""Find scenarios by name: the project's ``scenarios/`` folder and what ``rockiso list`` shows."""
from __future__ import annotations

import os
from pathlib import Path

from ..errors import RockisoError
from .ssp_format import SSD_NAME

__all__ = ["DEFAULT_SCENARIO", "scenarios_dir", "list_scenarios", "find_scenario"]

#: The scenario ``rockiso run`` runs when none is named.
DEFAULT_SCENARIO = "sea-state-5"


def scenarios_dir() -> Path:
    """The folder holding the project's scenarios.

    ``$ROCKISO_SCENARIOS`` if set; else ``scenarios/`` of the repository checkout this package was
    imported from; else the copy shipped inside the package (``rockiso/scenarios``) if any.
    """
    env = os.environ.get("ROCKISO_SCENARIOS")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent.parent  # the rockiso package
    for cand in (here.parent / "scenarios", here / "scenarios"):
        if cand.is_dir() and any(cand.glob(f"*/{SSD_NAME}")):
            return cand
    raise RockisoError(f"cannot find the scenarios folder: looked for {here.parent / 'scenarios'} (a "
                       f"repository checkout) and {here / 'scenarios'}; set ROCKISO_SCENARIOS or pass a "
                       f"scenario folder or .ssp path")


def list_scenarios() -> list[Path]:
    return sorted(p.parent for p in scenarios_dir().glob(f"*/{SSD_NAME}"))


def find_scenario(spec: str) -> Path:
    """A scenario name under scenarios/, or a path to a folder, .ssd or .ssp."""
    p = Path(spec)
    if p.exists() or os.sep in spec or spec.endswith((".ssp", ".ssd")):
        return p
    base = scenarios_dir()
    cand = base / spec
    if (cand / SSD_NAME).is_file():
        return cand
    names = ", ".join(x.name for x in list_scenarios())
    raise RockisoError(f"unknown scenario '{spec}': not a folder or .ssp, and not one of {names} "
                       f"(in {base})")
