"""The scatter diagram reader (rockiso/analysis/scatter.py) and the table rockiso ships: its total and
marginals against the benchmark dataset it was binned from, a user's own table from any folder, and
bad tables refused in one line naming the file, the line and what is valid."""
from __future__ import annotations

import numpy as np
import pytest

from rockiso.analysis.scatter import BUNDLED, BUNDLED_NAME, parse_scatter, read_scatter
from rockiso.errors import RockisoError

# The marginals of dataset A (NDBC 44007, 1996-2005, 82,805 hourly sea states) binned by numpy from the
# benchmark file (np.histogram of column 2 in 0.5 m bins, of column 3 in 1 s bins from 2 s; 2026-12-24)
HS_MARGINAL = [17346, 38703, 15421, 6044, 2683, 1153, 672, 347, 195, 110, 77, 23, 22, 5, 4]
TZ_MARGINAL = [813, 12256, 26535, 19958, 12319, 6510, 3024, 1035, 262, 68, 23, 2]


def test_the_bundled_table_and_its_marginals():
    sd = read_scatter(BUNDLED_NAME)
    assert sd.kind == "Tz" and sd.path == str(BUNDLED)
    assert sd.total == 82805  # the benchmark paper's count of dataset A
    rows, cols = sd.marginals()
    assert rows.tolist() == HS_MARGINAL and cols.tolist() == TZ_MARGINAL
    assert sum(HS_MARGINAL) == sum(TZ_MARGINAL) == 82805
    assert sd.hs[0] == 0.25 and sd.periods[0] == 2.5 and np.all(np.diff(sd.hs) == 0.5)
    cells = sd.cells()
    assert len(cells) == 94 and sum(c.probability for c in cells) == pytest.approx(1.0, abs=1e-12)
    assert "NDBC station 44007" in sd.source and "a1561fe" in sd.source


def test_a_users_table_from_any_folder(tmp_path, monkeypatch):
    table = tmp_path / "deep" / "my site.csv"
    table.parent.mkdir()
    table.write_text("# my site\n# source: a hindcast\nHs [m] \\ Tp [s],6,8,10\n1,10,20,0\n2,0,5.5,4.5\n")
    monkeypatch.chdir(tmp_path)
    sd = read_scatter("deep/my site.csv")
    assert sd.kind == "Tp" and sd.total == 40 and sd.source == "a hindcast" and sd.name == "my site"
    assert [(c.hs, c.period, c.probability) for c in sd.cells()] == [
        (1.0, 6.0, 0.25), (1.0, 8.0, 0.5), (2.0, 8.0, 5.5 / 40), (2.0, 10.0, 4.5 / 40)]


BAD = {
    "no axes": ("Hs,1,2\n1,1,1\n", ["line 1", "must name the axes", "Tz"]),
    "bad number": ("Hs \\ Tz,5,6\n1,2,x\n", ["line 2", "column 3", "'x' is not a number"]),
    "negative": ("Hs \\ Tz,5,6\n1,2,-1\n", ["line 2", "occurrence >= 0"]),
    "digits of another script": ("Hs \\ Tz,5,6\n1,2,٣\n", ["line 2", "not a number"]),
    "short row": ("Hs \\ Tz,5,6\n1,2\n", ["line 2", "2 cells; valid is 3"]),
    "periods not increasing": ("Hs \\ Tz,6,5\n1,2,3\n", ["the Tz columns must increase"]),
    "nothing occurs": ("Hs \\ Tz,5,6\n1,0,0\n", ["every occurrence is 0"]),
    "zero period": ("Hs \\ Tz,0,6\n1,2,3\n", ["column 2", "positive"]),
    "empty": ("# only a comment\n", ["no table"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_tables_are_one_line(case):
    text, words = BAD[case]
    with pytest.raises(RockisoError) as e:
        parse_scatter(text, "--scatter t.csv")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("--scatter t.csv")
    for w in words:
        assert w in msg, msg


def test_files_that_are_not_tables(tmp_path):
    for path, words in ((tmp_path / "none.csv", ["cannot be read"]), (tmp_path, ["not a file"])):
        with pytest.raises(RockisoError) as e:
            read_scatter(path)
        assert all(w in str(e.value) for w in words), str(e.value)
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(RockisoError, match="not UTF-8"):
        read_scatter(binary)


def test_a_cell_over_the_csv_field_limit_and_a_name_the_os_refuses_are_one_line(tmp_path):
    """A cell over 128 KiB was a _csv.Error traceback out of rockiso operability."""
    big = tmp_path / "big.csv"
    big.write_text("Hs [m] \\ Tz [s],5,6\n1.0,\"" + "x" * 200_000 + "\",1\n")
    with pytest.raises(RockisoError, match=r"--scatter .*big.csv, line 2: not a CSV line \(field larger than field"):
        read_scatter(big)
    with pytest.raises(RockisoError, match=r"cannot be read \(File name too long\)"):
        read_scatter(tmp_path / ("a" * 300 + ".csv"))
