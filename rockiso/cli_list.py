"""``rockiso list``: the scenarios, one line each."""
from __future__ import annotations


def register(subparsers) -> None:
    p = subparsers.add_parser("list", help="list the scenarios, one line each",
                              description="List the scenarios under scenarios/ with their description.")
    p.set_defaults(func=run)


def run(args) -> int:
    from .cosim import DEFAULT_SCENARIO
    from .scenario import list_scenarios, read_scenario

    folders = list_scenarios()
    width = max(len(f.name) for f in folders)
    for folder in folders:
        scn = read_scenario(folder)
        mark = " (default)" if folder.name == DEFAULT_SCENARIO else ""
        print(f"{folder.name:{width}s}  {scn.stop_time:6g} s  {scn.description}{mark}")
    return 0
