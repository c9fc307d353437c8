"""The FMI 3.0 variants of the three FMUs, built by pythonfmu3 from the same slaves and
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


# ------------------------------------------------------------------ statuses and the native loader (step 3)
@pytest.mark.parametrize("name, parameter, bad", [("QzsIsolator", "m0", -1.0), ("TiltSensor", "sample_rate", 0.0),
                                                   ("SeaWave", "Hs", float("nan"))])
def test_fmi3_bad_value_is_error_with_a_message_and_the_instance_stays_usable(built_fmus_fmi3, tmp_path, name,
                                                                             parameter, bad):
    r = Runner(built_fmus_fmi3[name], tmp_path, "fmi3")
    assert parameter in r.vr, sorted(r.vr)
    try:
        with pytest.raises(FMICallException) as err:
            r.set(parameter, bad)
        assert err.value.status == 3, r.log  # fmi3Error, not fmi3Fatal
        assert any(st == 3 and parameter in m and repr(bad) in m for st, m in r.log), r.log
        with pytest.raises(FMICallException) as err:  # an output is never set
            r.set(r.outputs[0], 0.5)
        assert err.value.status == 3
        r.initialize(PARAMETERS[name])  # usable: initializes and steps with its valid values
        rows = r.run(0, 20)
        assert np.all(np.isfinite(rows))
    finally:
        r.free()


# ------------------------------------------------------------------ a plain C host (native_fmi3.c)
HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.fixture(scope="module")
def host3(tmp_path_factory):
    import subprocess

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler on this machine")
    include = os.path.join(os.path.dirname(fmpy.__file__), "c-code")
    exe = tmp_path_factory.mktemp("host3") / "fmi3_host"
    subprocess.run([cc, "-O2", "-Wall", "-o", str(exe), os.path.join(HERE, "native_host", "fmi3_host.c"),
                    f"-I{include}", "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def unpacked3(built_fmus_fmi3, tmp_path_factory):
    """{name: folder}: every FMI 3.0 FMU unpacked under the native host test's awkward folder name
    (a space, '+', '#', a non-ASCII letter and a literal '%41%20')."""
    from test_native_host import AWKWARD

    root = tmp_path_factory.mktemp("native3") / AWKWARD
    out = {}
    for name, fmu in built_fmus_fmi3.items():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(root / name)
        for so in (root / name / "binaries" / "x86_64-linux").glob("*.so"):
            so.chmod(0o755)
        out[name] = root / name
    return out


def _host3_args(folder, name, steps, *extra):
    from test_native_host import A, H, PROTOCOL, T

    md = read_model_description(str(folder))
    vr = {v.name: v for v in md.modelVariables}
    inputs, outputs, params = PROTOCOL[name]
    args = [str(folder / "binaries" / "x86_64-linux" / f"{name}.so"), md.instantiationToken,
            str(folder / "resources") + os.sep, str(steps), repr(H), repr(A), repr(T),
            "out=" + ",".join(str(vr[o].valueReference) for o in outputs)]
    if inputs:
        args.append("in=" + ",".join(str(vr[i].valueReference) for i in inputs))
    for p, value in params.items():
        key = {"Float64": "real", "Int32": "int", "Boolean": "bool"}[vr[p].type]
        args.append(f"{key}={vr[p].valueReference}:{float(value)!r}")
    return [*args, *extra]


def _run_host3(host3, args, tmp_path):
    import subprocess

    from test_native_host import no_python_env

    return subprocess.run([str(host3), *args], capture_output=True, text=True, env=no_python_env(tmp_path),
                          timeout=300)


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_native_host_equals_the_fmi2_twin(host3, unpacked3, built_fmus, tmp_path, name):
    """No Python on PATH, nothing preloaded, an awkward path: outputs equal to the FMI 2.0 twin in
    fmpy to 1e-12; a serialized state restored in the C host repeats the steps bit for bit."""
    from test_native_host import STEPS, outputs, run_fmpy

    twin = tmp_path / "twin"
    with zipfile.ZipFile(built_fmus[name]) as z:
        z.extractall(twin)
    ref = run_fmpy(twin, name)
    assert np.ptp(ref[:, 1]) > 1e-4
    proc = _run_host3(host3, _host3_args(unpacked3[name], name, STEPS, "state=120"), tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == "version 3.0"
    got = outputs(proc)
    assert got.shape == ref.shape
    assert np.max(np.abs(got - ref)) <= 1e-12
    assert "state-identical 1" in proc.stdout.splitlines()


def test_fmi3_native_host_rejection_is_error_and_abuse_is_refused(host3, unpacked3, tmp_path):
    folder = unpacked3["QzsIsolator"]
    md = read_model_description(str(folder))
    k = next(v.valueReference for v in md.modelVariables if v.name == "k")
    proc = _run_host3(host3, _host3_args(folder, "QzsIsolator", 20, f"reject={k}:-5", "abuse=1"), tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert "rejected 3" in lines  # fmi3Error, and the same instance runs its 20 steps
    assert "k = -5.0 N/m is out of range: valid is 0 N/m <= k <= 1e+08 N/m" in proc.stderr
    abuse = dict(ln.split()[1:] for ln in lines if ln.startswith("abuse "))
    for call in ("instantiate-wrong-token", "instantiate-null-path", "instantiate-missing-folder",
                 "instantiate-event-mode", "instantiate-model-exchange"):
        assert abuse.pop(call) == "0", call  # NULL
    assert abuse == {k: "3" for k in abuse}, abuse  # every other one fmi3Error
    assert len(abuse) == 11
    assert "time (value reference 0) is the independent variable" in proc.stderr
    assert "fmi3DoStep called before fmi3ExitInitializationMode" in proc.stderr
    assert len([ln for ln in lines if ln[:1].isdigit()]) == 20


def test_fmi3_start_time_reaches_the_fmu(built_fmus, built_fmus_fmi3, tmp_path):
    """pythonfmu3 drops fmi3EnterInitializationMode's startTime; the native loader hands it over:
    a run from t0 = 7.5 s equals the FMI 2.0 twin's from fmi2SetupExperiment(7.5)."""
    t0, n = 7.5, 100
    runs = []
    for path, tag in ((built_fmus["SeaWave"], "fmi2"), (built_fmus_fmi3["SeaWave"], "fmi3")):
        r = Runner(path, tmp_path, tag)
        f = r.fmu
        if r.v3:
            f.enterInitializationMode(startTime=t0)
        else:
            f.setupExperiment(startTime=t0)
            f.enterInitializationMode()
        f.exitInitializationMode()
        rows = []
        for k in range(n):
            f.doStep(t0 + k * H, H)
            rows.append(r.get(r.outputs))
        r.free()
        runs.append(np.array(rows))
    assert np.max(np.abs(runs[0])) > 1e-3
    assert np.max(np.abs(runs[1] - runs[0])) <= 1e-12


