"""The cross-cutting file rules (rockiso.files): several files written so that all take their new
content or none does, a result folder swapped in whole, strict JSON, temporary items locked while a
live process holds them (and only then kept), the up-front check of an output folder."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from rockiso import files
from rockiso.errors import RockisoError


def test_json_files_never_hold_nan_or_infinity():
    from rockiso.files import json_bytes

    text = json_bytes({"a": float("nan"), "b": [float("inf"), 1.5], "c": {"d": -float("inf")}})
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": {"d": None}}
    assert b"NaN" not in text and b"Infinity" not in text


_HOLDER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from rockiso import files
    with files.temp_folder("rockiso-run-", dir=sys.argv[1]) as tmp:
        staging = files.staging_folder(Path(sys.argv[2]))
        print(tmp, staging, flush=True)
        time.sleep(600)
""")


def test_a_live_runs_temporaries_are_never_removed(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(tmp_path), str(tmp_path / "out")],
                              stdout=subprocess.PIPE, text=True)
    try:
        tmp, staging = map(Path, holder.stdout.readline().split())
        assert files.clean_stale_temp_folders("rockiso-run-", tmp_path) == []
        assert files.clean_stale_beside(tmp_path / "out") == []
        assert tmp.is_dir() and staging.is_dir()
    finally:
        holder.kill()
        holder.wait()
    assert files.clean_stale_temp_folders("rockiso-run-", tmp_path) == [tmp]
    assert files.clean_stale_beside(tmp_path / "out") == [staging]
    assert list(tmp_path.iterdir()) == []


def test_several_files_take_their_new_content_together_or_not_at_all(tmp_path):
    old = {"a.txt": b"old a", "b.txt": b"old b"}
    for name, data in old.items():
        (tmp_path / name).write_bytes(data)
    # the second file cannot be written (not bytes): the first must not have taken its new content
    with pytest.raises(TypeError):
        files.atomic_write_files(tmp_path, {"a.txt": b"new a", "b.txt": "not bytes"})
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old  # and no temporary file left
    paths = files.atomic_write_files(tmp_path, {"a.txt": b"new a", "b.txt": b"new b"})
    assert {n: p.read_bytes() for n, p in paths.items()} == {"a.txt": b"new a", "b.txt": b"new b"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


def test_a_staging_folder_takes_the_place_of_its_target_whole(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "old.csv").write_text("old")
    staging = files.staging_folder(target)
    assert staging.parent == tmp_path and staging.name.startswith(".out.")
    (staging / "new.csv").write_text("new")
    files.swap_in(staging, target)
    assert [p.name for p in target.iterdir()] == ["new.csv"]  # the old set gone, not merged
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # nothing left beside it


def test_an_output_folder_that_cannot_be_made_is_refused_naming_the_option_and_the_path(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(RockisoError, match=f"^--out: {re.escape(str(blocker))} exists and is not a folder$"):
        files.check_writable_folder(blocker / "sub" / "out", "--out")
    files.check_writable_folder(tmp_path / "new" / "out", "--out")  # its nearest ancestor is writable
    assert not (tmp_path / "new").exists()  # a check, not a creation
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(RockisoError, match=f"^--out: {re.escape(str(locked))} is not writable$"):
            files.check_writable_folder(locked / "out", "--out")
