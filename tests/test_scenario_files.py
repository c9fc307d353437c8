"""The files a scenario names and the archives it is made of: nothing a scenario says reaches outside
it. The hostile archives are crafted here with zipfile from a real export."""
from __future__ import annotations

import os
import stat
import struct
import subprocess
import sys
import tempfile
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim_helpers import copy_scenario, fmu_env, scenario_fmus  # noqa: F401
from rockiso.binding import bind
from rockiso.errors import RockisoError
from rockiso.export import write_ssp
from rockiso.run import prepare, run_scenario
from rockiso.scenario import SSD_NAME, read_scenario
from rockiso.scenario.archive import (DEFAULT_MAX_UNPACKED, MAX_UNPACKED_ENV, extract_archive,
                                      is_safe_member_name)


@pytest.fixture(scope="module")
def good_ssp(scenario_fmus, tmp_path_factory) -> Path:
    """rockiso's own export of paper-fig12 (2.5 MB): the material of the hostile archives."""
    return write_ssp(prepare("paper-fig12", stop_time=1.0, fmus=scenario_fmus),
                     tmp_path_factory.mktemp("ssp") / "fig12.ssp")


@pytest.fixture
def private_tmp(tmp_path, monkeypatch) -> Path:
    """A $TMPDIR of this test's own, to see what unpacking leaves behind."""
    d = tmp_path / "tmpdir"
    d.mkdir()
    monkeypatch.setenv("TMPDIR", str(d))
    monkeypatch.setattr(tempfile, "tempdir", None)
    return d


def _members(ssp: Path) -> list[tuple[str, bytes]]:
    with zipfile.ZipFile(ssp) as z:
        return [(i.filename, z.read(i)) for i in z.infolist()]


def _unpacked(ssp: Path) -> int:
    with zipfile.ZipFile(ssp) as z:
        return sum(i.file_size for i in z.infolist())


