"""SSP 1.0 scenarios: the data model, the reader, the writer, value literals and the lookup by name.

============== ============================================================================
model          Scenario, Component, Connector, Parameter, Connection, Unit (no file format)
ssp_format     the SSP vocabulary: namespaces, file names, types and kinds of the subset
values         value literals of the SSP/FMI types, the ``--set`` syntax
reader         read_scenario (folder, .ssd or .ssp), read_parameter_set
writer         scenario_files, write_scenario, portable (parameter files named inside the scenario),
               data_files (the scenario's resources/ files its String parameters name)
archive        the rules for the files a scenario names; checked unpacking of zip archives (.ssp, .fmu)
lookup         the project's scenarios folder, find a scenario by name
============== ============================================================================

This package knows nothing of FMUs' contents; :mod:`rockiso.binding` checks a scenario against the
modelDescriptions of the FMUs it uses.
"""
from .lookup import DEFAULT_SCENARIO, find_scenario, list_scenarios, scenarios_dir
from .model import (BASE_UNITS, Component, Connection, Connector, DataFile, Parameter, Scenario, Unit,
                    in_archive, steps_for)
from .reader import read_parameter_set, read_scenario
from .ssp_format import (FMU_TYPE, KINDS, NS, OSP_ANNOTATION, PARAMETER_SET_NAME, SSD_NAME,
                         TYPES)
from .values import format_value, parse_set, parse_value
from .writer import data_files, portable, scenario_files, write_scenario

__all__ = [
    "DEFAULT_SCENARIO", "find_scenario", "list_scenarios", "scenarios_dir",
    "BASE_UNITS", "Component", "Connection", "Connector", "DataFile", "Parameter", "Scenario", "Unit", "in_archive",
    "steps_for",
    "read_parameter_set", "read_scenario",
    "FMU_TYPE", "KINDS", "NS", "OSP_ANNOTATION", "PARAMETER_SET_NAME", "SSD_NAME", "TYPES",
    "format_value", "parse_set", "parse_value",
    "data_files", "portable", "scenario_files", "write_scenario",
]
