"""Where commands write.

Sweeps (and assess, design, which run on them) write only into a new folder or one of their own
earlier runs, and leave nothing (no .sweep.lock) when they cannot write at all. Every command that
writes checks its output folder and the temporary folder before it works: a full disk or a
read-only one is one line naming the path at once (the work is not started: the function that does
it is replaced by one that fails the test), and a $TMPDIR that cannot be written is an error naming
it, not Python's silent fall-back to /tmp.

Full and read-only disks are small tmpfs mounts (root and mount(8) needed; skipped elsewhere): a
folder made read-only with chmod stops no one here, since the tests run as root.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from cosim_helpers import fmu_env, scenario_fmus  # noqa: F401
from rockiso.cli import main


def _mount(path, *options):
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", ",".join(("size=256k",) + options), "tmpfs", str(path)],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {r.stderr.decode().strip()}")


@pytest.fixture
def full_disk(tmp_path):
    """A 256 kB tmpfs, filled to the last byte."""
    mnt = tmp_path / "full"
    _mount(mnt)
    try:
        fd = os.open(mnt / "filler", os.O_WRONLY | os.O_CREAT)
        try:
            while True:
                os.write(fd, b"x" * 4096)
        except OSError:
            pass
        finally:
            os.close(fd)
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.fixture
def read_only_disk(tmp_path):
    mnt = tmp_path / "ro"
    _mount(mnt, "ro")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _one_line(argv, capsys) -> str:
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, (code, err[-10:])
    return err[0]


# ---------------------------------------------------------------------------- class 2: sweeps' --out

SWEEP = ["sweep", "paper-T3-A3", "--param", "isolator.k=150,250", "--stop-time", "0.2", "--workers", "1"]


def _foreign(folder, files):
    folder.mkdir()
    for name, text in files.items():
        (folder / name).write_text(text)
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.mark.parametrize("files, why", [
    # the case: a sweep.png and a sweep.json that were no sweep's were overwritten
    ({"sweep.json": '{"my": "data"}', "sweep.png": "not a plot"}, "its sweep.json is not a sweep's"),
    ({"sweep.json": "garbage"}, "its sweep.json is not a sweep's"),
    ({"sweep.png": "mine"}, "it holds sweep.png but no sweep.json of a sweep"),
    ({"sweep.csv": "a,b\n1,2\n"}, "it holds sweep.csv but no sweep.json of a sweep"),
    ({"notes.txt": "keep me"}, "it holds other files than a sweep's (notes.txt)"),
    ({"results.csv": "time\n0\n", "summary.json": "{}"}, "it holds other files than a sweep's (results.csv, summary.json)"),
])
def test_a_sweep_refuses_a_folder_that_is_not_a_sweeps(files, why, tmp_path, capsys, fmu_env):
    out = tmp_path / "out"
    before = _foreign(out, files)
    line = _one_line([*SWEEP, "--out", str(out)], capsys)
    assert f"--out {out}: not a sweep's folder: {why}" in line, line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # untouched, no .sweep.lock


@pytest.mark.parametrize("command, extra", [
    ("assess", ["--duration", "20", "--seeds", "1"]),
    ("design", ["--vary", "isolator.dh=0,1e-4", "--duration", "20", "--seeds", "1"]),
])
def test_assess_and_design_refuse_a_folder_that_is_not_theirs(command, extra, tmp_path, capsys, fmu_env):
    out = tmp_path / "out"
    before = _foreign(out, {"sweep.json": '{"x": 1}', "report.md": "mine"})
    line = _one_line([command, *extra, "--out", str(out)], capsys)
    assert "not a sweep's folder: it holds other files than a sweep's (report.md)" in line, line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.slow
def test_a_sweep_still_resumes_in_its_own_folder(tmp_path, capsys, fmu_env):
    out = tmp_path / "out"
    assert main([*SWEEP, "--out", str(out)]) == 0
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["n_cases"] == 2
    capsys.readouterr()
    assert main([*SWEEP, "--out", str(out)]) == 0  # its own folder: resumed, nothing to run
    assert "nothing to run" in capsys.readouterr().err


def test_a_sweep_on_a_full_disk_leaves_nothing(full_disk, capsys, fmu_env):
    before = sorted(p.name for p in full_disk.iterdir())
    line = _one_line([*SWEEP, "--out", str(full_disk / "new")], capsys)
    assert f"cannot write into {full_disk}: No space left on device" in line, line
    assert sorted(p.name for p in full_disk.iterdir()) == before  # no .sweep.lock, no folder


def test_a_sweep_that_cannot_write_its_definition_leaves_no_lock(tmp_path, capsys, fmu_env, monkeypatch):
    # the disk fills between the check and the first write: the lock was the only thing left behind
    import rockiso.files as files

    def full(path, data):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(files, "atomic_write_bytes", full)
    out = tmp_path / "out"
    line = _one_line([*SWEEP, "--out", str(out)], capsys)
    assert "No space left on device" in line, line
    assert not out.exists()


# ---------------------------------------------------------------- class 3: every writer checks first

def _never(*args, **kwargs):
    raise AssertionError("the work started although its output folder cannot be written")


WRITERS = [
    (["calibrate", "--periods", "8"], "rockiso.analysis.calibrate", "calibrate"),
    (["paper"], "rockiso.analysis.paper", "reproduce"),
    (["frf", "--amplitude", "3", "--points", "2"], "rockiso.analysis.frf", "run_frf"),
    (["linear", "paper-T3-A3"], "rockiso.analysis.linear_compare", "run_linear"),
    (["run", "paper-T3-A3", "--stop-time", "0.1"], "rockiso.run", "run_to_folder"),
    (["assess", "--duration", "20", "--seeds", "1"], "rockiso.analysis.assess", "assess"),
    (["design", "--vary", "isolator.dh=0,1e-4", "--duration", "20", "--seeds", "1"], "rockiso.analysis.design", "design"),
    ([*SWEEP], "rockiso.sweep.runner", "make_cases"),
    (["build"], "rockiso.build", "build_fmu"),
]


@pytest.mark.parametrize("argv, module, function", WRITERS, ids=[w[0][0] for w in WRITERS])
@pytest.mark.parametrize("disk", ["full_disk", "read_only_disk"])
def test_every_writer_checks_its_out_before_it_works(argv, module, function, disk, request, capsys, fmu_env,
                                                     monkeypatch):
    import importlib

    mnt = request.getfixturevalue(disk)
    monkeypatch.setattr(importlib.import_module(module), function, _never)
    before = sorted(p.name for p in mnt.iterdir())
    line = _one_line([*argv, "--out", str(mnt / "out")], capsys)
    why = "No space left on device" if disk == "full_disk" else "Read-only file system"
    assert str(mnt) in line and why in line, line
    assert sorted(p.name for p in mnt.iterdir()) == before


def test_export_checks_its_file_before_it_works(full_disk, capsys, fmu_env, monkeypatch):
    import rockiso.export as export

    monkeypatch.setattr(export, "write_ssp", _never)
    line = _one_line(["export", "paper-T3-A3", "--out", str(full_disk / "x.ssp")], capsys)
    assert f"--out {full_disk / 'x.ssp'}: cannot write into {full_disk}: No space left on device" in line, line


# ----------------------------------------------------------------------------- class 3: $TMPDIR

def rockiso(*args, env):
    return subprocess.run([sys.executable, "-m", "rockiso", *args], capture_output=True, text=True,
                          timeout=300, env=env)


@pytest.mark.parametrize("case", ["missing", "a_file", "full", "read_only"])
def test_a_tmpdir_that_cannot_be_written_is_an_error_naming_it(case, tmp_path, request, fmu_env):
    if case == "missing":
        tmp = tmp_path / "nowhere"
    elif case == "a_file":
        tmp = tmp_path / "file"
        tmp.write_text("")
    else:
        tmp = request.getfixturevalue("full_disk" if case == "full" else "read_only_disk")
    out = tmp_path / "out"
    for var in ("TMPDIR", "TEMP"):
        env = {k: v for k, v in os.environ.items() if k not in ("TMPDIR", "TEMP", "TMP")}
        env[var] = str(tmp)
        r = rockiso("run", "paper-T3-A3", "--stop-time", "0.1", "--out", str(out), env=env)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
        assert f"{var}={tmp}" in lines[0] and f"set {var} to a writable folder" in lines[0], lines
        assert not out.exists()


def test_commands_that_write_nothing_do_not_need_a_tmpdir(tmp_path):
    env = dict(os.environ, TMPDIR=str(tmp_path / "nowhere"))
    r = rockiso("statics", "--json", env=env)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["k"] == 200.0


# ------------------------------------------------------- class 3: every writer checks for its room

@pytest.fixture
def small_empty_disk(tmp_path):
    """A 256 kB tmpfs with nothing on it: room for a probe, not for most result sets."""
    mnt = tmp_path / "small"
    _mount(mnt)
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_the_space_check_compares_the_need_with_the_free_bytes(small_empty_disk):
    from rockiso.errors import RockisoError
    from rockiso.files import check_writable_folder

    free = __import__("shutil").disk_usage(small_empty_disk).free
    assert 200_000 < free <= 256 * 1024
    check_writable_folder(small_empty_disk / "new", "--out x", free - 4096, "the test's files")  # fits
    with pytest.raises(RockisoError) as exc:
        check_writable_folder(small_empty_disk / "new", "--out x", free + 4096, "the test's files")
    assert str(exc.value) == (f"--out x: {small_empty_disk} has 256.0 kiB free; the test's files need up to "
                              f"{(free + 4096) / 1024:.1f} kiB: free some space or choose another folder")
    assert list(small_empty_disk.iterdir()) == []  # the probe is gone


# each writer's estimate of what it writes (measured sizes in the comments where they are set), and
# what it names
ROOM = [
    (["build"], "rockiso.build", "build_fmu", "3 FMUs need up to 6.0 MiB"),
    (["linear", "paper-T3-A3"], "rockiso.analysis.linear_compare", "run_linear",
     "linear.json and its plots need up to 1.0 MiB"),
    (["calibrate", "--periods", "8"], "rockiso.analysis.calibrate", "calibrate",
     "the calibration's files and scenarios need up to 2.0 MiB"),
    (["frf", "--amplitude", "3", "--points", "100"], "rockiso.analysis.frf", "run_frf",
     "frf.json, frf.csv and frf.png of 100 frequencies need up to 1.4 MiB"),
    (["paper"], "rockiso.analysis.paper", "reproduce", "the figures and the report need up to 1.0 MiB"),
    ([*SWEEP], "rockiso.sweep.runner._SweepRun", "run", "the plots of 2 cases need up to 2.0 MiB"),
    (["assess", "--duration", "20", "--seeds", "1"], "rockiso.sweep.runner._SweepRun", "run",
     "the plots of 1 case need up to 2.0 MiB"),
    (["design", "--vary", "isolator.dh=0,1e-4", "--duration", "20", "--seeds", "1"],
     "rockiso.sweep.runner._SweepRun", "run", "the plots of 2 cases need up to 2.0 MiB"),
]


@pytest.mark.parametrize("argv, where, function, need", ROOM, ids=[r[0][0] for r in ROOM])
def test_every_writer_checks_for_the_room_its_results_take(argv, where, function, need, small_empty_disk,
                                                          capsys, fmu_env, monkeypatch):
    import importlib

    module, _, cls = where.partition("._")
    target = importlib.import_module(module)
    if cls:
        target = getattr(target, "_" + cls)
    monkeypatch.setattr(target, function, _never)
    line = _one_line([*argv, "--out", str(small_empty_disk / "out")], capsys)
    assert f"--out {small_empty_disk / 'out'}: {small_empty_disk} has 256.0 kiB free; " in line, line
    assert need in line, line
    assert list(small_empty_disk.iterdir()) == []


def test_export_checks_for_the_room_of_its_fmus(small_empty_disk, capsys, fmu_env, monkeypatch, scenario_fmus):
    import rockiso.export as export

    monkeypatch.setattr(export, "write_ssp", _never)
    need = sum(p.stat().st_size for p in scenario_fmus.values()) + (1 << 20)  # the three FMUs, and 1 MiB
    out = small_empty_disk / "x.ssp"
    line = _one_line(["export", "paper-T3-A3", "--out", str(out)], capsys)
    assert line.endswith(f"--out {out}: {small_empty_disk} has 256.0 kiB free; the archive and its FMUs need up "
                         f"to {need / 2**20:.1f} MiB: free some space or choose another folder"), line


def test_a_writer_whose_results_fit_goes_on(small_empty_disk, capsys, fmu_env):
    # a short run's results (a few kB) fit in the 256 kB: the check refuses only what cannot fit
    assert main(["run", "paper-T3-A3", "--stop-time", "0.1", "--out", str(small_empty_disk / "out")]) == 0
    assert (small_empty_disk / "out" / "results.csv").exists()


# ---------------------------------------------------------------------------- --out replaces only rockiso's own
@pytest.mark.parametrize("content", [b"precious", b"PK\x05\x06" + b"\x00" * 18, None], ids=["text", "empty-zip", "folder-link"])
def test_export_never_replaces_a_file_it_did_not_write(content, tmp_path, capsys, fmu_env, monkeypatch):
    import rockiso.run

    out = tmp_path / "precious.ssp"
    if content is None:
        (tmp_path / "elsewhere").write_bytes(b"theirs")
        out.symlink_to(tmp_path / "elsewhere")
    else:
        out.write_bytes(content)
    monkeypatch.setattr(rockiso.run, "prepare", lambda *a, **k: pytest.fail("prepared before refusing"))
    line = _one_line(["export", "paper-T3-A3", "--out", str(out)], capsys)
    assert f"--out {out}: exists and is not an .ssp rockiso exported" in line, line
    assert out.read_bytes() == (content if content is not None else b"theirs")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["precious.ssp"] + (["elsewhere"] if content is None else []))


def test_export_replaces_its_own_ssp(tmp_path, capsys, fmu_env):
    out = tmp_path / "mine.ssp"
    assert main(["export", "paper-T3-A3", "--out", str(out)]) == 0
    first = out.read_bytes()
    assert main(["export", "paper-T3-A3", "--out", str(out), "--stop-time", "2"]) == 0
    assert out.read_bytes() != first


def test_build_never_replaces_an_fmu_or_description_it_did_not_write(tmp_path, capsys, scenario_fmus):
    out = tmp_path / "fmus"
    out.mkdir()
    (out / "SeaWave.fmu").write_bytes(b"someone else's FMU")
    line = _one_line(["build", "--out", str(out), "QzsIsolator", "SeaWave"], capsys)
    assert "SeaWave.fmu: exists and is not an FMU rockiso built" in line, line
    assert sorted(p.name for p in out.iterdir()) == ["SeaWave.fmu"]  # QzsIsolator not built either
    (out / "SeaWave.fmu").unlink()
    (out / "SeaWave_OspModelDescription.xml").write_text("<mine/>")
    line = _one_line(["build", "--out", str(out), "SeaWave"], capsys)
    assert "SeaWave_OspModelDescription.xml exists and is not an OSP model description rockiso wrote" in line
    assert (out / "SeaWave_OspModelDescription.xml").read_text() == "<mine/>"
    (out / "SeaWave_OspModelDescription.xml").unlink()
    assert main(["build", "--out", str(out), "SeaWave"]) == 0
    assert main(["build", "--out", str(out), "SeaWave", "--force"]) == 0  # its own: replaced