def _zip(path: Path, members) -> Path:
    """Write ``members`` ((name or ZipInfo, bytes), in order) as a zip archive."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns about the duplicate names we write on purpose
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in members:
                z.writestr(name, data)
    return path


def _symlink(name: str, target: str) -> tuple[zipfile.ZipInfo, bytes]:
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info, target.encode()


def _patch_declared_size(path: Path, member: str, size: int) -> None:
    """Overwrite the uncompressed size ``member`` declares, in its local header and in the central
    directory (what zipfile trusts), leaving its data as it is."""
    raw = bytearray(path.read_bytes())
    name = member.encode()
    for sig, off_size, off_name in ((b"PK\x03\x04", 22, 30), (b"PK\x01\x02", 24, 46)):
        pos = 0
        while (pos := raw.find(sig, pos)) >= 0:
            nlen = struct.unpack_from("<H", raw, pos + off_name - (4 if sig == b"PK\x03\x04" else 18))[0]
            if raw[pos + off_name:pos + off_name + nlen] == name:
                struct.pack_into("<I", raw, pos + off_size, size)
            pos += 4
    path.write_bytes(bytes(raw))


def _replace(members, name: str, new):
    return [new if n == name else (n, d) for n, d in members]


def _edit_ssd(members, old: bytes, new: bytes):
    out = []
    for n, d in members:
        if n == SSD_NAME:
            assert old in d
            d = d.replace(old, new)
        out.append((n, d))
    return out


# ------------------------------------------------------------------------------ archive members

HOSTILE = {
    # case: (members from the good ones, the message's fragment)
    "absolute": (lambda m: m + [("/tmp/rockiso-x.ssv", b"x")], "member '/tmp/rockiso-x.ssv' is an absolute path"),
    "dotdot": (lambda m: m + [("../x.ssv", b"x")], "member '../x.ssv' climbs out of the archive"),
    "dotdot-inside": (lambda m: m + [("resources/../../x.ssv", b"x")], "climbs out of the archive"),
    "backslash": (lambda m: m + [("resources\\x.ssv", b"x")], "holds a backslash"),
    "drive": (lambda m: m + [("C:/x.ssv", b"x")], "is a URI or a drive"),
    "symlink-file": (lambda m: _replace(m, "resources/wave.ssv", _symlink("resources/wave.ssv", "/etc/passwd")),
                     "member 'resources/wave.ssv' is a symbolic link"),
    "symlink-folder": (lambda m: [_symlink("resources", "/tmp")] + m, "member 'resources' is a symbolic link"),
    "file-and-folder": (lambda m: [("resources", b"x")] + m, "member 'resources' is both a file and a folder"),
    "twice": (lambda m: m + [("resources/wave.ssv", b"<x/>")], "member 'resources/wave.ssv' is given twice"),
    "twice-in-another-case": (lambda m: m + [("resources/Wave.ssv", b"<x/>")],
                              "member 'resources/Wave.ssv' is given twice"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_members_are_refused_before_anything_is_unpacked(case, good_ssp, tmp_path, private_tmp):
    make, fragment = HOSTILE[case]
    bad = _zip(tmp_path / f"{case}.ssp", make(_members(good_ssp)))
    with pytest.raises(RockisoError) as exc:
        read_scenario(bad)
    msg = str(exc.value)
    assert msg.startswith(f"{bad}: member ") and fragment in msg, msg
    assert "\n" not in msg
    assert list(private_tmp.iterdir()) == []  # nothing unpacked, nothing left behind
    assert not Path("/tmp/rockiso-x.ssv").exists()


def test_a_symlinked_folder_member_is_one_line_not_a_traceback(good_ssp, tmp_path, fmu_env):
    # the issue's case: zipfile writes 'resources' as a file, then fails to make resources/... under it
    bad = _zip(tmp_path / "link.ssp", [_symlink("resources", "/tmp")] + _members(good_ssp))
    r = subprocess.run([sys.executable, "-m", "rockiso", "run", str(bad), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"rockiso run: error: {bad}: member 'resources' is a symbolic "
                                             f"link (an archive's files must be plain files inside it)"]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("offset, value, message", [
    (10, 21, "member 'resources/x.bin' uses compression method 21, which rockiso cannot unpack"),
    (8, 1, "member 'resources/x.bin' is encrypted"),  # zipfile would ask for a password (RuntimeError)
])
def test_encrypted_or_unknown_compression_is_refused(offset, value, message, good_ssp, tmp_path, private_tmp):
    bad = _zip(tmp_path / "x.ssp", _members(good_ssp) + [("resources/x.bin", b"x" * 100)])
    raw = bytearray(bad.read_bytes())
    pos = raw.rfind(b"PK\x01\x02")  # the last member's central directory entry (zipfile reads that)
    struct.pack_into("<H", raw, pos + offset, value)
    bad.write_bytes(bytes(raw))
    with pytest.raises(RockisoError) as exc:
        read_scenario(bad)
    assert str(exc.value) == f"{bad}: {message}"
    assert list(private_tmp.iterdir()) == []


# ----------------------------------------------------------------------------------- size limits

def test_the_default_limit_refuses_the_issues_zip_bomb_before_unpacking(good_ssp, tmp_path, private_tmp,
                                                                          monkeypatch):
    monkeypatch.delenv(MAX_UNPACKED_ENV, raising=False)
    assert DEFAULT_MAX_UNPACKED == 256 * 2**20
    # the issue's archive unpacked 1.1 MB to 426 MB; here the 426 MB are declared (the check that
    # runs before unpacking reads the declarations), so the test need not compress 426 MB
    bomb = _zip(tmp_path / "bomb.ssp", _members(good_ssp) + [("resources/pad.bin", b"\0" * 1000)])
    _patch_declared_size(bomb, "resources/pad.bin", 426_000_000)
    with pytest.raises(RockisoError) as exc:
        read_scenario(bomb)
    total = _unpacked(good_ssp) + 426_000_000
    assert str(exc.value) == (f"{bomb}: unpacks to {total / 2**20:.1f} MiB, more than the limit of 256.0 MiB "
                              f"(set {MAX_UNPACKED_ENV}, e.g. {MAX_UNPACKED_ENV}=2G, to allow more)")
    assert list(private_tmp.iterdir()) == []
    # rockiso's own export is about 100x below the default
    read_scenario(good_ssp)


def test_a_real_zip_bomb_is_refused_by_its_declared_size(good_ssp, tmp_path, private_tmp, monkeypatch):
    bomb = _zip(tmp_path / "bomb.ssp", _members(good_ssp) + [("resources/pad.bin", bytes(40 * 2**20))])
    assert bomb.stat().st_size < good_ssp.stat().st_size + 60_000  # 40 MiB of zeros deflate to 40 kB
    monkeypatch.setenv(MAX_UNPACKED_ENV, "32M")
    total = _unpacked(good_ssp) + 40 * 2**20
    with pytest.raises(RockisoError, match=rf"unpacks to {total / 2**20:.1f} MiB, more than the limit of 32\.0 MiB"):
        read_scenario(bomb)
    assert list(private_tmp.iterdir()) == []


def test_the_limit_is_overridable(good_ssp, monkeypatch):
    monkeypatch.setenv(MAX_UNPACKED_ENV, "1M")
    with pytest.raises(RockisoError, match=rf"unpacks to {_unpacked(good_ssp) / 2**20:.1f} MiB, more than "
                                           rf"the limit of 1\.0 MiB"):
        read_scenario(good_ssp)
    for text in ("64M", "3000000", "1g", "1GiB"):
        monkeypatch.setenv(MAX_UNPACKED_ENV, text)
        assert read_scenario(good_ssp).component("isolator") is not None
    monkeypatch.setenv(MAX_UNPACKED_ENV, "lots")
    with pytest.raises(RockisoError, match=f"{MAX_UNPACKED_ENV}='lots' is invalid: valid is a positive number"):
        read_scenario(good_ssp)


def test_declared_sizes_are_not_trusted(good_ssp, tmp_path):
    # 40 MiB of real data that declares 1000 bytes: unpacking must stop by the limit, not by the
    # declaration (Python's zipfile stops at the declared size and fails the CRC; either way no more
    # than the limit reaches the disk)
    liar = _zip(tmp_path / "liar.ssp", _members(good_ssp) + [("resources/pad.bin", bytes(40 * 2**20))])
    _patch_declared_size(liar, "resources/pad.bin", 1000)
    dest = tmp_path / "dest"
    limit = 8 * 2**20
    with pytest.raises(RockisoError) as exc:
        extract_archive(liar, dest, limit=limit)
    assert str(exc.value).startswith(f"{liar}: ") and "\n" not in str(exc.value)
    written = sum(p.stat().st_size for p in dest.rglob("*") if p.is_file())
    assert written <= limit


# ------------------------------------------------------------------------------ sources in an .ssp

@pytest.mark.parametrize("source, why", [
    ("{outside}/QzsIsolator.fmu", "is an absolute path"),
    ("../QzsIsolator.fmu", "climbs out of the archive (..)"),
    ("resources/../../QzsIsolator.fmu", "climbs out of the archive (..)"),
    ("file:///{outside}/QzsIsolator.fmu", "is a URI or a drive"),
])
def test_an_ssp_never_loads_an_fmu_from_outside_itself(source, why, good_ssp, tmp_path, private_tmp):
    # an FMU planted outside the archive: in another folder and where '..' from the unpacked copy leads
    outside = tmp_path / "outside"
    outside.mkdir()
    fmu = dict(_members(good_ssp))["resources/QzsIsolator.fmu"]
    (outside / "QzsIsolator.fmu").write_bytes(fmu)
    (private_tmp / "QzsIsolator.fmu").write_bytes(fmu)
    source = source.format(outside=outside).replace("file:////", "file:///")
    members = [(n, d) for n, d in _members(good_ssp) if n != "resources/QzsIsolator.fmu"]
    bad = _zip(tmp_path / "bad.ssp", _edit_ssd(members, b'source="resources/QzsIsolator.fmu"',
                                                  f'source="{source}"'.encode()))
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(bad))
    msg = str(exc.value)
    assert msg.startswith(f"{bad}{os.sep}{SSD_NAME}: line ") and "\n" not in msg
    assert f'<ssd:Component name="isolator" source="{source}">: source {why}' in msg, msg


def test_an_ssp_parameter_file_outside_it_is_refused(good_ssp, tmp_path, private_tmp):
    (private_tmp / "isolator.ssv").write_bytes(dict(_members(good_ssp))["resources/isolator.ssv"])
    bad = _zip(tmp_path / "bad.ssp", _edit_ssd(_members(good_ssp), b'source="resources/isolator.ssv"',
                                                  b'source="../isolator.ssv"'))
    with pytest.raises(RockisoError) as exc:
        read_scenario(bad)
    assert '<ssd:ParameterBinding source="../isolator.ssv">: source climbs out of the archive' in str(exc.value)


def test_an_fmu_whose_members_lead_outside_it_is_refused(good_ssp, tmp_path):
    # FMUs are archives too, unpacked by fmpy and by libcosim: their names are checked the same way
    members = _members(good_ssp)
    fmu = tmp_path / "QzsIsolator.fmu"
    fmu.write_bytes(dict(members)["resources/QzsIsolator.fmu"])
    with zipfile.ZipFile(fmu, "a") as z:
        z.writestr("../../escape.txt", b"x")
    bad = _zip(tmp_path / "bad.ssp", _replace(members, "resources/QzsIsolator.fmu",
                                               ("resources/QzsIsolator.fmu", fmu.read_bytes())))
    with pytest.raises(RockisoError) as exc:
        bind(read_scenario(bad))
    assert str(exc.value) == (f"{bad}{os.sep}resources{os.sep}QzsIsolator.fmu: member '../../escape.txt' "
                              f"climbs out of the archive (..)")


# --------------------------------------------------------------------------- sources in a folder

def _shared_scenario(tmp_path: Path, k: float = 321.0) -> Path:
    """paper-fig12 whose isolator parameters are in a file beside the scenario folder,
    ``../shared/common.ssv``, with k changed."""
    folder = copy_scenario("paper-fig12", tmp_path)
    shared = tmp_path / "shared"
    shared.mkdir()
    text = (folder / "resources/isolator.ssv").read_text()
    assert '<ssv:Real value="200.0"/>' in text
    (shared / "common.ssv").write_text(text.replace('<ssv:Real value="200.0"/>', f'<ssv:Real value="{k!r}"/>'))
    (folder / "resources/isolator.ssv").unlink()
    ssd = folder / SSD_NAME
    ssd.write_text(ssd.read_text().replace('source="resources/isolator.ssv"', 'source="../shared/common.ssv"'))
    return folder


def test_a_folder_resolves_sources_against_itself_not_the_working_directory(tmp_path, monkeypatch):
    folder = _shared_scenario(tmp_path)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    scn = read_scenario(os.path.relpath(folder))
    assert scn.component("isolator").parameters["k"].value == 321.0


@pytest.mark.parametrize("attr, why", [
    ('source="resources/isolator.ssv"', "is an absolute path"),
    ('source="resources/QzsIsolator.fmu"', "is an absolute path"),
    ('source="resources/wave.ssv"', "holds a backslash"),
])
def test_a_folder_refuses_absolute_and_backslashed_sources(attr, why, tmp_path):
    folder = copy_scenario("paper-fig12", tmp_path)
    value = attr.split('"')[1]
    new = str(folder / value) if "absolute" in why else value.replace("/", "\\")
    ssd = folder / SSD_NAME
    ssd.write_text(ssd.read_text().replace(attr, f'source="{new}"'))
    with pytest.raises(RockisoError) as exc:
        read_scenario(folder)
    assert f'source="{new}">: source {why}' in str(exc.value), str(exc.value)


# --------------------------------------------------------------------------- export and libcosim

def test_export_copies_a_shared_parameter_file_in_under_a_safe_name(tmp_path, scenario_fmus):
    folder = _shared_scenario(tmp_path)
    out = write_ssp(prepare(folder, stop_time=1.0, fmus=scenario_fmus), tmp_path / "x.ssp")
    names = [n for n, _ in _members(out)]
    assert all(is_safe_member_name(n) for n in names), names
    assert sorted(n for n in names if n.endswith(".ssv")) == [
        "resources/isolator.ssv", "resources/sensor.ssv", "resources/wave.ssv"]
    back = bind(read_scenario(out))  # rockiso reads its own export
    assert back.scenario.component("isolator").parameters["k"].value == 321.0


def test_export_keeps_each_components_values_of_a_shared_file(tmp_path, scenario_fmus):
    # two SeaWave components bound to one .ssv, one of them with a --set: each keeps its values
    folder = copy_scenario("paper-fig12", tmp_path)
    ssd = folder / SSD_NAME
    text = ssd.read_text()
    start = text.index('<ssd:Component name="wave"')
    end = text.index("</ssd:Component>", start) + len("</ssd:Component>")
    second = text[start:end].replace('name="wave"', 'name="wave2"', 1)
    ssd.write_text(text[:end] + "\n      " + second + text[end:])
    bound = prepare(folder, stop_time=1.0, sets=["wave2.amplitude=0.05"], fmus=scenario_fmus)
    back = read_scenario(write_ssp(bound, tmp_path / "x.ssp"))
    amp = read_scenario(folder).component("wave").parameters["amplitude"].value
    assert back.component("wave").parameters["amplitude"].value == amp
    assert back.component("wave2").parameters["amplitude"].value == 0.05


def test_libcosim_unpacks_nothing_outside_its_temporary_folder(tmp_path, scenario_fmus, monkeypatch):
    """The issue's escape: a ParameterBinding source="../shared/common.ssv" became an archive member of
    that name in the .ssp libcosim unpacks, and libcosim wrote it beside its temporary folder; a
    scenario named "../../evil" put the temporary .ssp itself outside it."""
    folder = _shared_scenario(tmp_path / "scn")
    ssd = folder / SSD_NAME
    ssd.write_text(ssd.read_text().replace('version="1.0" name="paper-fig12"', 'version="1.0" name="../../evil"'))
    top = tmp_path / "T"
    inner = top / "a" / "b"
    inner.mkdir(parents=True)
    monkeypatch.setenv("TMPDIR", str(inner))
    monkeypatch.setattr(tempfile, "tempdir", None)
    res = run_scenario(folder, engine="libcosim", stop_time=0.5, fmus=scenario_fmus)
    left = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")
                  if not p.is_relative_to(tmp_path / "scn") and p not in (top, top / "a", inner))
    assert left == []  # nothing beside the temporary folder, nothing left in it
    assert not list(tmp_path.rglob("evil*"))
    # and the run used the shared file: the fmpy engine on the committed scenario with k = 321
    ref = run_scenario("paper-fig12", stop_time=0.5, sets=["isolator.k=321.0"], fmus=scenario_fmus)
    assert res.columns == ref.columns
    assert np.max(np.abs(res.matrix() - ref.matrix())) <= 1e-12


def test_the_default_out_folder_stays_in_results_whatever_the_scenario_is_called(tmp_path, fmu_env):
    folder = copy_scenario("paper-fig12", tmp_path / "scn")
    ssd = folder / SSD_NAME
    ssd.write_text(ssd.read_text().replace('version="1.0" name="paper-fig12"', 'version="1.0" name="../../escaped"'))
    work = tmp_path / "work"
    work.mkdir()
    r = subprocess.run([sys.executable, "-m", "rockiso", "run", str(folder), "--stop-time", "0.1"], cwd=work,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / "escaped").exists()
    assert sorted(p.name for p in (work / "results" / "escaped").iterdir()) == ["plot.png", "results.csv",
                                                                               "summary.json"]