def test_cli_export_fmi3_writes_an_ssp_that_rockiso_runs_like_the_fmi2_one(built_fmus, built_fmus_fmi3, tmp_path):
    """rockiso export --fmi 3: an .ssp holding the FMI 3.0 builds (the barge scenario: SeaWave with its
    RAO table packed), which our master runs as written, equal to the FMI 2.0 run to 1e-12."""
    import subprocess
    import sys

    from rockiso.run import run_scenario

    ssp = tmp_path / "barge fmi3.ssp"
    cmd = [sys.executable, "-m", "rockiso", "export", "sea-state-5-barge", "--fmi", "3", "--out", str(ssp),
           "--fmu-dir", str(tmp_path / "fmus")]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    with zipfile.ZipFile(ssp) as z:
        fmus = [n for n in z.namelist() if n.endswith(".fmu")]
        assert len(fmus) == 3
        for n in fmus:
            with zipfile.ZipFile(z.open(n)) as inner:
                assert ElementTree.fromstring(inner.read("modelDescription.xml")).get("fmiVersion") == "3.0", n
    r3 = run_scenario(str(ssp), stop_time=10.0)
    r2 = run_scenario("sea-state-5-barge", stop_time=10.0, fmus=built_fmus)
    assert _max_difference(r2.array, r3.array) <= 1e-12
    bad = subprocess.run([*cmd[:7], "--format", "osp", "--out", str(tmp_path / "osp")], capture_output=True,
                         text=True, timeout=600)
    assert bad.returncode != 0 and "libcosim (OSP's engine) runs FMI 2.0 FMUs only" in bad.stderr


