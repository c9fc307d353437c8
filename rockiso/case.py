"""The user's own case on top of a scenario: their ship's roll RAO from any file (``--rao FILE``),
checked before anything runs, and the case's own name.

A scenario is a template: a user copies one (or names a bundled one) and states what is theirs. The
ship's roll RAO is a file anywhere (an absolute path, or relative to the working folder, never to an
internal folder): :func:`with_rao` returns a copy of the scenario whose sea (the SeaWave component)
reads it (``roll_model = 2``, ``rao_file`` its plain name), carrying the file in
:attr:`~rockiso.scenario.Scenario.data`; the binding builds the SeaWave FMU with it in its
``resources/`` (as it does for a table in the scenario's own ``resources/``), an export or a sweep's
workers get it inside that FMU, and a scenario written out (``write_scenario``: ``rockiso design``'s
``scenario/``) gets it in its ``resources/``.

Formats (:func:`read_rao`): the CSV of :mod:`rockiso.models.rao_table` (its header declares the
units: rad/m or deg/m, rad/s, Hz or s), and a Capytaine NetCDF dataset (``.nc``; the optional ``rao``
extra), whose roll RAO Capytaine's own post-processing computes (:func:`read_capytaine_rao`) and
which is carried as that CSV.

:func:`check_tables` reads every table a bound scenario's seas use, on the host, with the sea's
parameters after ``--set``: a table that cannot be used is refused before any FMU runs, in one line
naming the file as the user knows it (their ``--rao`` path, or the scenario's ``resources/``
folder), never the FMU's unpacked copy.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from .errors import RockisoError
from .models.rao_table import (RaoBandError, RaoTable, RaoTableError, check_plausible, format_rao_csv,
                               read_rao_csv)
from .files import atomic_write_bytes
from .models.qzs_params import ConflictError, IsolatorParameters, StartValueError, resolve
from .models.sea_wave import IrregularSea, SeaWaveParameters
from .models.validation import ParameterError, parameter_names
from .paths import cache_root
from .scenario import Connector, DataFile, Parameter, Scenario, list_scenarios, parse_value
from .scenario.archive import safe_file_name

__all__ = ["RAO_OPTION", "NETCDF_SUFFIXES", "SEA_MODEL", "ISOLATOR_MODEL", "read_rao", "read_capytaine_rao",
           "with_rao", "sea_components", "check_tables", "rao_table", "isolator_parameters",
           "check_isolators", "case_name"]

#: The command-line option (named in messages about the file it gives).
RAO_OPTION = "--rao"
#: File names read as a Capytaine dataset (NetCDF); any other as the CSV.
NETCDF_SUFFIXES = (".nc", ".nc4", ".netcdf")
#: The model identifier of the project's sea, the FMU whose ``rao_file`` reads a table.
SEA_MODEL = "SeaWave"
#: The model identifier of the project's isolator.
ISOLATOR_MODEL = "QzsIsolator"
#: The degree of freedom of a Capytaine dataset that is the ship's roll.
CAPYTAINE_ROLL = "Roll"


def read_rao(path: str | os.PathLike, shown: str | None = None, name: str = RAO_OPTION) -> RaoTable:
    """The roll RAO table of the file ``path``: a Capytaine NetCDF dataset (``.nc``) or the CSV,
    checked (:func:`rockiso.models.rao_table.read_rao_csv`: units, grid, plausibility). ``shown``
    (default the path) and ``name`` are what messages name."""
    path = Path(path)
    shown = str(path) if shown is None else shown
    if path.suffix.lower() in NETCDF_SUFFIXES:
        return read_capytaine_rao(path, shown, name)
    return read_rao_csv(path, name, shown)


def read_capytaine_rao(path: str | os.PathLike, shown: str | None = None,
                       name: str = RAO_OPTION) -> RaoTable:
    """The roll RAO of a Capytaine dataset saved as NetCDF (``capytaine.export_dataset``), computed
    by Capytaine's own post-processing (``capytaine.post_pro.rao``) from its added mass, radiation
    damping, excitation force, inertia matrix and hydrostatic stiffness, with the dataset's
    ``dissipation`` and ``stiffness`` matrices (influenced_dof x radiating_dof) where it has them (a
    hull's viscous roll damping, a mooring). Headings are its ``wave_direction`` in degrees; the
    phase follows the table's convention (Capytaine's amplitudes are x(t) = Re(X e^{-i w t}), the
    table's A cos(w t + phase): phase = -arg X)."""
    path = Path(path)
    shown = str(path) if shown is None else shown

    def bad(why: str) -> RaoTableError:
        return RaoTableError(name, shown, why)

    try:  # lazy: an optional extra, and about a second to import
        import capytaine as cpt
        import xarray as xr
    except ImportError:
        raise bad("is a NetCDF dataset, which needs Capytaine: pip install 'rockiso[rao]' (or give the "
                  "RAO as a CSV table)") from None
    if not path.is_file():
        raise bad("no such file")
    try:
        with xr.open_dataset(path) as raw:
            ds = cpt.io.xarray.merge_complex_values(raw.load())
    except (OSError, ValueError, TypeError, KeyError, RuntimeError) as exc:
        raise bad(f"cannot be read as a NetCDF dataset ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                  f"valid is a dataset Capytaine saved (capytaine.export_dataset)") from None
    missing = [v for v in ("added_mass", "radiation_damping", "excitation_force", "inertia_matrix",
                           "hydrostatic_stiffness") if v not in ds]
    if missing:
        raise bad(f"the dataset has no {', '.join(missing)}: Capytaine's RAO needs them (fill_dataset with "
                  f"hydrostatics, a body with a mass and a hydrostatic stiffness)")
    dofs = [str(d) for d in np.atleast_1d(ds["radiating_dof"].values)]
    if CAPYTAINE_ROLL not in dofs:
        raise bad(f"the dataset's degrees of freedom are {', '.join(dofs)}: it has no {CAPYTAINE_ROLL}")
    speed = ds.coords.get("forward_speed")
    if speed is not None and np.any(np.asarray(speed.values, dtype=float) != 0.0):
        raise bad("the dataset has a forward speed: the table is the RAO at zero speed (encounter "
                  "frequencies are not supported)")
    extra = {k: ds[k] for k in ("dissipation", "stiffness") if k in ds}
    try:
        rao = cpt.post_pro.rao(ds, **extra).sel(radiating_dof=CAPYTAINE_ROLL)
    except (ValueError, KeyError, AttributeError, np.linalg.LinAlgError) as exc:
        raise bad(f"Capytaine's RAO could not be computed from it ({type(exc).__name__}: {exc})") from None
    rao = rao.squeeze(drop=True)
    if "omega" not in rao.dims:
        raise bad("the dataset has one frequency: valid is at least 2")
    if "wave_direction" not in rao.dims:
        rao = rao.expand_dims(wave_direction=np.atleast_1d(ds["wave_direction"].values))
    if set(rao.dims) != {"omega", "wave_direction"}:
        raise bad(f"its RAO depends on {', '.join(d for d in rao.dims if d not in ('omega', 'wave_direction'))} "
                  f"besides the frequency and the heading: valid is one body, one water depth")
    rao = rao.sortby("omega").sortby("wave_direction")
    omega = np.asarray(rao["omega"].values, dtype=float)
    heading = np.degrees(np.asarray(rao["wave_direction"].values, dtype=float))
    values = np.conj(rao.transpose("wave_direction", "omega").values)  # e^{-iwt} -> A cos(wt + phase)
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(omega)) and np.all(omega > 0)):
        raise bad("its RAO or its frequencies are not all finite and positive")
    if len(np.unique(omega)) != len(omega) or len(np.unique(heading)) != len(heading):
        raise bad("a frequency or a heading is given twice")
    table = RaoTable.from_complex(omega, heading, values, shown, name)
    check_plausible(table)
    return table


