"""rockiso.build and ``rockiso build``: layout, unique bundle names, determinism, cache, CLI."""
from __future__ import annotations

import ast
import re
import shutil
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from rockiso import build
from rockiso.build import BuildError, build_fmu, content_hash, fmu_names, is_cached

sys.path.insert(0, str(Path(__file__).parent))
from fmu_harness import FmuInstance  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def model_description(fmu: Path) -> str:
    with zipfile.ZipFile(fmu) as z:
        return z.read("modelDescription.xml").decode()


def without_date(xml: str) -> str:
    return re.sub(r'generationDateAndTime="[^"]*"', "", xml)


def test_build_all_builds_every_fmu_folder(built_fmus):
    assert "QzsIsolator" in built_fmus
    assert sorted(built_fmus) == fmu_names()
    for name, path in built_fmus.items():
        assert path.name == f"{name}.fmu" and path.is_file()
        assert f'modelIdentifier="{name}"' in model_description(path)


def test_bundle_names_are_unique_to_the_build(built_fmus):
    with zipfile.ZipFile(built_fmus["QzsIsolator"]) as z:
        names = z.namelist()
        slave_module = z.read("resources/slavemodule.txt").decode().strip()
        tag = slave_module.rpartition("_")[2]
        assert slave_module == f"rockiso_qzs_isolator_{tag}" and re.fullmatch("[0-9a-f]{12}", tag)
        top = {n.split("/")[1] for n in names if n.startswith("resources/")}
        assert top == {"pythonfmu", "requirements.txt", "slavemodule.txt", f"rockiso_{tag}",
                       f"rockiso_qzs_isolator_{tag}.py", "rockiso_guid.txt"}
        guid = re.search(r'guid="([^"]+)"', z.read("modelDescription.xml").decode()).group(1)
        assert z.read("resources/rockiso_guid.txt").decode() == f"QzsIsolator {guid}\n"
        assert set(z.read("resources/requirements.txt").decode().split()) >= {"numpy", "scipy"}
        assert "documentation/readme.md" in names
        assert "binaries/linux64/QzsIsolator.so" in names
        bundled = {n.split("/", 2)[2] for n in names if n.startswith(f"resources/rockiso_{tag}/")}
        assert {"__init__.py", "fmu_src/base.py", "models/qzs_dynamics.py",
                "models/validation.py"} <= bundled
        assert "models/sea_wave.py" not in bundled  # only what the slave needs
        init = z.read(f"resources/rockiso_{tag}/__init__.py").decode()
        assert re.search(f"BUILD_HASH = '{tag}[0-9a-f]{{52}}'", init)
        slave = z.read(f"resources/rockiso_qzs_isolator_{tag}.py").decode()
    imported = set()
    for node in ast.walk(ast.parse(slave)):
        if isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            imported.update(a.name.split(".")[0] for a in node.names)
    assert "rockiso" not in imported and f"rockiso_{tag}" in imported


def test_same_sources_give_the_same_model_description_and_the_cache_is_hit(tmp_path, monkeypatch):
    monkeypatch.setenv("ROCKISO_CACHE", str(tmp_path / "cache"))
    assert not is_cached("QzsIsolator")
    a = build_fmu("QzsIsolator", tmp_path / "a")
    cached = next((tmp_path / "cache").rglob("QzsIsolator-*.fmu"))
    inode = cached.stat().st_ino
    b = build_fmu("QzsIsolator", tmp_path / "b", force=True)
    assert cached.stat().st_ino != inode  # force rebuilt it
    md_a, md_b = model_description(a), model_description(b)
    assert without_date(md_a) == without_date(md_b)
    assert re.search(r'guid="\{[0-9a-f-]{36}\}"', md_a)
    with zipfile.ZipFile(a) as z:  # the bundle is named after the content hash
        assert f"resources/rockiso_{content_hash('QzsIsolator')[:12]}/__init__.py" in z.namelist()
    # cache hit: no rebuild (same file in the cache), identical bytes copied out
    assert is_cached("QzsIsolator")
    inode = cached.stat().st_ino
    c = build_fmu("QzsIsolator", tmp_path / "c")
    assert cached.stat().st_ino == inode
    assert c.read_bytes() == cached.read_bytes()
    assert not list((tmp_path / "c").glob(".*.tmp"))  # the atomic copy left nothing behind


