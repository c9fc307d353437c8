"""The statics and simulate commands, run as a user runs them (a subprocess of the installed CLI)."""
import json
import math
import subprocess
import sys

import pytest

from rockiso.models import qzs_mechanism as mech
from rockiso.models.qzs_params import IsolatorParameters


def rockiso(*args):
    return subprocess.run([sys.executable, "-m", "rockiso", *args], capture_output=True, text=True,
                          timeout=300)


def test_statics_json():
    r = rockiso("statics", "--h", "-0.02", "--k", "1000", "--phi", str(math.pi / 12), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["h_crit"] * 1e3 == pytest.approx(-36.870, abs=1e-3)
    assert out["torque"] == pytest.approx(1.2873, rel=1e-3)
    assert out["stiffness"] == pytest.approx(4.822, rel=1e-3)
    for key in ("I_eff", "C0", "lambda1", "lambda2", "lambda3"):
        assert key in out
    d = json.loads(rockiso("statics", "--json").stdout)
    assert (d["I_eff"], d["C0"]) == pytest.approx((0.6407, 0.2277), abs=1e-4)
    assert (d["lambda1"], d["lambda2"], d["lambda3"]) == pytest.approx(
        (0.026129, -0.0054734, 0.00034795), rel=3e-5)


def test_statics_table():
    r = rockiso("statics")
    assert r.returncode == 0 and "critical height h_c" in r.stdout and "N m/rad" in r.stdout


def test_simulate_json_matches_the_model():
    r = rockiso("simulate", "--model", "reduced", "--period", "3", "--amplitude", "3", "--c", "0",
                "--c-t", "0.0669", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    # docs/derivation.md section 5, model B: 0.267 deg at T = 3 s, 3 deg
    assert math.degrees(out["amplitude"]) == pytest.approx(0.267, abs=0.003)
    assert out["reduction"] == pytest.approx(1 - out["amplitude"] / math.radians(3), rel=1e-12)


def test_simulate_table_default_full_model():
    r = rockiso("simulate", "--period", "12", "--amplitude", "15", "--stop-time", "240")
    assert r.returncode == 0, r.stderr
    assert "reduction 1 - |phi|/|theta| = 63." in r.stdout


@pytest.mark.parametrize("args, message", [
    (("statics", "--k", "-3"), "k = -3.0 N/m is out of range: valid is 0 N/m <= k <= 1e+08 N/m"),
    (("statics", "--k", "abc"), "argument --k: 'abc' is not a number"),
    (("statics", "--h", "nan"), "argument --h: 'nan' is not a finite number"),
    (("simulate", "--period", "0", "--amplitude", "3"), "--period = 0.0 s is out of range"),
    (("simulate", "--period", "12", "--amplitude", "3", "--stop-time", "10"), "--stop-time = 10.0 s"),
    (("simulate", "--period", "12", "--amplitude", "3", "--c", "-1"), "c = -1.0 N.s/m is out of range"),
    (("simulate", "--period", "12"), "the following arguments are required: --amplitude"),
])
def test_bad_arguments_give_one_line_error(args, message):
    r = rockiso(*args)
    assert r.returncode != 0
    assert message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert r.stdout == ""
