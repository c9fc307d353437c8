"""issue 11, "no silent garbage": values that used to run as something else (a wrapped integer, a
connection between different units, a non-finite output with status OK, Infinity in a JSON file, an
internal error text) are refused or stopped with a message naming what, where and why."""
from __future__ import annotations

import pytest

from cosim_helpers import copy_scenario, fmu_env, scenario_fmus  # noqa: F401
from rockiso.binding import bind
from rockiso.errors import RockisoError
from rockiso.scenario import SSD_NAME, read_scenario


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))


# ------------------------------------------------------------------------ 32-bit integers

INT32_OUTSIDE = ["4294967297", "2147483648", "-2147483649", "99999999999999999999"]


@pytest.mark.parametrize("text", INT32_OUTSIDE)
def test_an_integer_outside_32_bits_in_an_ssv_is_refused(text, tmp_path):
    # sensor.seed = 4294967297 ran as seed 1 (fmi2SetInteger takes a C int)
    folder = copy_scenario("sea-state-5", tmp_path)
    _edit(folder / "resources/sensor.ssv", '<ssv:Integer value="1"/>', f'<ssv:Integer value="{text}"/>')
    with pytest.raises(RockisoError) as exc:
        read_scenario(folder)
    msg = str(exc.value)
    assert "sensor.ssv" in msg and '<ssv:Parameter name="seed">' in msg and text in msg
    assert "-2147483648..2147483647" in msg and "32-bit" in msg


@pytest.mark.parametrize("text", INT32_OUTSIDE)
def test_an_integer_outside_32_bits_in_a_set_is_refused(text, scenario_fmus):
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario_named("sea-state-5"), [f"sensor.seed={text}"], fmus=scenario_fmus)
    msg = str(exc.value)
    assert f"--set 'sensor.seed={text}'" in msg and "-2147483648..2147483647" in msg


def test_an_integer_outside_32_bits_in_a_sweep_is_refused_before_any_case_runs(scenario_fmus, fmu_env):
    from rockiso.analysis.sweep import parse_axis, run_sweep

    with pytest.raises(RockisoError, match=r"sensor\.seed=4294967297.*-2147483648\.\.2147483647"):
        run_sweep("sea-state-5", [parse_axis("sensor.seed=1,4294967297")], stop_time=0.1,
                  fmu_dir=fmu_env)


def test_an_integer_given_through_the_api_is_checked_too(scenario_fmus):
    from dataclasses import replace

    scn = read_scenario_named("sea-state-5")
    sensor = scn.component("sensor")
    sensor.parameters["seed"] = replace(sensor.parameters["seed"], value=2 ** 32 + 1)
    with pytest.raises(RockisoError, match=r"seed = 4294967297 is out of range.*-2147483648"):
        bind(scn, fmus=scenario_fmus)


def test_the_edges_of_32_bits_pass():
    from rockiso.scenario import parse_value

    assert parse_value("Integer", "2147483647") == 2 ** 31 - 1
    assert parse_value("Integer", "-2147483648") == -2 ** 31


def read_scenario_named(name):
    from rockiso.run import load

    return load(name)


# ------------------------------------------------------------------------ units

def _seawave_in_degrees(src, dest):
    """SeaWave.fmu whose modelDescription says its outputs are in deg, deg/s, deg/s2: a third-party
    FMU in other units (the binary is unchanged; only what it declares)."""
    import zipfile

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                for old, new in (('description="deck rocking angle" causality="output" variability="continuous" '
                                  'initial="calculated">\n\t\t\t<Real unit="rad"/>',
                                  'description="deck rocking angle" causality="output" variability="continuous" '
                                  'initial="calculated">\n\t\t\t<Real unit="deg"/>'),
                                 ('<Real unit="rad/s"/>', '<Real unit="deg/s"/>'),
                                 ('<Real unit="rad/s2"/>', '<Real unit="deg/s2"/>'),
                                 ("<UnitDefinitions>", '<UnitDefinitions>\n\t\t<Unit name="deg">\n\t\t\t'
                                  '<BaseUnit rad="1" factor="0.017453292519943295"/>\n\t\t</Unit>\n\t\t'
                                  '<Unit name="deg/s">\n\t\t\t<BaseUnit s="-1" rad="1" '
                                  'factor="0.017453292519943295"/>\n\t\t</Unit>\n\t\t<Unit name="deg/s2">'
                                  '\n\t\t\t<BaseUnit s="-2" rad="1" factor="0.017453292519943295"/>\n\t\t'
                                  '</Unit>')):
                    assert old in text, old
                    text = text.replace(old, new, 1)
                data = text.encode()
            zout.writestr(item, data)
    return dest