# ------------------------------------------------------------------ FMI 3.0 terminals (step 4)
def _terminals(path):
    with zipfile.ZipFile(path) as z:
        return z.read("terminalsAndIcons/terminalsAndIcons.xml")


def test_fmi3_terminals_validate_and_name_the_motion_triples(built_fmus_fmi3):
    import xmlschema

    xsd = xmlschema.XMLSchema(os.path.join(os.path.dirname(fmpy.__file__), "schema", "fmi3",
                                           "fmi3TerminalsAndIcons.xsd"))
    expected = {"QzsIsolator": {"theta_motion": "input", "phi_motion": "output"},
                "SeaWave": {"theta_motion": "output"}, "TiltSensor": {"phi_motion": "input"}}
    units = {"angle": "rad", "angular_velocity": "rad/s", "angular_acceleration": "rad/s2"}
    for name, path in built_fmus_fmi3.items():
        xml = _terminals(path)
        xsd.validate(xml.decode())
        md = read_model_description(str(path))
        v = {x.name: x for x in md.modelVariables}
        found = {}
        for t in ElementTree.fromstring(xml).iter("Terminal"):
            assert (t.get("matchingRule"), t.get("terminalKind")) == ("plug", "org.rockiso.RockingMotion")
            members = [(m.get("memberName"), v[m.get("variableName")]) for m in t.iter("TerminalMemberVariable")]
            assert [m for m, _ in members] == list(units)
            assert all(x.unit == units[m] and x.type == "Float64" for m, x in members), t.get("name")
            causalities = {x.causality for _, x in members}
            assert len(causalities) == 1
            found[t.get("name")] = causalities.pop()
        assert found == expected[name]


def _all_scenarios():
    from cosim_helpers import SCENARIOS

    return SCENARIOS


@pytest.mark.parametrize("scenario", _all_scenarios())
def test_the_scenarios_connections_are_whole_terminal_plugs(built_fmus_fmi3, scenario):
    """The connections a scenario declares one by one are, between each pair of components, one
    output terminal plugged into one input terminal of the same kind (member to member by name),
    and every input terminal is plugged: what an FMI 3.0 tool joins in one connection."""
    from rockiso.run import load

    scn = load(scenario)
    model = {c.name: c.model_identifier for c in scn.components}
    terminals = {}  # component -> {terminal name: (causality, {member: variable})}
    for comp, m in model.items():
        root = ElementTree.fromstring(_terminals(built_fmus_fmi3[m]))
        md = read_model_description(str(built_fmus_fmi3[m]))
        causality = {x.name: x.causality for x in md.modelVariables}
        terminals[comp] = {t.get("name"): (causality[t.find("TerminalMemberVariable").get("variableName")],
                                           {x.get("memberName"): x.get("variableName")
                                            for x in t.iter("TerminalMemberVariable")})
                           for t in root.iter("Terminal")}
    groups: dict = {}
    for c in scn.connections:
        groups.setdefault((c.start_element, c.end_element), set()).add((c.start_connector, c.end_connector))
    plugged_inputs = set()
    for (a, b), pairs in groups.items():
        plugs = [(tb, {(ma[k], mb[k]) for k in ma})
                 for ca, ma in terminals[a].values() if ca == "output"
                 for tb, (cb, mb) in terminals[b].items() if cb == "input"]
        match = [tb for tb, plug in plugs if plug == pairs]
        assert len(match) == 1, (a, b, pairs, plugs)
        plugged_inputs.add((b, match[0]))
    assert plugged_inputs == {(comp, name) for comp, ts in terminals.items()
                              for name, (cz, _) in ts.items() if cz == "input"}


