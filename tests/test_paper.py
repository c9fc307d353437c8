"""rockiso paper: the reproduction report, checked against the reference figures of docs/derivation.md
(computed independently of this module, by the implementation those figures come from)."""
import json
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    r = subprocess.run([sys.executable, "-m", "rockiso", "paper", "--out", str(out)], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "## The four experiments" in r.stdout
    return out, json.loads((out / "report.json").read_text())


@pytest.mark.slow
def test_files(report):
    out, _ = report
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["statics.png", "frequency_response.png", "damping.png", "experiments.png", "report.md", "report.json"])
    for name in ("statics.png", "frequency_response.png", "damping.png", "experiments.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "| paper, experiment | 7 | 0.62 | 2.7 | 0.43 |" in md


@pytest.mark.slow
def test_figures_match_the_derivation(report):
    _, r = report
    assert r["statics"]["h_c"] * 1e3 == pytest.approx(-36.870, abs=1e-3)
    fr = r["frequency_response"]["Theta=0.26"]  # zeta = 0.17
    assert (fr["up_jump"], fr["down_jump"]) == pytest.approx((0.649, 0.776), abs=2e-3)
    assert fr["T_R_sqrt2_dB"] == pytest.approx(-11.9, abs=0.06)
    exp = r["experiments"]
    c2 = next(v for k, v in exp.items() if k.startswith("C2"))
    d = next(v for k, v in exp.items() if k.startswith("D"))
    a = next(v for k, v in exp.items() if k.startswith("A"))
    # docs/derivation.md section 5: C2 5.5 deg, 1.07 deg, -, 1.07 deg; D 84.9 % (2.26 deg) and 0.45 deg;
    # A 15.0 and 3.00 deg
    assert c2["T=12s A=15deg"] == pytest.approx(5.5, abs=0.03)
    assert c2["T=12s A=3deg"] == pytest.approx(1.07, abs=0.01)
    assert c2["T=3s A=3deg"] == pytest.approx(1.07, abs=0.01)
    assert d["T=12s A=15deg"] == pytest.approx(15 * (1 - 0.849), abs=0.02)
    assert d["T=12s A=3deg"] == pytest.approx(0.45, abs=0.01)
    assert a["T=12s A=15deg"] == pytest.approx(15.0, abs=0.02) and a["T=3s A=3deg"] == pytest.approx(2.99, abs=0.01)
    # Fig. 12, C2 row: 2.84 / 2.87 / 2.90 / 2.92 deg
    assert list(r["fig12"].values()) == pytest.approx([2.84, 2.87, 2.90, 2.92], abs=0.011)


def test_bad_arguments():
    r = subprocess.run([sys.executable, "-m", "rockiso", "paper", "--periods", "3"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "--periods = 3 is out of range: valid is 8 <= periods <= 2000" in r.stderr