@pytest.fixture
def degree_fmus(scenario_fmus, tmp_path):
    return {**scenario_fmus, "SeaWave": _seawave_in_degrees(scenario_fmus["SeaWave"], tmp_path / "SeaWave.fmu")}


WAVE_LINKS = [("theta", "deg", "rad"), ("theta_dot", "deg/s", "rad/s"), ("theta_ddot", "deg/s2", "rad/s2")]


def _declare_conversions(folder, factor="0.017453292519943295", suppress=True):
    for name, _, _ in WAVE_LINKS:
        _edit(folder / SSD_NAME, f'<ssd:Connection startElement="wave" startConnector="{name}" '
                                 f'endElement="isolator" endConnector="{name}"/>',
              f'<ssd:Connection startElement="wave" startConnector="{name}" endElement="isolator" '
              f'endConnector="{name}"{" suppressUnitConversion=" + chr(34) + "true" + chr(34) if suppress else ""}>'
              f'<ssc:LinearTransformation factor="{factor}" offset="0"/></ssd:Connection>')


def test_a_connector_unit_other_than_its_variables_is_refused_with_the_factor(tmp_path, scenario_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    _edit(folder / SSD_NAME, '<ssd:Connector name="theta" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="theta" kind="input">\n            <ssc:Real unit="deg"/>')
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(folder), fmus=scenario_fmus)
    msg = str(exc.value)
    assert '<ssd:Connector name="theta"> of component \'isolator\': unit="deg"' in msg
    assert "QzsIsolator.fmu's theta is in rad (1 deg = 0.0174533 rad)" in msg


def test_a_connector_declaring_its_variables_own_unit_passes(tmp_path, scenario_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    _edit(folder / SSD_NAME, '<ssd:Connector name="theta" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="theta" kind="input">\n            <ssc:Real unit="rad"/>')
    scn = read_scenario(folder)
    assert scn.component("isolator").connector("theta").unit == "rad"
    bind(scn, fmus=scenario_fmus)


def test_a_rate_output_into_an_angle_input_is_refused(tmp_path, scenario_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    _edit(folder / SSD_NAME, 'startElement="isolator" startConnector="phi" endElement="sensor" endConnector="phi"',
          'startElement="isolator" startConnector="phi_dot_" endElement="sensor" endConnector="phi"')
    _edit(folder / SSD_NAME, 'startElement="isolator" startConnector="phi_dot" endElement="sensor" '
                             'endConnector="phi_dot"',
          'startElement="isolator" startConnector="phi" endElement="sensor" endConnector="phi_dot"')
    _edit(folder / SSD_NAME, 'startConnector="phi_dot_"', 'startConnector="phi_dot"')
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(folder), fmus=scenario_fmus)
    msg = str(exc.value)
    assert "isolator.phi_dot [rad/s] -> sensor.phi [rad]" in msg
    assert "different quantities (rad/s is not convertible to rad)" in msg


def test_convertible_units_are_refused_unless_the_conversion_is_declared(tmp_path, degree_fmus):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(folder), fmus=degree_fmus)
    msg = str(exc.value)
    assert "wave.theta [deg] -> isolator.theta [rad]" in msg and "1 deg = 0.0174533 rad" in msg
    assert ('suppressUnitConversion="true" with <ssc:LinearTransformation factor="0.017453292519943295" '
            'offset="0.0"/>') in msg
    # a LinearTransformation without suppressUnitConversion would, in SSP, come on top of an automatic
    # conversion that neither engine makes: refused too
    nosup = copy_scenario("paper-T3-A3", tmp_path / "nosup")
    _declare_conversions(nosup, suppress=False)
    with pytest.raises(RockisoError, match="do not convert units by themselves"):
        bind(read_scenario(nosup), fmus=degree_fmus)
    wrong = copy_scenario("paper-T3-A3", tmp_path / "wrong")
    _declare_conversions(wrong, factor="0.01745")
    with pytest.raises(RockisoError, match=r'the declared conversion factor="0.01745" offset="0.0" is not '
                                           r'1 deg = 0.0174533 rad'):
        bind(read_scenario(wrong), fmus=degree_fmus)


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])
def test_a_declared_conversion_runs_as_the_same_motion_in_radians(engine, tmp_path, degree_fmus, scenario_fmus):
    import math

    import numpy as np

    from rockiso.run import prepare, run_bound

    folder = copy_scenario("paper-T3-A3", tmp_path)
    _declare_conversions(folder)
    # 1.5 "deg": the FMU's amplitude is still declared in rad, with |amplitude| <= pi/2
    _edit(folder / "resources/wave.ssv", f'<ssv:Real value="{math.radians(3.0)!r}"/>', '<ssv:Real value="1.5"/>')
    deg = run_bound(prepare(folder, stop_time=3.0, fmus=degree_fmus), engine=engine)
    rad = run_bound(prepare("paper-T3-A3", stop_time=3.0, sets=[f"wave.amplitude={math.radians(1.5)!r}"],
                            fmus=scenario_fmus), engine=engine)
    assert np.max(np.abs(deg["wave.theta"] - np.degrees(rad["wave.theta"]))) < 1e-12  # deg in the results
    for name in ("isolator.phi", "isolator.psi", "sensor.phi_measured"):
        assert np.max(np.abs(deg[name] - rad[name])) <= 1e-12 * max(1.0, np.max(np.abs(rad[name]))), name
    assert np.max(np.abs(rad["isolator.phi"])) > 1e-4