def _converted(table: RaoTable, source: Path, name: str) -> Path:
    """The CSV of a table read from another format, kept in the cache by its content (it is what
    the FMU reads; messages name the user's file)."""
    import capytaine as cpt  # only converted tables come from Capytaine

    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    text = format_rao_csv(table, [f"Roll RAO converted by rockiso from {source.name} (sha256 {digest}) "
                                  f"with Capytaine {cpt.__version__}'s post_pro.rao",
                                  "roll = A cos(w t + phase) per metre of wave amplitude; heading = "
                                  "Capytaine's wave_direction in degrees"], digits=17)
    folder = cache_root() / "rao" / hashlib.sha256(text.encode()).hexdigest()[:16]
    out = folder / name
    if not out.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(out, text.encode())
    return out


def sea_components(scn: Scenario) -> list[str]:
    """The components of ``scn`` whose FMU is the project's sea (SeaWave)."""
    return [c.name for c in scn.components if c.model_identifier == SEA_MODEL]


def with_rao(scenario: Scenario, path: str | os.PathLike, component: str | None = None) -> Scenario:
    """A copy of ``scenario`` whose sea reads the roll RAO of the file ``path`` (any folder; relative
    to the working folder): its SeaWave component (``component``, or the scenario's only one) gets
    ``roll_model = 2`` and ``rao_file`` = the file's plain name, and the scenario carries the file
    (:attr:`Scenario.data`; a Capytaine dataset as the CSV of its RAO). The table is read and checked
    here (format, units, plausibility); against the sea's band once bound (:func:`check_tables`)."""
    shown = os.fspath(path)
    if scenario.is_archive:
        raise RockisoError(f"{RAO_OPTION} {shown}: {scenario.origin} is an .ssp, whose FMUs carry their "
                           f"own tables; give the scenario's folder, or export it again with {RAO_OPTION}")
    seas = sea_components(scenario)
    if component is None:
        if len(seas) != 1:
            raise RockisoError(f"{RAO_OPTION} {shown}: scenario '{scenario.name}' has "
                               f"{'no' if not seas else len(seas)} {SEA_MODEL} component"
                               f"{'s' if len(seas) > 1 else ''} ({', '.join(seas) or 'none'}); valid is "
                               f"a scenario with one sea")
        component = seas[0]
    elif component not in seas:
        raise RockisoError(f"{RAO_OPTION} {shown}: component '{component}' is not a {SEA_MODEL}; the "
                           f"seas are {', '.join(seas) or 'none'}")
    file = Path(path).expanduser()
    try:  # an OS error on the user's name (too long, a NUL) is one line naming the option
        kind = "file" if file.is_file() else "folder" if file.is_dir() else "other" if file.exists() else None
    except (OSError, ValueError) as exc:
        raise RockisoError(f"{RAO_OPTION} {shown if len(shown) <= 80 else shown[:60] + '...'}: cannot be looked up "
                           f"({getattr(exc, 'strerror', None) or exc}); valid is a roll RAO table file") from None
    if kind != "file":
        why = {"folder": "is a folder", "other": "is not a regular file (a device, a pipe?)"}.get(kind, "no such file")
        raise RockisoError(f"{RAO_OPTION} {shown}: {why} (a path relative to the working folder "
                           f"{Path.cwd()}, or absolute)")
    table = read_rao(file, shown)
    file = file.resolve()
    if file.suffix.lower() in NETCDF_SUFFIXES:
        name = safe_file_name(file.stem, "roll_rao") + ".csv"
        carried = _converted(table, file, name)
    else:
        name = safe_file_name(file.name, "roll_rao.csv")
        carried = file
    comp = scenario.component(component)
    mode = comp.parameters.get("mode")
    if mode is not None and mode.value != 3:
        raise RockisoError(f"{RAO_OPTION} {shown}: component '{component}' is not an irregular sea "
                           f"({component}.mode = {mode.value}); a ship's RAO is the roll of mode 3")
    new = scenario.copy()
    comp = new.component(component)
    for pname, ptype, value in (("roll_model", "Integer", 2), ("rao_file", "String", name)):
        comp.parameters[pname] = Parameter(pname, ptype, value, origin=f"{RAO_OPTION} {shown}")
        if comp.connector(pname) is None:
            comp.connectors.append(Connector(pname, "parameter", ptype))
    if comp.parameter_file is None:
        comp.parameter_file = comp.ssv_path
    new.data = {**scenario.data, name: DataFile(carried, shown)}
    return new