@pytest.fixture
def source_copy(tmp_path, monkeypatch):
    """A private copy of fmu_src/ and models/ that the builder uses instead of the real ones."""
    src, models = tmp_path / "fmu_src", tmp_path / "models"
    src.mkdir()
    for module in (ROOT / "fmu_src").glob("*.py"):  # the FMI-generic base and its parts
        shutil.copy2(module, src)
    shutil.copytree(ROOT / "fmu_src" / "QzsIsolator", src / "QzsIsolator")
    shutil.copytree(ROOT / "models", models, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(build, "fmu_src_dir", lambda: src)
    monkeypatch.setattr(build, "models_dir", lambda: models)
    monkeypatch.setenv("ROCKISO_CACHE", str(tmp_path / "cache"))
    return src, models


def test_two_versions_of_the_fmu_in_one_process_do_not_share_modules(source_copy, tmp_path):
    from rockiso.models.excitation import Harmonic

    _, models = source_copy
    original_hash = content_hash("QzsIsolator")
    original = build_fmu("QzsIsolator", tmp_path / "original")
    dyn = models / "qzs_dynamics.py"
    text = dyn.read_text()
    assert "self._inv_I = 1.0 / self.I_eff" in text
    dyn.write_text(text.replace("self._inv_I = 1.0 / self.I_eff", "self._inv_I = 0.5 / self.I_eff"))
    assert content_hash("QzsIsolator") != original_hash
    variant = build_fmu("QzsIsolator", tmp_path / "variant")

    ex = Harmonic(0.2, 6.0, ramp_time=6.0)

    def run(*paths):
        fmus = [FmuInstance(p, f"v{i}").initialize() for i, p in enumerate(paths)]
        rows = [[] for _ in paths]
        for n in range(600):
            for f, r in zip(fmus, rows):
                f.set(theta=ex(n * 0.01)[0])
                f.slave.doStep(n * 0.01, 0.01)
                r.append(f.get("phi")[0])
        for f in fmus:
            f.free()
        return [np.array(r) for r in rows]

    variant_first = run(variant, original)
    original_first = run(original, variant)
    solo_original, = run(original)
    solo_variant, = run(variant)
    assert np.array_equal(variant_first[1], solo_original)
    assert np.array_equal(original_first[0], solo_original)
    assert np.array_equal(variant_first[0], solo_variant)
    assert np.array_equal(original_first[1], solo_variant)
    assert np.max(np.abs(solo_variant - solo_original)) > 1e-3  # the variant really is different
    loaded = {m for m in sys.modules if m.endswith(".models.qzs_dynamics") and m.startswith("rockiso_")}
    assert {f"rockiso_{original_hash[:12]}.models.qzs_dynamics",
            f"rockiso_{content_hash('QzsIsolator')[:12]}.models.qzs_dynamics"} <= loaded


def test_slave_importing_the_rest_of_rockiso_is_rejected(source_copy):
    src, _ = source_copy
    slave = src / "QzsIsolator" / "rockiso_qzs_isolator.py"
    slave.write_text("from rockiso.engines import ENGINES\n" + slave.read_text())
    with pytest.raises(BuildError, match="imports 'rockiso.engines'"):
        content_hash("QzsIsolator")


def test_slave_class_must_be_named_after_its_folder(source_copy, tmp_path):
    src, _ = source_copy
    (src / "QzsIsolator").rename(src / "Isolator2")
    with pytest.raises(BuildError, match="must be named after its folder, 'Isolator2'"):
        build_fmu("Isolator2", tmp_path / "out")
    with pytest.raises(BuildError, match="unknown FMU 'Nope'"):
        build_fmu("Nope", tmp_path / "out")


def test_cli_build(tmp_path, capsys):
    from rockiso.cli import main

    expected = build_fmu("QzsIsolator", tmp_path / "api")  # now in the cache
    assert main(["build", "--out", str(tmp_path), "QzsIsolator"]) == 0
    out = capsys.readouterr().out
    assert str(tmp_path / "QzsIsolator.fmu") in out and "(cached)" in out
    assert (tmp_path / "QzsIsolator.fmu").read_bytes() == expected.read_bytes()
    assert main(["build", "--out", str(tmp_path), "Nope"]) == 2
    assert "unknown FMU Nope" in capsys.readouterr().err


def test_built_fmu_has_the_usual_file_mode(built_fmus):
    """Readable by others as any file created under the umask (mkstemp alone gives 0600)."""
    import os
    import stat

    umask = os.umask(0)
    os.umask(umask)
    for path in built_fmus.values():
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask, path


# ------------------------------------------------------------------ a build stopped half-way

@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM", "SIGINT"])
def test_a_build_stopped_while_it_compiles_leaves_nothing_behind(how, tmp_path):
    """``rockiso build --force`` killed left rockiso_build_<Model>_* and rockiso_loader_*
    in TMPDIR, and SIGTERM during a build the compiler's temporary file. Now a signal removes them on
    the way out (130, 143, no traceback); after SIGKILL the next build does."""
    import os
    import signal
    import subprocess
    import time

    from rockiso import native_loader

    if native_loader.find_compiler() is None:
        pytest.skip("no C compiler: the loader is not compiled")
    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    env = dict(os.environ, TMPDIR=str(tmpdir), ROCKISO_CACHE=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "rockiso", "build", "--force", "--out", str(tmp_path / "fmus"), "SeaWave"]
    with open(tmp_path / "stderr.txt", "w") as err:
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env, start_new_session=True)
    try:
        end = time.monotonic() + 300
        while not any(tmpdir.glob("rockiso_loader_*")):  # the loader is being compiled
            assert p.poll() is None and time.monotonic() < end, "the build ended before it compiled"
            time.sleep(0.01)
        if how == "SIGINT":
            os.killpg(p.pid, signal.SIGINT)  # as a terminal sends it: the compiler gets it too
        else:
            p.send_signal(getattr(signal, how))
        p.wait(120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    text = (tmp_path / "stderr.txt").read_text()
    if how == "SIGKILL":
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        assert done.returncode == 0, done.stderr
    else:
        assert p.returncode == {"SIGINT": 130, "SIGTERM": 143}[how], text
        assert "Traceback" not in text
        assert text.strip() == f"rockiso build: {'interrupted' if how == 'SIGINT' else 'terminated'}"
    assert sorted(x.name for x in tmpdir.iterdir()) == []


@pytest.mark.parametrize("name", ["requirements.txt", "rockiso_guid.txt", "slavemodule.txt", "Rockiso_GUID.txt",
                                  "../roll.csv", "roll.py", ".hidden.csv"])
def test_a_data_file_cannot_take_the_name_of_the_fmus_own_files(name, tmp_path):
    # found in review: a data file called rockiso_guid.txt would have replaced the owner file the
    # native loader checks (and slavemodule.txt pythonfmu's pointer to the slave)
    from rockiso.build import BuildError, build_fmu

    table = tmp_path / "t.csv"
    table.write_text("a,b\n1,2\n")
    with pytest.raises(BuildError) as exc:
        build_fmu("SeaWave", tmp_path / "out", data={name: table})
    assert repr(name) in str(exc.value) and "other than" in str(exc.value)
    assert not (tmp_path / "out" / "SeaWave.fmu").exists()
