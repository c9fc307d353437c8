"""Sweep inputs. Every parameter type sweeps, writes and resumes (a Boolean axis failed in
csv_bytes); a resumed row counts as done only when it is complete and finite."""
from __future__ import annotations

import csv
import math

import pytest

from cosim_helpers import fmu_env, scenario_fmus, sweep  # noqa: F401
from rockiso.sweep import parse_axis
from rockiso.errors import RockisoError

STOP = 2.0


@pytest.fixture(scope="module")
def fmu_dir(built_fmus):
    return next(iter(built_fmus.values())).parent


@pytest.fixture(scope="module")
def boolean_sweep(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweeps") / "bool"
    res = sweep("paper-T3-A3", [parse_axis("isolator.use_rate_inputs=true,false"),
                                parse_axis("isolator.integrator=1,2")],
                stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out)
    return res, out


def test_a_boolean_and_an_integer_axis_sweep_and_are_written(boolean_sweep):
    res, out = boolean_sweep
    assert not res.failed, res.failed
    assert len(res.rows) == 4
    with (out / "sweep.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["isolator.use_rate_inputs"] for r in rows] == ["true", "true", "false", "false"]
    assert [r["isolator.integrator"] for r in rows] == ["1.0", "2.0", "1.0", "2.0"]  # numbers as repr(float)
    # the two integrators agree on the same case; the rate inputs change the result a little
    amp = {(r["isolator.use_rate_inputs"], r["isolator.integrator"][0]): float(r["isolator.phi:steady_amplitude"])
           for r in rows}
    assert amp[("true", "1")] == pytest.approx(amp[("true", "2")], rel=1e-3)
    assert (out / "sweep.png").is_file()


def test_a_boolean_sweep_resumes_with_nothing_to_run(boolean_sweep, fmu_dir):
    res, out = boolean_sweep
    ran = []
    again = sweep("paper-T3-A3", [parse_axis("isolator.use_rate_inputs=true,false"),
                                  parse_axis("isolator.integrator=1,2")],
                  stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out,
                  on_event=lambda e: ran.append(e))
    assert [r["case"] for r in again.rows] == [0, 1, 2, 3]
    assert not any(getattr(e, "kind", "") == "started" for e in ran)


def _damaged(out, change):
    path = out / "sweep.csv"
    lines = path.read_text().splitlines(keepends=True)
    head = next(csv.reader([lines[0]]))
    col = head.index("isolator.phi:steady_amplitude")
    lines[2] = change(lines[2], col)
    path.write_text("".join(lines))


@pytest.mark.parametrize("change", [
    lambda line, col: ",".join(v if i != col else "nan" for i, v in enumerate(next(csv.reader([line])))) + "\n",
    lambda line, col: ",".join(v if i != col else "inf" for i, v in enumerate(next(csv.reader([line])))) + "\n",
    lambda line, col: ",".join(v if i != col else "1e999" for i, v in enumerate(next(csv.reader([line])))) + "\n",
    lambda line, col: ",".join(v if i != col else "" for i, v in enumerate(next(csv.reader([line])))) + "\n",
    lambda line, col: line[:len(line) // 2],  # a last line cut in half (written last: see below)
], ids=["nan", "inf", "1e999", "emptied", "half"])
def test_a_resumed_row_counts_as_done_only_when_complete_and_finite(fmu_dir, tmp_path, change):
    axes = [parse_axis("isolator.k=150,200")]
    out = tmp_path / "s"
    sweep("paper-T3-A3", axes, stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out)
    _damaged(out, change)  # row of case 1, the file's last line
    res = sweep("paper-T3-A3", axes, stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out)
    row = next(r for r in res.rows if r["case"] == 1)
    assert math.isfinite(row["isolator.phi:steady_amplitude"]) and not row["error"]
    with (out / "sweep.csv").open(newline="") as f:
        again = list(csv.DictReader(f))
    assert len(again) == 2 and all(math.isfinite(float(r["isolator.phi:steady_amplitude"])) for r in again)


def test_an_integer_outside_32_bits_in_a_sweep_is_refused_before_any_case_runs(scenario_fmus, fmu_env):
    from rockiso.sweep import parse_axis

    with pytest.raises(RockisoError, match=r"sensor\.seed=4294967297.*-2147483648\.\.2147483647"):
        sweep("sea-state-5", [parse_axis("sensor.seed=1,4294967297")], stop_time=0.1,
              fmu_dir=fmu_env)


# ----------------------------------------------------------------------------- a resumed row is checked
def test_a_finite_value_edited_into_sweep_csv_is_run_again_not_trusted(fmu_dir, tmp_path):
    """Each row carries a check of its cells and the sweep's fingerprint: a plausible number edited
    in (which the completeness checks above cannot see) makes the row run again, and says so."""
    axes = [parse_axis("isolator.k=150,200")]
    out = tmp_path / "s"
    first = sweep("paper-T3-A3", axes, stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out)
    good = next(r for r in first.rows if r["case"] == 1)["isolator.phi:steady_amplitude"]
    _damaged(out, lambda line, col: ",".join(v if i != col else "0.5" for i, v in
                                             enumerate(next(csv.reader([line])))) + "\n")
    events = []
    res = sweep("paper-T3-A3", axes, stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out,
                on_event=events.append)
    said = [e.message for e in events if e.kind == "resumed"]
    assert any("1 row of" in m and "(case 1) do not match their check" in m for m in said), said
    assert [e.case for e in events if e.kind == "started"] == [1]  # only the edited row ran again
    row = next(r for r in res.rows if r["case"] == 1)
    assert row["isolator.phi:steady_amplitude"] == good
    # a row copied in from another sweep (another fingerprint) is no more trusted than an edited one
    from rockiso.sweep.store import row_check

    assert row_check("a", ["1", "2"]) != row_check("b", ["1", "2"]) != row_check("a", ["1", "3"])


def test_a_sweep_csv_field_over_128_kib_is_one_line(fmu_dir, tmp_path):
    axes = [parse_axis("isolator.k=150,200")]
    out = tmp_path / "s"
    sweep("paper-T3-A3", axes, stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out)
    _damaged(out, lambda line, col: line.rstrip("\n") + '"' + "x" * 200_000 + '"\n')
    with pytest.raises(RockisoError, match=r"cannot resume from its sweep.csv \(line \d+: field larger than field "
                                           r"limit .*use --restart"):
        sweep("paper-T3-A3", axes, stop_time=STOP, workers=2, fmu_dir=fmu_dir, out=out)


def test_an_error_text_is_kept_as_one_bounded_line():
    from rockiso.sweep.store import MAX_ERROR_CHARS, error_cell

    cell = error_cell("RockisoError: " + "y" * 300_000 + "\nsecond line")
    assert len(cell) <= MAX_ERROR_CHARS and "\n" not in cell and cell.endswith("chars)")
    assert error_cell("short") == "short"