def _value(bc, name: str):
    """``bc``'s value of parameter ``name``: the scenario's (or --set's), else the FMU's start."""
    p = bc.component.parameters.get(name)
    if p is not None:
        return p.value
    v = bc.variables.get(name)
    if v is None or v.start is None:
        return None
    return parse_value(v.type, str(v.start))


def _table_file(scn: Scenario, comp: str, value: str) -> tuple[Path, str] | None:
    """(file, as shown) of the table ``rao_file = value`` of component ``comp``, or None where the
    FMU carries it (an .ssp); RockisoError naming the scenario's resources folder if it is absent."""
    if value in scn.data:
        d = scn.data[value]
        return Path(d.path), d.shown
    if scn.is_archive or scn.root is None:
        return None
    folder = Path(scn.root) / "resources"
    where = f"the scenario's resources folder {folder}"
    if "/" in value or "\\" in value or value in ("", ".", ".."):
        raise RockisoError(f"component '{comp}': rao_file = {value!r}: valid is the plain name of a file in "
                           f"{where}, or {RAO_OPTION} FILE")
    path = folder / value
    if not path.is_file():
        raise RockisoError(f"component '{comp}': rao_file = {value!r}: no such file in {where}; valid is a "
                           f"roll RAO table there, or {RAO_OPTION} FILE from any folder")
    return path, str(path)


def _sea_values(bc) -> dict:
    out = {}
    for n in parameter_names(SeaWaveParameters):
        v = _value(bc, n)
        if v is not None:
            out[n] = v
    return out