@pytest.mark.slow
def test_fmi3_loaders_advice_followed_literally_gives_a_working_fmu(host3, unpacked3, built_fmus, built_fmus_fmi3,
                                                                   tmp_path):
    """The FMI 3.0 loader's advice names pythonfmu3 (whose deploy installs the FMU's
    requirements.txt); followed literally in a fresh venv it gives a working FMU in the C host."""
    import subprocess
    import sys

    from test_loader_advice import _pip
    from test_native_host import outputs, run_fmpy
    from venv_cache import OFFLINE

    name = "TiltSensor"
    venv = tmp_path / "fresh venv"
    subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv", str(venv)], check=True,
                   capture_output=True, timeout=300)
    python = venv / "bin" / "python"
    args = _host3_args(unpacked3[name], name, 100)
    env_extra = {"ROCKISO_PYTHON": str(python)}

    def run():
        from test_native_host import no_python_env

        return subprocess.run([str(host3), *args], capture_output=True, text=True,
                              env=no_python_env(tmp_path, **env_extra), timeout=300)

    proc = run()  # no numpy in the fresh venv: refused, with the advice
    assert proc.returncode == 4, proc.stderr
    assert f"pythonfmu3 deploy -f {name}.fmu" in proc.stderr and "No module named" in proc.stderr
    _pip(python, "pythonfmu3==0.3.4")
    deploy = subprocess.run([str(venv / "bin" / "pythonfmu3"), "deploy", "-f", str(built_fmus_fmi3[name])],
                            capture_output=True, text=True, timeout=1200)
    if deploy.returncode != 0 and any(word in deploy.stdout + deploy.stderr for word in OFFLINE):
        pytest.skip(f"PyPI is unreachable (pythonfmu3 deploy): {deploy.stderr.strip().splitlines()[-1]}")
    assert deploy.returncode == 0, deploy.stdout + deploy.stderr
    proc = run()
    assert proc.returncode == 0, proc.stderr
    twin = tmp_path / "twin"
    with zipfile.ZipFile(built_fmus[name]) as z:
        z.extractall(twin)
    ref = run_fmpy(twin, name)[:100]
    assert np.max(np.abs(outputs(proc) - ref)) <= 1e-12


def _any_python38() -> str | None:
    """A Python 3.8 executable: on PATH or $ROCKISO_PYTHON38 (test_loader_advice.python38), else one
    pyenv installed but did not activate (CI's environment has pyenv's shim for python3.8 on PATH,
    which refuses to run it). The refusal needs only the interpreter, not numpy."""
    from test_loader_advice import python38

    found = python38()
    if found:
        return found
    import glob

    root = os.environ.get("PYENV_ROOT") or os.path.expanduser("~/.pyenv")
    for exe in sorted(glob.glob(os.path.join(root, "versions", "3.8*", "bin", "python3.8"))):
        if os.access(exe, os.X_OK):
            return exe
    return None


def test_fmi3_loader_refuses_python_38_in_one_clear_line(host3, unpacked3, tmp_path):
    """pythonfmu3 0.3.4 does not import on Python 3.8 ('type' object is not subscriptable in its
    modelexchange.py): the FMI 3.0 loader refuses 3.8 up front and says 3.9 is needed."""
    py38 = _any_python38()
    if py38 is None:
        pytest.skip("no Python 3.8 on this machine")
    args = _host3_args(unpacked3["TiltSensor"], "TiltSensor", 5)
    import subprocess

    from test_native_host import no_python_env

    proc = subprocess.run([str(host3), *args], capture_output=True, text=True, timeout=300,
                          env=no_python_env(tmp_path, ROCKISO_PYTHON=py38))
    assert proc.returncode == 4
    assert "Python 3.8; 3.9 or later is needed" in proc.stderr, proc.stderr
    assert "a Python 3.9 to 3.13 with numpy and scipy" in proc.stderr


