"""Issue 18: the FMI 3.0 variants of the three FMUs, built by pythonfmu3 from the same slaves and
parameter specs (fmu_src/fmi_layer.py), against their FMI 2.0 twins in fmpy.

References: fmpy's validation and the FMI 3.0 XSD that fmpy ships; the FMI 2.0 build of the same
sources (outputs equal to 1e-12, in fact bit-identical: same Python code); a second run restored from
a serialized state (bit-identical)."""
from __future__ import annotations

import math
import os
import shutil
import zipfile
from xml.etree import ElementTree

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

NAMES = ["QzsIsolator", "SeaWave", "TiltSensor"]
H = 0.01
# inputs as functions of t (exercise every FMU: the isolator and the sensor have inputs)
INPUTS = {
    "QzsIsolator": {"theta": lambda t: 0.05 * math.sin(2.0 * t), "theta_dot": lambda t: 0.1 * math.cos(2.0 * t),
                    "theta_ddot": lambda t: -0.2 * math.sin(2.0 * t)},
    "SeaWave": {},
    "TiltSensor": {"phi": lambda t: 0.02 * math.sin(3.0 * t), "phi_dot": lambda t: 0.06 * math.cos(3.0 * t),
                   "phi_ddot": lambda t: -0.18 * math.sin(3.0 * t)},
}
# a parameter away from its default, to see it reach both builds
PARAMETERS = {"QzsIsolator": {}, "SeaWave": {}, "TiltSensor": {"noise_density": 1e-4, "seed": 7}}


class Runner:
    """One FMU instance (FMI 2.0 or 3.0) in fmpy, stepped on a fixed grid."""

    def __init__(self, path, tmp, tag):
        self.md = read_model_description(str(path))
        self.v3 = self.md.fmiVersion.startswith("3")
        self.dir = extract(str(path), unzipdir=str(tmp / f"{tag}_{self.md.modelName}"))
        self.log: list[tuple[int, str]] = []
        cls = FMU3Slave if self.v3 else FMU2Slave
        token = self.md.instantiationToken if self.v3 else self.md.guid
        self.fmu = cls(guid=token, unzipDirectory=self.dir, modelIdentifier=self.md.coSimulation.modelIdentifier,
                       instanceName="inst")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        if self.v3:
            self.fmu.instantiate(loggingOn=True, logMessage=self._log3)
        else:
            self.fmu.instantiate(loggingOn=True, callbacks=None)
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.inputs = INPUTS[self.md.modelName]

    def _log3(self, env, status, category, message):
        self.log.append((status, message.decode()))

    def set(self, name, value):
        vr = [self.vr[name]]
        kind = self.type[name]
        if kind in ("Real", "Float64"):
            (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)(vr, [float(value)])
        else:
            (self.fmu.setInt32 if self.v3 else self.fmu.setInteger)(vr, [int(value)])

    def get(self, names):
        vrs = [self.vr[n] for n in names]
        return list(self.fmu.getFloat64(vrs) if self.v3 else self.fmu.getReal(vrs))

    def initialize(self, parameters):
        for k, v in parameters.items():
            self.set(k, v)
        if self.v3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        for name, f in self.inputs.items():
            self.set(name, f(0.0))
        self.fmu.exitInitializationMode()
        return self

    def run(self, k0, n):
        """Steps k0 .. k0+n-1 of the grid; the outputs after each."""
        rows = []
        for k in range(k0, k0 + n):
            t = k * H
            for name, f in self.inputs.items():
                self.set(name, f(t))
            self.fmu.doStep(t, H)
            rows.append(self.get(self.outputs))
        return np.array(rows)

    def free(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmu_validates_in_fmpy_and_against_the_xsd(built_fmus_fmi3, name):
    import xmlschema

    path = built_fmus_fmi3[name]
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        xml = z.read("modelDescription.xml").decode()
    xsd = xmlschema.XMLSchema(os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi3",
                                           "fmi3ModelDescription.xsd"))
    xsd.validate(xml)  # raises on any violation
    root = ElementTree.fromstring(xml)
    assert root.get("fmiVersion") == "3.0"
    cs = root.find("CoSimulation")
    assert cs.get("canGetAndSetFMUState") == "true" and cs.get("canSerializeFMUState") == "true"