def test_units_and_conversions_are_written_back_valid_and_unchanged(tmp_path):
    from pathlib import Path

    import fmpy
    import xmlschema

    from rockiso.scenario import Unit, scenario_files

    folder = copy_scenario("paper-T3-A3", tmp_path)
    _declare_conversions(folder)
    _edit(folder / SSD_NAME, '<ssd:Connector name="phi" kind="input">\n            <ssc:Real/>',
          '<ssd:Connector name="phi" kind="input">\n            <ssc:Real unit="rad"/>')
    scn = read_scenario(folder)
    scn.units = {"deg": Unit("deg", (0, 0, 0, 0, 0, 0, 0, 1), 0.017453292519943295),
                 "rad": Unit("rad", (0, 0, 0, 0, 0, 0, 0, 1))}
    files = scenario_files(scn)
    schema = xmlschema.XMLSchema(str(Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"))
    out = tmp_path / "written"
    out.mkdir()
    for rel, data in files.items():
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_bytes(data)
    schema.validate(str(out / SSD_NAME))
    again = read_scenario(out)
    assert again.connections == scn.connections and again.units == scn.units
    assert again.component("sensor").connector("phi").unit == "rad"
    assert [c.factor for c in again.connections[:3]] == [0.017453292519943295] * 3
    assert all(c.suppress_unit_conversion for c in again.connections[:3])


# ------------------------------------------------------------------------ the models' ranges, fuzzed

import dataclasses  # noqa: E402
import math  # noqa: E402

INTERNAL_TEXTS = ("Singular matrix", "ZeroDivisionError", "division by zero", "math domain error",
                  "Numerical result out of range", "cannot convert float", "OverflowError", "nan", "inf")


def edges(meta) -> list:
    """0, tiny, huge, negative and the declared range's edges (the values a careless user types)."""
    if meta["kind"] == "boolean":
        return []
    if meta["kind"] == "integer":
        vals = {0, 1, -1, 2 ** 31 - 1, -2 ** 31}
        for b in (meta["lo"], meta["hi"]):
            if b is not None:
                vals |= {int(b), int(b) + 1, int(b) - 1}
        return sorted(vals)
    vals = {0.0, 5e-324, 1e-300, 1e-12, -5e-324, -1e-300, -1.0, 1e30, -1e30, 1e308, -1e308}
    for b in (meta["lo"], meta["hi"]):
        if b is not None:
            vals |= {float(b), math.nextafter(float(b), math.inf), math.nextafter(float(b), -math.inf)}
    return sorted(vals)


def _fuzz(cls, evaluate):
    """Every parameter of ``cls`` at every edge: either a ParameterError whose message names it (and
    no internal text), or finite results from ``evaluate``."""
    from rockiso.models.validation import ParameterError, parameter_fields

    problems = []
    for f in parameter_fields(cls):
        for v in edges(f.metadata):
            try:
                out = evaluate(cls(**{f.name: v}))
            except ParameterError as exc:
                msg = str(exc)
                # "inf"/"nan" may appear as the value itself ("k = inf"), never as a derived result
                words = [t for t in INTERNAL_TEXTS if t in msg and t not in ("nan", "inf")]
                if f.name not in msg or words:
                    problems.append(f"{f.name}={v!r}: {msg}")
                continue
            except Exception as exc:
                problems.append(f"{f.name}={v!r}: {type(exc).__name__}: {exc}")
                continue
            if out is not None and not all(math.isfinite(x) for x in out):
                problems.append(f"{f.name}={v!r}: non-finite {out}")
    return problems


def test_isolator_parameters_at_their_edges_are_valid_or_refused_by_name():
    # 12 in-range values ended in "Singular matrix", "math domain error", ... (issue 11); 23 more in
    # "joint statics: singular configuration", which named no parameter
    from rockiso.models.qzs_dynamics import FullMechanism
    from rockiso.models.qzs_params import IsolatorParameters

    def evaluate(p):
        FullMechanism(p)
        return [p.h, p.l5, p.joint_load, p.I_phi, p.lambda1, p.lambda2, p.lambda3]

    assert _fuzz(IsolatorParameters, evaluate) == []


def test_sea_wave_parameters_at_their_edges_are_valid_or_refused_by_name():
    # Tp = 5e-324 s and roll_period = 5e-324 s were inside the range and gave theta = NaN (status OK)
    from rockiso.models.sea_wave import SeaWaveParameters

    def evaluate(p):
        rows = []
        for mode in (1, 2, 3):
            e = dataclasses.replace(p, mode=mode).excitation()
            rows += [x for t in (0.0, 5.0, 17.3, 600.0) for x in e(t)]
        return rows

    assert _fuzz(SeaWaveParameters, evaluate) == []


def test_tilt_sensor_parameters_at_their_edges_are_valid_or_refused_by_name():
    # bandwidth = 5e-324 Hz divided by zero; resolution = 5e-324 rad, bias = 1e308 rad, ... made
    # "cannot convert float infinity to integer"
    from rockiso.models.tilt_sensor import TiltSensorStepper

    from rockiso.models.tilt_sensor import TiltSensorParameters

    def evaluate(p):
        s = TiltSensorStepper(p)
        s.start(0.0, 0.01, 0.02, -0.01)
        return [s.advance_to(0.25 * (k + 1), 0.01 + 0.001 * k, 0.02, -0.01, 0.25 * k) for k in range(12)]

    assert _fuzz(TiltSensorParameters, evaluate) == []


# ------------------------------------------------------------------------ the base slave's guard

def _blowup_slave(**params):
    """A slave of the base class whose output is 4 gain at the start and grows by ``gain`` each
    step (mode 1: to inf), or whose step raises a math domain error (mode 2): what the base slave
    must catch, for any FMU built on it."""
    from rockiso.fmu_src.base import RockisoSlave

    class Blowup(RockisoSlave):
        def __init__(self, **kw):
            super().__init__(**kw)
            # (an angle without the motion limit of +-pi: only its overflow is to be caught here)
            self.declare_output("y", "rad", "an output that overflows", limit=math.inf)
            self.declare_parameter("gain", 1.0, "1", "growth per step", 0.0, None)
            self.declare_parameter("mode", 1, "", "1 overflow, 2 math domain error", 1, 2, kind="integer")

        def initialize(self):
            self.y = 4.0 * self.gain

        def step(self, t, h):
            if self.mode == 2:
                math.sqrt(-self.y)
            self.y = self.y * self.gain
            return True

    s = Blowup(instance_name="guard")
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    for k, v in params.items():
        setattr(s, k, v)
    return s


def test_a_step_that_overflows_is_discarded_and_keeps_the_last_finite_output():
    s = _blowup_slave(gain=1e150)
    s.exit_initialization_mode()
    assert s.do_step(0.0, 0.5) is True and s.y == 4e150 * 1e150
    assert s.do_step(0.5, 0.5) is False  # 4e300 * 1e150 = inf
    assert s.y == 4e150 * 1e150  # never a non-finite output with OK: the last finite one is kept
    last = s.log_queue[-1]
    assert last.status == 2  # fmi2Discard
    assert "the step from t = 0.5 s (h = 0.5 s) gave y = inf rad, not a finite value" in last.msg
    assert "parameters set away from their defaults: gain = 1e+150" in last.msg


def test_a_step_that_raises_a_math_error_is_discarded_in_words():
    s = _blowup_slave(mode=2)
    s.exit_initialization_mode()
    assert s.do_step(0.0, 0.1) is False
    msg = s.log_queue[-1].msg
    assert "failed: a math function got an argument outside its domain" in msg
    assert "math domain error" not in msg and "mode = 2" in msg


def test_a_non_finite_start_value_is_refused_naming_the_output():
    from rockiso.models.validation import ParameterError

    s = _blowup_slave(gain=1e308)
    with pytest.raises(ParameterError, match=r"y cannot be derived from the parameters; given gain = 1e\+308: "
                                             r"it is inf at the start time, not a finite value"):
        s.exit_initialization_mode()


# ------------------------------------------------------------------------ non-finite outputs in a run

PROBE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class RockisoTestProbe(Fmi2Slave):
    """A third-party FMU without rockiso's guard: y = 0.01 until t_bad, then NaN, with status OK."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.01
        self.t_bad = 0.05
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("t_bad", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))

    def do_step(self, t, h):
        self.y = float("nan") if t + h > self.t_bad + 1e-12 else 0.01
        return True
'''


@pytest.fixture(scope="module")
def probe_fmu(tmp_path_factory):
    import subprocess
    import sys

    folder = tmp_path_factory.mktemp("probe")
    script = folder / "rockiso_test_probe.py"
    script.write_text(PROBE)
    # in a child process, as rockiso.build does: in this one, 'pythonfmu' may be the copy an FMU's
    # resources put on sys.path, which has no binaries to package
    subprocess.run([sys.executable, "-c", "import sys; from pythonfmu.builder import FmuBuilder; "
                    "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])", str(script), str(folder)],
                   check=True, capture_output=True)
    return folder / "RockisoTestProbe.fmu"


def _with_probe(tmp_path, connected: bool):
    folder = copy_scenario("paper-T3-A3", tmp_path)
    _edit(folder / SSD_NAME, "</ssd:Elements>",
          '<ssd:Component name="probe" type="application/x-fmu-sharedlibrary" '
          'source="resources/RockisoTestProbe.fmu"><ssd:Connectors><ssd:Connector name="y" kind="output">'
          '<ssc:Real/></ssd:Connector></ssd:Connectors></ssd:Component></ssd:Elements>')
    if connected:
        _edit(folder / SSD_NAME, 'startElement="isolator" startConnector="phi" endElement="sensor"',
              'startElement="probe" startConnector="y" endElement="sensor"')
    return folder


@pytest.mark.parametrize("engine", ["fmpy", "libcosim"])
@pytest.mark.parametrize("connected", [False, True])
def test_a_run_whose_output_becomes_nan_stops_naming_the_component_variable_and_time(
        engine, connected, tmp_path, scenario_fmus, probe_fmu):
    # issue 11: an output that became NaN ran on (or was blamed on the FMU it was fed to:
    # wave.Tp=1e-300 was reported as the sensor's "cannot convert float NaN to integer")
    from rockiso.run import prepare, run_bound

    bound = prepare(_with_probe(tmp_path, connected), stop_time=2.0,
                    fmus={**scenario_fmus, "RockisoTestProbe": probe_fmu})
    with pytest.raises(RockisoError) as exc:
        run_bound(bound, engine=engine)
    msg = str(exc.value)
    assert msg.startswith("component 'probe': output y became nan at t = 0.06 s; the run is stopped"), msg
    if connected and engine == "fmpy":  # the sensor refused the NaN it was fed: said after the cause
        assert "(then component 'sensor'" in msg and "phi = nan" in msg
    # (libcosim steps in chunks of 1 % of the run here: the NaN is found before the sensor's refusal)


def test_a_nan_run_leaves_the_out_folder_as_it_was(tmp_path, scenario_fmus, probe_fmu, fmu_env):
    from rockiso.run import prepare, run_to_folder

    out = tmp_path / "out"
    run_to_folder(prepare("paper-T3-A3", stop_time=1.0, fmus=scenario_fmus), out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    bound = prepare(_with_probe(tmp_path, True), stop_time=2.0,
                    fmus={**scenario_fmus, "RockisoTestProbe": probe_fmu})
    with pytest.raises(RockisoError, match="output y became nan"):
        run_to_folder(bound, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "paper-T3-A3"]  # no staging left