def test_a_failed_fmi3_step_is_named_as_fmi3_calls_it(built_fmus, built_fmus_fmi3):
    # the master's messages name the FMI version's own function (was fmi2DoStep for every component)
    from rockiso.errors import RockisoError
    from rockiso.run import run_scenario

    sets = ["isolator.c_t=1e4", "isolator.integrator=2", "isolator.max_substep=0.01"]
    messages = {}
    for fmi, fmus in ((2, built_fmus), (3, built_fmus_fmi3)):
        with pytest.raises(RockisoError) as exc:
            run_scenario("paper-T3-A15", stop_time=5.0, sets=sets, fmus=fmus)
        messages[fmi] = str(exc.value)
    assert "fmi2DoStep from t = " in messages[2] and "fmi3DoStep from t = " in messages[3], messages
    assert messages[3].split(" from t = ")[1].split(" s")[0] == messages[2].split(" from t = ")[1].split(" s")[0]


def test_rockiso_run_with_fmi_3_equals_the_fmi_2_run(built_fmus_fmi3, built_fmus, tmp_path, capsys,
                                                     monkeypatch):
    # `rockiso run --fmi 3` runs a scenario folder on the project's FMI 3.0 builds (built into
    # FMU_DIR/fmi3, from the cache the fixture filled); its results equal the FMI 2.0 run's
    from pathlib import Path

    from fmpy.util import read_csv

    from rockiso.cli import main

    fmu_dir = tmp_path / "fmus"
    monkeypatch.setenv("ROCKISO_FMU_DIR", str(Path(next(iter(built_fmus.values()))).parent))
    runs = {}
    for fmi in (2, 3):
        out = tmp_path / f"fmi{fmi}"
        argv = ["run", "paper-T3-A15", "--stop-time", "2", "--out", str(out), "--fmi", str(fmi)]
        if fmi == 3:
            argv += ["--fmu-dir", str(fmu_dir)]
        assert main(argv) == 0, capsys.readouterr()
        runs[fmi] = read_csv(out / "results.csv")
    assert sorted(p.name for p in (fmu_dir / "fmi3").glob("*.fmu")) == ["QzsIsolator.fmu", "SeaWave.fmu",
                                                                        "TiltSensor.fmu"]
    for name in runs[2].dtype.names:
        assert np.array_equal(runs[2][name], runs[3][name]), name
    capsys.readouterr()
    assert main(["run", "paper-T3-A15", "--stop-time", "2", "--fmi", "3", "--engine", "libcosim",
                 "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fmi 3 --engine libcosim" in err[0] and "fmpy" in err[0]
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("mixed", [False, True])
def test_fmi3_components_run_in_the_compiled_step_loop_bit_for_bit(built_fmus, built_fmus_fmi3,
                                                                   monkeypatch, mixed):
    # step_loop.c calls fmi3DoStep, fmi3GetFloat64 and fmi3SetFloat64 with their own signatures (FMI
    # 3.0 components used to take the Python loop); alone or mixed with FMI 2.0 ones, the results
    # equal the Python loop's and the FMI 2.0 run's
    from rockiso.engines import fmpy_master, step_loop
    from rockiso.run import prepare, run_bound

    fmus = dict(built_fmus_fmi3, SeaWave=built_fmus["SeaWave"]) if mixed else built_fmus_fmi3
    bound = prepare("paper-T3-A15", stop_time=20.0, step=0.05, fmus=fmus)
    assert bound.scenario.n_steps > step_loop.SLICE_STEPS
    monkeypatch.setenv("ROCKISO_STEP_LOOP", "python")
    python = run_bound(bound).matrix()
    monkeypatch.setenv("ROCKISO_STEP_LOOP", "")
    calls = []
    compiled_loop = fmpy_master._run_jacobi_compiled
    monkeypatch.setattr(fmpy_master, "_run_jacobi_compiled", lambda *a: calls.append(1) or compiled_loop(*a))
    compiled = run_bound(bound).matrix()
    assert calls == [1]
    np.testing.assert_array_equal(compiled, python)
    fmi2 = run_bound(prepare("paper-T3-A15", stop_time=20.0, step=0.05, fmus=built_fmus)).matrix()
    np.testing.assert_array_equal(compiled, fmi2)


def test_fmi3_set_debug_logging_keeps_known_categories_and_names_an_unknown_one(built_fmus_fmi3, tmp_path):
    # fmi3SetDebugLogging shares its category handling with fmi2SetDebugLogging (native_instances.c):
    # an unknown category is ignored with fmi3Warning and a message naming it, a NULL array with
    # nCategories > 0 is fmi3Error, and the instance goes on
    import ctypes

    r = Runner(built_fmus_fmi3["QzsIsolator"], tmp_path, "log")
    f = r.fmu
    status = f.fmi3SetDebugLogging(f.component, True, 2, (ctypes.c_char_p * 2)(b"logAll", b"nonsense"))
    assert status == 1  # fmi3Warning
    assert any("fmi3SetDebugLogging: unknown log category nonsense ignored" in m for _, m in r.log), r.log
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException, match="status 3"):  # fmi3Error
        f.fmi3SetDebugLogging(f.component, True, 1, None)
    assert any("fmi3SetDebugLogging: nCategories = 1 with a NULL array" in m for _, m in r.log), r.log
    assert f.fmi3SetDebugLogging(f.component, False, 0, None) == 0
    r.initialize(PARAMETERS["QzsIsolator"])
    assert np.isfinite(r.run(0, 3)).all()
    r.free()


# ------------------------------------------------------------------ calls of types the FMUs have none of
ABSENT_TYPES = r'''
import sys
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

path, call = sys.argv[1], sys.argv[2]
md = read_model_description(path)
folder = extract(path)
reals = [v for v in md.modelVariables if v.type == "Float64" and v.name != "time"]
target = {"float64": reals[0].valueReference, "unknown": 99999}[sys.argv[3]]
log = []
f = FMU3Slave(guid=md.instantiationToken, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="absent")
f.instantiate(loggingOn=True, logMessage=lambda env, status, category, message: log.append((status, message.decode())))
calls = {"getInt64": lambda: f.getInt64([target]), "getUInt64": lambda: f.getUInt64([target]),
         "setInt64": lambda: f.setInt64([target], [1]), "setUInt64": lambda: f.setUInt64([target], [1])}
try:
    calls[call]()
    status = 0
except FMICallException as exc:
    status = exc.status
after = f.getFloat64([reals[0].valueReference])  # the instance goes on
f.enterInitializationMode(startTime=0.0)
f.exitInitializationMode()
f.doStep(0.0, 0.01)
f.terminate()
f.freeInstance()
print(status)
for s, m in log:
    print(s, m.replace("\n", " "))
'''


@pytest.mark.parametrize("target", ["float64", "unknown"])
@pytest.mark.parametrize("call", ["getInt64", "getUInt64", "setInt64", "setUInt64"])
@pytest.mark.parametrize("name", NAMES)
def test_a_call_of_a_type_the_fmu_lacks_is_fmi3error_and_the_instance_goes_on(built_fmus_fmi3, name, call, target,
                                                                            tmp_path):
    """fmi3GetInt64 and the other 64-bit calls went to pythonfmu3's own methods, whose TypeError was
    fmi3Fatal; one more call and fmi3FreeInstance then crashed the host. In a process of its own, so
    that a crash is a failure here, not the end of the test session."""
    import subprocess
    import sys

    script = tmp_path / "absent.py"
    script.write_text(ABSENT_TYPES)
    proc = subprocess.run([sys.executable, str(script), str(built_fmus_fmi3[name]), call, target],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    status, *lines = proc.stdout.strip().splitlines()
    assert status == "3", proc.stdout  # fmi3Error, never fmi3Fatal
    log = [line for line in lines if not line.startswith("0 ")]  # (OK: what the FMU says it runs)
    assert log and all(line.startswith("3 ") for line in log), lines
    assert f"fmi3{call[0].upper()}{call[1:]}" in log[0] and "fmi2" not in " ".join(log), log
    if target == "unknown":
        assert "no variable has value reference 99999" in log[0], log
    else:
        assert "is a Float64 variable (fmi3SetFloat64 and fmi3GetFloat64 are its calls)" in log[0], log