def _base_unit(bu):
    if bu is None:
        return None
    return {a: getattr(bu, a) for a in ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")}


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_variables_match_the_fmi2_twin(built_fmus, built_fmus_fmi3, name):
    """Same variables, causalities, units, ranges and start values as the FMI 2.0 build (which comes
    from the parameter specs), plus FMI 3.0's independent variable time."""
    md2 = read_model_description(str(built_fmus[name]))
    md3 = read_model_description(str(built_fmus_fmi3[name]))
    fmi3_type = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    v3 = {v.name: v for v in md3.modelVariables}
    assert v3.pop("time").causality == "independent"
    v2 = {v.name: v for v in md2.modelVariables}
    assert list(v2) == list(v3)
    for n, a in v2.items():
        b = v3[n]
        assert (fmi3_type[a.type], a.causality, a.variability) == (b.type, b.causality, b.variability), n
        assert (a.unit, a.min, a.max, a.start) == (b.unit, b.min, b.max, b.start), n
    units2 = {u.name: _base_unit(u.baseUnit) for u in md2.unitDefinitions}
    units3 = {u.name: _base_unit(u.baseUnit) for u in md3.unitDefinitions}
    assert units3 == {**units2, "s": units3["s"]}
    assert (md3.description, md3.author, md3.license) == (md2.description, md2.author, md2.license)
    assert (md3.defaultExperiment.stopTime, md3.defaultExperiment.stepSize) == \
        (md2.defaultExperiment.stopTime, md2.defaultExperiment.stepSize)


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_outputs_equal_the_fmi2_twin(built_fmus, built_fmus_fmi3, name, tmp_path):
    r2 = Runner(built_fmus[name], tmp_path, "fmi2").initialize(PARAMETERS[name])
    r3 = Runner(built_fmus_fmi3[name], tmp_path, "fmi3").initialize(PARAMETERS[name])
    try:
        y2, y3 = r2.run(0, 300), r3.run(0, 300)
    finally:
        r2.free()
        r3.free()
    assert np.max(np.abs(y2)) > 1e-4  # the outputs move (not a comparison of zeros)
    assert np.max(np.abs(y3 - y2)) <= 1e-12


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_state_round_trip_is_bit_identical(built_fmus_fmi3, name, tmp_path):
    r = Runner(built_fmus_fmi3[name], tmp_path, "fmi3").initialize(PARAMETERS[name])
    f = r.fmu
    try:
        r.run(0, 50)
        state = f.getFMUState()
        serialized = f.serializeFMUState(state)
        first = r.run(50, 100)
        f.setFMUState(state)  # back to t = 0.5 s: the same steps again
        again = r.run(50, 100)
        restored = f.deserializeFMUState(serialized)
        f.setFMUState(restored)
        third = r.run(50, 100)
        f.freeFMUState(state)
        f.freeFMUState(restored)
    finally:
        r.free()
    assert np.max(np.abs(first)) > 0
    assert first.tobytes() == again.tobytes() == third.tobytes()
    from rockiso.fmu_src import fmu_state

    assert serialized.startswith(fmu_state.MAGIC)  # our own state format (no pickle, no json)


def test_fmi3_refused_step_is_error_and_the_instance_stays_usable(built_fmus_fmi3, tmp_path):
    """A step that does not start where the last ended is refused with fmi3Error and a message
    (not fmi3Fatal): the instance goes on from the right point, as FMI 3.0 wants."""
    r = Runner(built_fmus_fmi3["TiltSensor"], tmp_path, "fmi3").initialize({})
    try:
        r.run(0, 10)
        with pytest.raises(FMICallException) as err:
            r.fmu.doStep(5.0, H)
        assert err.value.status == 3  # fmi3Error
        assert any(st == 3 and "fmi3DoStep from currentCommunicationPoint = 5.0" in m for st, m in r.log), r.log
        rows = r.run(10, 10)  # usable: the next steps from 0.1 s are fine
        assert np.all(np.isfinite(rows))
    finally:
        r.free()


def test_fmi3_build_is_cached_apart_and_its_hash_differs(built_fmus, built_fmus_fmi3):
    from rockiso.build import content_hash, is_cached

    for name in NAMES:
        assert content_hash(name, fmi=3) != content_hash(name)
        assert is_cached(name, fmi=3) and is_cached(name)
    with zipfile.ZipFile(built_fmus_fmi3["QzsIsolator"]) as z:
        names = z.namelist()
        init = [n for n in names if n.endswith("/__init__.py") and n.count("/") == 2 and "rockiso_" in n]
        assert any(b"FMI_VERSION = 3" in z.read(n) for n in init)
        assert not any(n.startswith("resources/pythonfmu/") for n in names)  # pythonfmu 0.7 not bundled


def test_build_refuses_an_unknown_fmi_version(tmp_path):
    from rockiso.build import BuildError, build_fmu

    with pytest.raises(BuildError, match="FMI version 4: valid are 2, 3"):
        build_fmu("TiltSensor", tmp_path, fmi=4)


def test_cli_build_fmi3_writes_the_fmi3_set(built_fmus_fmi3, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "out dir"
    p = subprocess.run([sys.executable, "-m", "rockiso", "build", "--fmi", "3", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    for name in NAMES:
        md = read_model_description(str(out / f"{name}.fmu"))
        assert md.fmiVersion == "3.0"
        # the same content as the session's build (the cache): same instantiation token
        assert md.instantiationToken == read_model_description(str(built_fmus_fmi3[name])).instantiationToken
        assert (out / f"{name}_OspModelDescription.xml").is_file()
    bad = subprocess.run([sys.executable, "-m", "rockiso", "build", "--fmi", "4", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "--fmi: invalid choice: 4 (choose from 2, 3)" in bad.stderr


# ------------------------------------------------------------------ scenarios of FMI 3.0 FMUs (step 2)
def _max_difference(a, b) -> float:
    assert a.dtype.names == b.dtype.names and len(a) == len(b)
    return max(float(np.max(np.abs(a[n] - b[n]))) for n in a.dtype.names)


@pytest.mark.parametrize("scenario, kw", [
    ("paper-T3-A15", {}),
    ("sea-state-5", {"algorithm": "gauss-seidel"}),
    ("sea-state-5-barge", {}),  # SeaWave's RAO table packed into an FMI 3.0 build of its own
    # an adaptive step tight enough to reject steps: fmi3GetFMUState/fmi3SetFMUState roll back
    ("chirp", {"step": "auto", "tolerance": 1e-5, "output_interval": 0.5, "stop_time": 40.0}),
])
def test_fmi3_scenario_equals_the_fmi2_scenario(built_fmus, built_fmus_fmi3, scenario, kw):
    from rockiso.run import run_scenario

    kw = {"stop_time": 10.0, **kw}
    r2 = run_scenario(scenario, fmus=built_fmus, **kw)
    r3 = run_scenario(scenario, fmus=built_fmus_fmi3, **kw)
    assert np.max(np.abs(r2.array["isolator.phi"])) > 1e-3
    assert _max_difference(r2.array, r3.array) <= 1e-12
    if kw.get("step") == "auto":
        assert r3.adaptive == r2.adaptive and r3.adaptive["rejected"] > 0, r3.adaptive


def test_fmi3_components_mix_with_fmi2_ones_and_take_sets(built_fmus, built_fmus_fmi3):
    """An FMI 3.0 isolator between FMI 2.0 wave and sensor; an Integer (Int32) and a Real (Float64)
    --set reach the FMI 3.0 sensor."""
    from rockiso.binding import bind
    from rockiso.run import load, run_scenario

    mixed = {**built_fmus, "QzsIsolator": built_fmus_fmi3["QzsIsolator"]}
    sets = ("sensor.seed=11", "sensor.noise_density=2e-4")
    r2 = run_scenario("sea-state-5", stop_time=5.0, fmus=built_fmus, sets=sets)
    r3 = run_scenario("sea-state-5", stop_time=5.0, fmus={**mixed, "TiltSensor": built_fmus_fmi3["TiltSensor"]},
                      sets=sets)
    plain = run_scenario("sea-state-5", stop_time=5.0, fmus=built_fmus_fmi3)
    assert _max_difference(r2.array, r3.array) <= 1e-12
    assert np.max(np.abs(plain.array["sensor.phi_measured"] - r3.array["sensor.phi_measured"])) > 1e-6
    bound = bind(load("sea-state-5"), fmus=mixed)
    assert [bc.md.fmiVersion for bc in bound.components] == ["2.0", "3.0", "2.0"]
    iso = bound.component("isolator")
    assert iso.variables["theta"].type == "Real"  # SSP's name for the FMU's Float64


def test_fmi3_scenario_refused_by_libcosim_in_one_line(built_fmus_fmi3):
    from rockiso.errors import RockisoError
    from rockiso.run import run_scenario

    with pytest.raises(RockisoError, match=r"^the libcosim engine runs FMI 2.0 FMUs only; wave, isolator, "
                                           r"sensor are FMI 3.0: use the fmpy engine$"):
        run_scenario("paper-T3-A15", stop_time=1.0, fmus=built_fmus_fmi3, engine="libcosim")
