"""What runs share: FMUs unpacked once per content, instances reused through fmi2Reset,
sources and modelDescriptions read once per process while unchanged. The reference for every
result is the same run without any reuse (ROCKISO_REUSE_FMUS=0): fresh folders, fresh instances.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim_helpers import scenario_fmus  # noqa: F401
from rockiso import build
from rockiso.engines.reuse import COMPLETE, POOL, unpacked
from rockiso.memo import FileMemo
from fmpy.fmi2 import FMU2Slave
from rockiso.run import prepare, run_bound

CASES = ["isolator.k=150", "isolator.k=400", "isolator.use_rate_inputs=false"]


def _run(bound):
    return run_bound(bound).matrix()


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """An empty cache root and an empty instance pool for this test."""
    monkeypatch.setenv("ROCKISO_CACHE", str(tmp_path / "cache"))
    POOL.clear()
    yield tmp_path / "cache"
    POOL.clear()


def test_results_do_not_depend_on_how_many_runs_share_folders_and_instances(
        scenario_fmus, private_cache, monkeypatch):
    bounds = [prepare("sea-state-5", stop_time=3.0, sets=[s, "sensor.seed=3"], fmus=scenario_fmus)
              for s in CASES]
    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "0")
    fresh = [_run(b) for b in bounds]
    assert not (private_cache / "unpacked").exists()
    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "1")
    created, reused = POOL.created, POOL.reused
    for rnd in range(3):  # every case on new, then on reused instances, interleaved
        for b, ref in zip(bounds, fresh):
            assert np.array_equal(_run(b), ref), rnd
    assert POOL.created - created == 3 and POOL.reused - reused == 3 * 3 * 3 - 3
    assert len(list((private_cache / "unpacked").iterdir())) == 3  # one folder per FMU
    assert not np.array_equal(fresh[0], fresh[1])  # the cases differ


def test_another_process_reuses_the_unpacked_folders_with_the_same_results(
        scenario_fmus, private_cache):
    bound = prepare("paper-T3-A15", stop_time=2.0, fmus=scenario_fmus)
    here = _run(bound)
    folders = {p.name: p.stat().st_ino for p in (private_cache / "unpacked").iterdir()}
    code = textwrap.dedent(f"""
        import sys, numpy as np
        from rockiso.run import prepare, run_bound
        fmus = {dict((k, str(v)) for k, v in scenario_fmus.items())!r}
        b = prepare("paper-T3-A15", stop_time=2.0, fmus=fmus)
        np.save(sys.argv[1], run_bound(b).matrix())
        """)
    out = private_cache.parent / "other.npy"
    env = dict(os.environ, ROCKISO_CACHE=str(private_cache))
    subprocess.run([sys.executable, "-c", code, str(out)], check=True, env=env, timeout=300)
    assert np.array_equal(np.load(out), here)
    assert {p.name: p.stat().st_ino for p in (private_cache / "unpacked").iterdir()} == folders


UNPACK = """
import sys, time
from rockiso.engines.reuse import unpacked
t_start = float(sys.argv[3])
while time.time() < t_start:  # all processes unpack at the same moment
    pass