def rao_table(bound, component: str | None = None) -> RaoTable | None:
    """The roll RAO table the sea ``component`` (default: the only SeaWave) of the bound scenario
    reads, read on the host (its ``heading`` array: the headings it has), or None when its sea is
    not an RAO table's (or the .ssp's FMU carries it)."""
    comps = [bc for bc in bound.components if bc.md.coSimulation.modelIdentifier == SEA_MODEL]
    if component is not None:
        comps = [bc for bc in comps if bc.name == component]
    if len(comps) != 1:
        return None
    bc = comps[0]
    values = _sea_values(bc)
    if values.get("roll_model") != 2:
        return None
    found = _table_file(bound.scenario, bc.name, str(values.get("rao_file")))
    return None if found is None else read_rao(found[0], found[1], "rao_file")


def check_tables(bound) -> None:
    """Refuse, before any FMU runs, a sea of ``bound`` whose roll RAO table cannot be used with its
    parameters (after ``--set``): absent, unreadable, implausible, not covering the sea's band (the
    message gives the ``--set`` that would fit), or without its heading; one line naming the file as
    the user knows it."""
    scn = bound.scenario
    for bc in bound.components:
        if bc.md.coSimulation.modelIdentifier != SEA_MODEL or "rao_file" not in bc.variables:
            continue
        values = _sea_values(bc)
        if values.get("mode") != 3 or values.get("roll_model") != 2:
            continue
        found = _table_file(scn, bc.name, str(values.get("rao_file")))
        if found is None:
            continue
        path, shown = found
        name = RAO_OPTION if str(values.get("rao_file")) in scn.data else "rao_file"
        try:
            table = read_rao(path, shown, name)
            params = SeaWaveParameters(**values)
            IrregularSea(**{n: getattr(params, n) for n in parameter_names(IrregularSea)}, rao=table)
        except RaoBandError as exc:
            fits = " ".join(f"--set {bc.name}.{n}={v:g}" for n, v in (("omega_min", exc.omega_min),
                                                                     ("omega_max", exc.omega_max))
                            if v is not None)
            raise RockisoError(f"component '{bc.name}': {exc} ({fits})") from None
        except ParameterError as exc:
            hint = f" (--set {bc.name}.heading=...)" if exc.name == "heading" else ""
            raise RockisoError(f"component '{bc.name}': {exc}{hint}") from None


def isolator_parameters(bc) -> IsolatorParameters:
    """The IsolatorParameters a bound QzsIsolator component initializes with: its parameters after
    ``--set`` over the FMU's start values, resolved by the FMU's own rule
    (rockiso.models.qzs_params.resolve: h = h_c + dh of its payload, derived values, explicit ones
    honoured). ParameterError where the FMU would refuse them."""
    names = parameter_names(IsolatorParameters)
    starts = {n: _value_start(bc, n) for n in names}
    values = {n: _value(bc, n) for n in names}
    return resolve(values, bc.component.parameters.keys(), starts)


def _value_start(bc, name: str):
    v = bc.variables[name]
    return parse_value(v.type, str(v.start)) if v.start is not None else None


def check_isolators(bound) -> None:
    """Refuse, before any FMU runs, an isolator whose load height its FMU would refuse at
    initialization, in one line naming it: h and dh that disagree (ConflictError), a derived
    parameter set to its start value that the parameters given derive otherwise (StartValueError).
    A value out of its range is the FMU's to refuse, as in any host (it names the --set it came from)."""
    for bc in bound.components:
        if bc.md.coSimulation.modelIdentifier != ISOLATOR_MODEL:
            continue
        if not all(n in bc.variables for n in parameter_names(IsolatorParameters)):
            continue  # another build of it: its own FMU says what it refuses
        try:
            isolator_parameters(bc)
        except (ConflictError, StartValueError) as exc:
            raise RockisoError(f"component '{bc.name}': {exc}") from None
        except ParameterError:
            pass  # the FMU says it, naming where the value came from


def case_name(scn: Scenario) -> str:
    """The case's name: a copy of a bundled scenario is named by its own folder (or .ssp file), not
    by the template's name its SystemStructure.ssd still carries; any other scenario by its name."""
    if scn.origin is None:
        return scn.name
    origin = Path(scn.origin)
    folder = origin.parent if origin.suffix == ".ssd" else origin
    own = origin.stem if origin.suffix == ".ssp" else folder.name
    try:
        templates = {p.name: p.resolve() for p in list_scenarios()}
    except RockisoError:
        return scn.name
    if scn.name in templates and (origin.suffix == ".ssp" or folder.resolve() != templates[scn.name]):
        return safe_file_name(own, scn.name)
    return scn.name