print(unpacked(sys.argv[1], sys.argv[2]))
"""


def test_processes_unpacking_the_same_fmu_at_once_share_one_complete_folder(scenario_fmus, tmp_path):
    fmu = scenario_fmus["QzsIsolator"]
    root = tmp_path / "unpacked"
    start = time.time() + 3.0
    procs = [subprocess.Popen([sys.executable, "-c", UNPACK, str(fmu), str(root), str(start)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(4)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    paths = {o.strip() for o, _ in outs}
    assert len(paths) == 1
    (folder,) = [Path(p) for p in paths]
    assert [p.name for p in root.iterdir()] == [folder.name]  # no temporary folder left over
    with zipfile.ZipFile(fmu) as z:
        names = {n for n in z.namelist() if not n.endswith("/")}
    files = {str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file()}
    assert files == names | {COMPLETE}
    assert unpacked(fmu, root) == folder  # found, not unpacked again


def test_an_incomplete_folder_is_replaced(scenario_fmus, tmp_path):
    fmu = scenario_fmus["SeaWave"]
    folder = unpacked(fmu, tmp_path)
    (folder / COMPLETE).unlink()  # as if someone deleted files by hand
    (folder / "modelDescription.xml").unlink()
    again = unpacked(fmu, tmp_path)
    assert again == folder and (folder / "modelDescription.xml").is_file()


def test_a_process_exits_cleanly_with_instances_kept(scenario_fmus, private_cache):
    # the kept instances are freed before the interpreter finalizes (an atexit hook)
    code = textwrap.dedent(f"""
        from rockiso.run import prepare, run_bound
        from rockiso.engines.reuse import POOL
        fmus = {dict((k, str(v)) for k, v in scenario_fmus.items())!r}
        b = prepare("paper-T3-A3", stop_time=0.5, fmus=fmus)
        run_bound(b); run_bound(b)
        assert POOL.idle_count() == 3 and POOL.reused == 3
        print("ok")
        """)
    env = dict(os.environ, ROCKISO_CACHE=str(private_cache))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok" and "Segmentation" not in r.stderr


# ----------------------------------------------------------------------------- per-process memos
def test_file_memo_recomputes_a_changed_or_just_written_file(tmp_path):
    calls = []
    memo = FileMemo(lambda p: calls.append(p) or p.read_text())
    f = tmp_path / "a.txt"
    f.write_text("one")
    old = time.time() - 3600
    os.utime(f, (old, old))
    assert memo(f) == "one" and memo(f) == "one" and len(calls) == 1  # aged: trusted
    f.write_text("two")  # new mtime
    assert memo(f) == "two" and len(calls) == 2
    # same size, same mtime as the entry: a write within the timestamp granularity. The entry was
    # recorded right after the file's mtime, so it is not trusted and the content is read again.
    st = f.stat()
    f.write_text("six")
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert memo(f) == "six"


def test_content_hash_of_unchanged_sources_reads_and_parses_nothing(tmp_path, monkeypatch):
    import ast
    import shutil

    root = Path(__file__).resolve().parents[1]
    src, models = tmp_path / "fmu_src", tmp_path / "models"
    shutil.copytree(root / "fmu_src", src, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(root / "models", models, ignore=shutil.ignore_patterns("__pycache__"))
    old = time.time() - 3600  # sources that have not changed for an hour
    for p in list(src.rglob("*")) + list(models.rglob("*")):
        os.utime(p, (old, old))
    monkeypatch.setattr(build, "fmu_src_dir", lambda: src)
    monkeypatch.setattr(build, "models_dir", lambda: models)
    first = build.content_hash("QzsIsolator")
    parsed, read = [], []
    real_parse, real_read = ast.parse, Path.read_bytes
    monkeypatch.setattr(ast, "parse", lambda *a, **k: parsed.append(1) or real_parse(*a, **k))
    monkeypatch.setattr(Path, "read_bytes", lambda self: read.append(self) or real_read(self))
    for _ in range(3):
        assert build.content_hash("QzsIsolator") == first
    assert parsed == [] and [p for p in read if p.is_relative_to(tmp_path)] == []
    dyn = models / "qzs_dynamics.py"  # an edit is seen at once
    dyn.write_text(dyn.read_text() + "\n# edited\n")
    assert build.content_hash("QzsIsolator") != first


def test_an_up_to_date_fmu_is_not_copied_again(tmp_path):
    target = build.build_fmu("SeaWave", tmp_path)
    st = target.stat()
    assert build.build_fmu("SeaWave", tmp_path) == target
    assert target.stat().st_ino == st.st_ino  # not replaced
    other = build.build_fmu("TiltSensor", tmp_path)
    target.write_bytes(other.read_bytes())  # another build of rockiso's where SeaWave's belongs
    build.build_fmu("SeaWave", tmp_path)
    with zipfile.ZipFile(target) as z:  # replaced by the cached build
        assert b'modelName="SeaWave"' in z.read("modelDescription.xml")
    target.write_bytes(b"not an FMU")  # a file rockiso did not write is never replaced
    with pytest.raises(build.BuildError, match="not an FMU rockiso built"):
        build.build_fmu("SeaWave", tmp_path)
    assert target.read_bytes() == b"not an FMU"


def test_the_frequency_response_steps_the_engines_reused_instances(scenario_fmus, private_cache, monkeypatch):
    # frf used to unpack and instantiate its FMUs itself beside the engine; now its sweeps
    # run on the fmpy engine's session, whose instances come from (and go back to) the reuse pool.
    # The reference is the same sweep on fresh instances in a fresh folder (ROCKISO_REUSE_FMUS=0).
    import math

    from rockiso.analysis.frf import eq18_sets, run_frf

    fmus = {k: str(scenario_fmus[k]) for k in ("QzsIsolator", "SeaWave")}

    def sweep():
        r = run_frf(math.radians(5.0), model="reduced", f_min=0.3, f_max=1.2, points=3, sets=eq18_sets(0.3),
                    fmus=fmus, parallel=False)
        return np.concatenate([r.up.response, r.down.response])

    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "0")
    fresh = sweep()
    assert POOL.idle_count() == 0 and not (private_cache / "unpacked").exists()
    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "1")
    created, reused = POOL.created, POOL.reused
    first = sweep()  # up: two new instances; down: the same two again, reset
    assert POOL.created - created == 2 and POOL.reused - reused == 2 and POOL.idle_count() == 2
    again = sweep()
    assert POOL.created - created == 2 and POOL.reused - reused == 6
    assert np.array_equal(first, fresh) and np.array_equal(again, fresh)
    assert len(list((private_cache / "unpacked").iterdir())) == 2


def test_a_kept_instance_is_reset_by_restoring_its_state_after_instantiation(
        scenario_fmus, private_cache, monkeypatch):
    # fmi2Reset made pythonfmu read, compile and run the slave's module again and make a
    # new instance (about 1.8 ms a FMU, a third of a short run's cost); the pool's instances of
    # rockiso's FMUs are reset by fmi2SetFMUstate to the state taken right after fmi2Instantiate.
    # Each run changes what the next does not set (the sensor's seed and noise, the isolator's
    # rate inputs and stiffness): a reset that missed any of it would show in the plain run after.
    plain = prepare("sea-state-5", stop_time=3.0, fmus=scenario_fmus)
    changed = prepare("sea-state-5", stop_time=3.0, fmus=scenario_fmus,
                      sets=["sensor.seed=11", "sensor.noise_density=0.002", "isolator.k=300",
                            "isolator.use_rate_inputs=false", "wave.Hs=2.5"])
    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "0")
    ref_plain, ref_changed = _run(plain), _run(changed)
    assert not np.array_equal(ref_plain, ref_changed)
    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "1")
    resets = []
    real_reset = FMU2Slave.reset
    monkeypatch.setattr(FMU2Slave, "reset", lambda self: resets.append(self) or real_reset(self))
    for _ in range(2):
        assert np.array_equal(_run(changed), ref_changed)
        assert np.array_equal(_run(plain), ref_plain)
    assert resets == []  # every reset was a state restore
    kept = [i for v in POOL._idle.values() for i in v]
    assert len(kept) == 3 and all(i._fresh is not None for i in kept)


def test_only_rockiso_s_own_fmus_are_reset_through_a_state(scenario_fmus, private_cache, tmp_path):
    # a state taken right after instantiation is the contract of rockiso's FMUs (their resources
    # name them), not FMI's: any other FMU is reset by fmi2Reset
    import shutil

    bound = prepare("paper-T3-A15", stop_time=0.5, fmus=scenario_fmus)
    _run(bound)
    inst = next(i for v in POOL._idle.values() for i in v)
    assert inst.own_fmu()
    copy = tmp_path / "foreign"
    shutil.copytree(inst._unzip, copy)
    (copy / "resources" / "rockiso_guid.txt").unlink()
    inst._unzip = copy
    assert not inst.own_fmu()


def test_a_scenario_folder_is_read_again_only_when_a_file_it_read_changed(tmp_path, monkeypatch):
    # Every run read its scenario's XML again (0.8 of a reusing run's 5 ms of CPU)
    import shutil

    from rockiso.scenario import find_scenario, read_scenario
    from rockiso.scenario import reader

    folder = tmp_path / "scn"
    shutil.copytree(find_scenario("paper-T3-A15"), folder)
    old = time.time() - 60  # aged: not racy (rockiso.memo.RACY_SECONDS)
    for p in folder.rglob("*"):
        os.utime(p, (old, old))
    parsed = []
    real = reader._parse_xml
    monkeypatch.setattr(reader, "_parse_xml", lambda path, what: parsed.append(path) or real(path, what))
    first = read_scenario(folder)
    n = len(parsed)
    assert n >= 2  # the .ssd and at least one .ssv
    second = read_scenario(folder)
    assert len(parsed) == n  # nothing parsed again
    assert second == first and second is not first
    second.component("isolator").parameters.clear()  # a copy: the kept one is not changed
    second.components.pop()
    assert read_scenario(folder) == first
    ssv = next(p for p in folder.rglob("*.ssv") if "isolator" in p.name)
    text = ssv.read_text()
    assert 'name="k"' in text
    ssv.write_text(text.replace('name="k"', 'name="k" ') + " ")  # same meaning, another file
    os.utime(ssv, (old + 1, old + 1))
    third = read_scenario(folder)
    assert len(parsed) > n and third == first
    bad = folder / "SystemStructure.ssd"
    bad.write_text("<not-ssd/>")
    os.utime(bad, (old + 2, old + 2))
    with pytest.raises(Exception, match="root element"):
        read_scenario(folder)
    with pytest.raises(Exception, match="root element"):  # a failed read is not kept
        read_scenario(folder)


def test_a_kept_instance_logs_into_its_own_runs_log_whatever_was_made_since(scenario_fmus, private_cache,
                                                                           monkeypatch):
    # fmpy's logger proxy keeps one Python logger per process, the last one it was given: a kept
    # instance's messages went to the log of whichever instance was made last (after an FMI 3.0 run,
    # a reused isolator's error came without its message). Each instance's callbacks now carry
    # their own componentEnvironment, by which one dispatcher finds the instance's log.
    from rockiso.engines.fmpy_instance import FmuLog, make_callbacks
    from rockiso.errors import RockisoError

    monkeypatch.setenv("ROCKISO_REUSE_FMUS", "1")
    _run(prepare("paper-T3-A15", stop_time=0.5, fmus=scenario_fmus))  # its instances are kept
    other = FmuLog()
    kept_alive = make_callbacks(other)  # made after them: fmpy's proxy was given this log last
    failing = prepare("paper-T3-A15", stop_time=5.0, fmus=scenario_fmus,
                      sets=["isolator.c_t=1e4", "isolator.integrator=2", "isolator.max_substep=0.01"])
    reused = POOL.reused
    with pytest.raises(RockisoError, match=r"did not complete: QzsIsolator 'isolator': the step from t ="):
        _run(failing)
    assert POOL.reused > reused and other.messages == []
    del kept_alive
