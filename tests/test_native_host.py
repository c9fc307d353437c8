"""Every FMU imported by a native (C) FMI 2.0 host, as a system tool would, against fmpy.

The host is ``native_host/fmi2_host.c``, compiled here against the FMI 2 headers that fmpy ships:
plain ``dlopen(RTLD_NOW | RTLD_LOCAL)``, nothing preloaded, and PATH and LD_LIBRARY_PATH that hold
no Python, so the FMU's native loader (fmu_src/native_*.c) must find the interpreter recorded
at build time by itself. The FMUs are unpacked into a folder whose name has a space, ``+``, ``#``,
``%`` (``%41%20`` literally) and a non-ASCII letter, and the resource location is an RFC 3986
``file:`` URI with those percent-encoded, in each of its three forms.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

HERE = Path(__file__).resolve().parent
STEPS, H, A, T = 300, 0.01, math.radians(10), 3.0
AWKWARD = "unpack dir+#é %41%20 Données"
FMI_ERROR = 3

# name -> (inputs, outputs, {name: value} set in initialization mode)
PROTOCOL = {
    "QzsIsolator": (("theta", "theta_dot", "theta_ddot"), ("phi", "phi_dot", "psi"),
                    {"use_rate_inputs": True, "k": 250.0}),
    "SeaWave": ((), ("theta", "theta_dot", "theta_ddot"), {"mode": 3, "seed": 7}),
    "TiltSensor": (("phi", "phi_dot", "phi_ddot"), ("phi_measured",), {"sample_rate": 200.0}),
}


def uri_forms(path: Path) -> list[str]:
    """RFC 3986 / 8089 file URIs of an absolute path, percent-encoded: file:///, file://localhost/,
    file:/ (pathlib's as_uri escapes everything but unreserved characters and '/')."""
    uri = path.as_uri()
    assert uri.startswith("file:///") and "%23" in uri and "%25" in uri and "%C3%A9" in uri
    return [uri, "file://localhost/" + uri[len("file:///"):], "file:/" + uri[len("file:///"):]]


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler on this machine")
    import fmpy

    include = Path(fmpy.__file__).parent / "c-code"
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run([cc, "-O2", "-Wall", "-o", str(exe), str(HERE / "native_host" / "fmi2_host.c"),
                    f"-I{include}", "-ldl", "-lm"], check=True, capture_output=True, text=True)
    return exe


@pytest.fixture(scope="module")
def unpacked(built_fmus, tmp_path_factory):
    """{name: folder}: every FMU unpacked under a folder with an awkward name."""
    root = tmp_path_factory.mktemp("native") / AWKWARD
    out = {}
    for name, fmu in built_fmus.items():
        folder = root / name
        with zipfile.ZipFile(fmu) as z:
            z.extractall(folder)
        for so in (folder / "binaries" / "linux64").glob("*.so"):
            so.chmod(0o755)
        out[name] = folder
    return out


def no_python_env(tmp_path: Path, **extra) -> dict:
    """An environment as a native tool may have it: no Python on PATH, no LD_LIBRARY_PATH, no
    PYTHON* variables."""
    empty = tmp_path / "empty-bin"
    empty.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PYTHON", "LD_", "VIRTUAL_ENV", "CONDA"))}
    env["PATH"] = str(empty)
    env.update(extra)
    return env


def host_args(folder: Path, name: str, uri: str, steps: int = STEPS):
    md = read_model_description(str(folder))
    vr = {v.name: v for v in md.modelVariables}
    inputs, outputs, params = PROTOCOL[name]
    args = [str(folder / "binaries" / "linux64" / f"{name}.so"), name, md.guid, uri, str(steps),
            repr(H), repr(A), repr(T), "out=" + ",".join(str(vr[o].valueReference) for o in outputs)]
    if inputs:
        args.append("in=" + ",".join(str(vr[i].valueReference) for i in inputs))
    for p, value in params.items():
        key = {"Real": "real", "Integer": "int", "Boolean": "bool"}[vr[p].type]
        args.append(f"{key}={vr[p].valueReference}:{float(value)!r}")
    return args


def run_host(host, args, env, timeout=300):
    return subprocess.run([str(host), *args], capture_output=True, text=True, env=env,
                          timeout=timeout)


def run_fmpy(folder: Path, name: str) -> np.ndarray:
    """The same protocol in fmpy (whose instantiate passes Path.as_uri() of the same folder)."""
    md = read_model_description(str(folder))
    vr = {v.name: v for v in md.modelVariables}
    inputs, outputs, params = PROTOCOL[name]
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=name, instanceName="ref")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for p, value in params.items():
        setter = {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean}[vr[p].type]
        setter([vr[p].valueReference], [value])
    s.exitInitializationMode()
    w, rows = 2 * math.pi / T, []
    for n in range(STEPS):
        t = n * H
        if inputs:
            s.setReal([vr[i].valueReference for i in inputs],
                      [A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)])
        s.doStep(t, H)
        rows.append([t + H, *s.getReal([vr[o].valueReference for o in outputs])])
    s.terminate()
    s.freeInstance()
    return np.array(rows)


def outputs(proc) -> np.ndarray:
    return np.loadtxt([ln for ln in proc.stdout.splitlines() if ln[:1].isdigit()], ndmin=2)


@pytest.mark.parametrize("name", ["QzsIsolator", "SeaWave", "TiltSensor"])
def test_native_host_runs_every_fmu_like_fmpy(host, unpacked, tmp_path, name):
    folder = unpacked[name]
    ref = run_fmpy(folder, name)  # fmpy from the awkward folder too: its URI is percent-encoded
    assert np.ptp(ref[:, 1]) > 1e-4  # and it moved
    for i, uri in enumerate(uri_forms(folder / "resources")):
        proc = run_host(host, host_args(folder, name, uri, STEPS if i == 0 else 20),
                        no_python_env(tmp_path))
        assert proc.returncode == 0, proc.stderr
        got = outputs(proc)
        assert got.shape == (STEPS if i == 0 else 20, ref.shape[1])
        np.testing.assert_allclose(got, ref[:len(got)], rtol=0, atol=1e-12)


def test_native_host_gets_a_clear_rejection_with_logging_off(host, unpacked, tmp_path):
    """fmi2SetReal of k = -5 is fmi2Error, its message reaches the host with debug logging off,
    and the same instance initializes and runs."""
    folder = unpacked["QzsIsolator"]
    md = read_model_description(str(folder))
    k = next(v.valueReference for v in md.modelVariables if v.name == "k")
    args = host_args(folder, "QzsIsolator", uri_forms(folder / "resources")[0], 20)
    proc = run_host(host, [*args, f"reject={k}:-5", "logging=0"], no_python_env(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "rejected 3" in proc.stdout.splitlines()
    assert "k = -5.0 N/m is out of range: valid is 0 N/m <= k <= 1e+08 N/m" in proc.stderr
    assert len(outputs(proc)) == 20


def test_native_host_abuse_is_refused_not_crashed(host, unpacked, tmp_path):
    """NULL, foreign and freed pointers, unknown value references, wrong buffers, a wrong GUID:
    each refused with a status (or NULL), the run afterwards as usual."""
    folder = unpacked["TiltSensor"]
    args = host_args(folder, "TiltSensor", uri_forms(folder / "resources")[0], 10)
    proc = run_host(host, [*args, "abuse=1"], no_python_env(tmp_path))
    assert proc.returncode == 0, proc.stderr
    got = {ln.split()[1]: int(ln.split()[2]) for ln in proc.stdout.splitlines() if ln.startswith("abuse ")}
    expected = {
        "instantiate-wrong-guid": 0, "instantiate-model-exchange": 0, "instantiate-null-uri": 0,
        "instantiate-http-uri": 0, "instantiate-missing-folder": 0,
        "instantiate-null-name-and-callbacks": 1,
        "getReal-null-array": FMI_ERROR, "getReal-null-values": FMI_ERROR,
        "getReal-unknown-vr": FMI_ERROR, "setReal-unknown-vr": FMI_ERROR,
        "setReal-huge-nvr": FMI_ERROR, "setReal-null-instance": FMI_ERROR,
        "setReal-foreign-instance": FMI_ERROR, "setString-null-string": FMI_ERROR,
        "doStep-before-init": FMI_ERROR, "getFMUstate-null": FMI_ERROR,
        "setFMUstate-foreign": FMI_ERROR, "freeFMUstate-foreign": FMI_ERROR, "getFMUstate": 0,
        "serializedSize": 0, "serialize-too-big-buffer": FMI_ERROR,
        "serialize-null-buffer": FMI_ERROR, "serialize": 0, "deserialize-truncated": FMI_ERROR,
        "deserialize-junk": FMI_ERROR, "deserialize-null-bytes": FMI_ERROR, "deserialize": 0,
        "setFMUstate": 0, "freeFMUstate": 0, "freeFMUstate-own": 0,
        "freeFMUstate-twice": FMI_ERROR, "setDebugLogging-unknown-category": 1,
        "setDebugLogging-null-categories": FMI_ERROR, "setDebugLogging-off": 0,
        "lastSuccessfulTime": 0, "terminated": 0, "doStep-jump-1e300": FMI_ERROR,
        "doStep-1e6": 2,
    }
    assert got == expected
    assert f"lastSuccessfulTime {9 * H + H:.17g}" in proc.stdout and "terminated 0" in proc.stdout
    for text in ("GUID {wrong} does not match", "is a co-simulation FMU only",
                 "the resource location NULL", "http://example.org/r is not a file: URI",
                 "no variable has value reference 999999", "not a live instance of this FMU",
                 "is not a live FMU state of this instance", "this state needs exactly",
                 "the header announces", "format version 0", "unknown log category nonsense",
                 "fmi2DoStep from currentCommunicationPoint = 1e+300 s"):
        assert text in proc.stderr, text
    assert len(outputs(proc)) == 10


def test_no_usable_python_is_a_message_not_a_crash(host, unpacked, tmp_path):
    folder = tmp_path / AWKWARD
    shutil.copytree(unpacked["SeaWave"], folder)
    recorded = folder / "binaries" / "linux64" / "SeaWave.python"
    good = recorded.read_text().strip()
    recorded.write_text("/nonexistent/python3\n")
    args = host_args(folder, "SeaWave", uri_forms(folder / "resources")[0], 5)
    proc = run_host(host, args, no_python_env(tmp_path))
    assert proc.returncode == 4, proc.stderr  # fmi2Instantiate returned NULL
    for text in ("no usable Python for SeaWave", "ROCKISO_PYTHON: not set",
                 "recorded at build time: /nonexistent/python3: No such file or directory",
                 "python3 on PATH: none", "set ROCKISO_PYTHON to its executable"):
        assert text in proc.stderr, proc.stderr
    # an explicit choice that does not work is reported, never passed over
    proc = run_host(host, args, no_python_env(tmp_path, ROCKISO_PYTHON="/nonexistent/python3"))
    assert proc.returncode == 4 and "ROCKISO_PYTHON=/nonexistent/python3: cannot run it" in proc.stderr
    # ... and one that works is used
    proc = run_host(host, args, no_python_env(tmp_path, ROCKISO_PYTHON=good))
    assert proc.returncode == 0, proc.stderr
    assert len(outputs(proc)) == 5


# ------------------------------------------------------------------------ threads (Python's start)
THREAD_OUTPUTS = {"SeaWave": ("theta", "theta_dot"), "QzsIsolator": ("phi", "psi"),
                  "TiltSensor": ("phi_measured",)}


@pytest.fixture(scope="module")
def threads_host(host):
    """native_host/fmi2_threads.c: instantiates its FMUs from threads, all at the same moment."""
    import fmpy

    exe = host.with_name("fmi2_threads")
    subprocess.run([shutil.which("cc") or shutil.which("gcc"), "-O2", "-Wall", "-o", str(exe),
                    str(HERE / "native_host" / "fmi2_threads.c"),
                    f"-I{Path(fmpy.__file__).parent / 'c-code'}", "-ldl", "-lpthread"],
                   check=True, capture_output=True, text=True)
    return exe


def run_threads(exe, unpacked, names, env, steps=20):
    args = [str(steps), repr(H)]
    for name in names:
        folder = unpacked[name]
        md = read_model_description(str(folder))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        args += [str(folder / "binaries" / "linux64" / f"{name}.so"), name, md.guid,
                 uri_forms(folder / "resources")[0], ",".join(str(vr[o]) for o in THREAD_OUTPUTS[name])]
    proc = subprocess.run([str(exe), *args], capture_output=True, text=True, env=env, timeout=300)
    rows = {i: [] for i in range(len(names))}
    for line in proc.stdout.splitlines():
        if line.startswith("fmu "):
            i, *values = line.split()[1:]
            rows[int(i)].append([float(v) for v in values])
    return proc, [np.array(rows[i]) for i in range(len(names))]


def test_fmus_instantiated_at_once_from_threads_start_python_once(threads_host, unpacked, tmp_path):
    """Every FMU carries its own copy of the loader (its own statics): the first fmi2Instantiate
    calls of a process, made from several threads at once, must still start Python once (before
    the process-wide start lock: a segfault, or "pyinit_core_reconfigure: failed to read thread
    state", in 6 runs of 6). Two instances of one FMU are among them. Each run is a new process,
    and each FMU's outputs are those it gives alone in a process."""
    env = no_python_env(tmp_path)
    alone = {}
    for name in THREAD_OUTPUTS:
        proc, (rows,) = run_threads(threads_host, unpacked, [name], env)
        assert proc.returncode == 0, proc.stderr
        alone[name] = rows
        assert rows.shape == (20, 1 + len(THREAD_OUTPUTS[name]))
    names = ["SeaWave", "QzsIsolator", "TiltSensor", "SeaWave"]
    for attempt in range(3):
        proc, rows = run_threads(threads_host, unpacked, names, env)
        assert proc.returncode == 0, f"attempt {attempt}: rc {proc.returncode}\n{proc.stdout[-500:]}\n{proc.stderr[-3000:]}"
        for name, got in zip(names, rows):
            np.testing.assert_array_equal(got, alone[name])


# ---------------------------------------------------------------- the loader's own defects
def test_free_instance_from_two_threads_frees_once(threads_host, unpacked, tmp_path):
    """Two threads calling fmi2FreeInstance on one instance at the same moment (a host bug): the
    registry's find and unlink are one locked step, so exactly one call frees it and the other is
    refused with "not a live instance", in every round (before: both could pass the lookup and
    free it twice)."""
    name, rounds = "SeaWave", 500
    folder = unpacked[name]
    md = read_model_description(str(folder))
    proc = subprocess.run([str(threads_host), "racefree", str(rounds),
                           str(folder / "binaries" / "linux64" / f"{name}.so"), name, md.guid,
                           uri_forms(folder / "resources")[0]],
                          capture_output=True, text=True, env=no_python_env(tmp_path), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "racefree done" in proc.stdout
    assert proc.stderr.count("is not a live instance of this FMU") == rounds, proc.stderr[-3000:]


def links_to(folder: Path, where: Path) -> list[Path]:
    """Entries rockiso-fmu-*/fmu of `where` that are symbolic links to `folder` (what the loader
    used to leave in /tmp for every load from a path holding %20)."""
    found = []
    for entry in where.glob("rockiso-fmu-*"):
        try:
            if (entry / "fmu").is_symlink() and (entry / "fmu").resolve() == folder.resolve():
                found.append(entry)
        except OSError:  # another process's folder, going away
            pass
    return found


@pytest.mark.parametrize("free", [True, False], ids=["freed", "never-freed"])
def test_percent20_path_leaves_nothing_behind(host, unpacked, tmp_path, free):
    """pythonfmu turns "%20" into a space, so the loader hands such a folder over as
    /proc/self/fd/N/resources (a descriptor the instance holds): nothing of the loader's is made in
    $TMPDIR or /tmp while the instance lives, after fmi2FreeInstance or after the process exits
    (also when the host exits without freeing). Before, every such load left
    /tmp/rockiso-fmu-XXXXXX/fmu -> the FMU's folder for good. A $TMPDIR whose own path holds %20
    (as a host may set it) works too."""
    folder = tmp_path / AWKWARD
    shutil.copytree(unpacked["QzsIsolator"], folder)
    tmpdir = tmp_path / "tmp %20 dir"
    tmpdir.mkdir()
    args = host_args(folder, "QzsIsolator", uri_forms(folder / "resources")[0], 5)
    proc = run_host(host, [*args, f"tmpcheck={tmpdir}", f"nofree={int(not free)}"],
                    no_python_env(tmp_path, TMPDIR=str(tmpdir)))
    assert proc.returncode == 0, proc.stderr
    assert len(outputs(proc)) == 5
    lines = proc.stdout.splitlines()
    assert "tmp-live 0" in lines
    assert ("tmp-after 0" in lines) == free
    assert list(tmpdir.iterdir()) == []
    assert links_to(folder, Path("/tmp")) == [] and links_to(folder, tmpdir) == []


def test_percent20_path_needs_no_tmpdir(host, unpacked, tmp_path):
    """A TMPDIR that does not exist does not matter to a load from a path holding %20."""
    folder = unpacked["TiltSensor"]
    assert "%20" in str(folder)
    args = host_args(folder, "TiltSensor", uri_forms(folder / "resources")[0], 5)
    proc = run_host(host, args, no_python_env(tmp_path, TMPDIR=str(tmp_path / "no such tmp")))
    assert proc.returncode == 0, proc.stderr
    assert len(outputs(proc)) == 5


def fake_python(tmp_path: Path, body: str, name: str = "python3") -> Path:
    """A shell script in place of a Python interpreter (the loader runs it as `SCRIPT -c PROBE`)."""
    script = tmp_path / "fake" / name
    script.parent.mkdir(parents=True, exist_ok=True)
    script.write_text("#!/bin/sh\nPATH=/usr/bin:/bin\n" + body)  # the host runs with no PATH to speak of
    script.chmod(0o755)
    return script


def probe_lines(version: str, libpython: str = "/nonexistent/libpython3.so") -> str:
    return (f'echo "executable $0"\necho "version {version}"\necho "libpython {libpython}"\n'
            f"echo usable\n")


@pytest.mark.parametrize("version, text", [
    ("3 99", "Python 3.99 is newer than this loader knows: its start-up of Python (PyConfig) is "
             "verified for Python 3.8, 3.9, 3.10, 3.11, 3.12, 3.13"),
    ("3 14", "Python 3.14 is newer than this loader knows"),
    ("3 7", "Python 3.7; 3.8 or later is needed"),
    ("2 7", "Python 2.7; 3.8 or later is needed"),
])
def test_python_outside_the_verified_versions_is_refused(host, unpacked, tmp_path, version, text):
    folder = unpacked["SeaWave"]
    script = fake_python(tmp_path, probe_lines(version))
    args = host_args(folder, "SeaWave", uri_forms(folder / "resources")[0], 5)
    proc = run_host(host, args, no_python_env(tmp_path, ROCKISO_PYTHON=str(script)), timeout=120)
    assert proc.returncode == 4, proc.stderr
    assert text in proc.stderr, proc.stderr
    assert f"ROCKISO_PYTHON={script}" in proc.stderr


SLOW_CHILDREN = {
    # closes its stdout, then sleeps: EOF at once, but the child does not end
    "closes-stdout-and-sleeps": "exec >&-\necho $$ > {pids}\nsleep 120\n",
    # prints nothing and sleeps, holding stdout
    "sleeps": "echo $$ > {pids}\nsleep 120\n",
    # prints the probe's lines and ends, but leaves a process behind that holds stdout
    "leaves-a-child-holding-stdout": "sleep 120 &\necho $! > {pids}\n" + probe_lines("3 11"),
}


@pytest.mark.parametrize("case", sorted(SLOW_CHILDREN))
def test_every_child_of_the_loader_is_bounded_in_time(host, unpacked, tmp_path, case):
    """The loader's limit for a program it runs covers the whole run (EOF or not); at the limit the
    program and its process group are killed and fmi2Instantiate says so. ROCKISO_LOADER_TIMEOUT
    (seconds, at most the default 30) shortens it for this test; the test's own timeout of 100 s
    only catches a loader that waits without bound (it did: 120 s and forever)."""
    pids = tmp_path / "pids"
    script = fake_python(tmp_path, SLOW_CHILDREN[case].format(pids=pids))
    folder = unpacked["SeaWave"]
    args = host_args(folder, "SeaWave", uri_forms(folder / "resources")[0], 5)
    proc = run_host(host, args, no_python_env(tmp_path, ROCKISO_PYTHON=str(script),
                                              ROCKISO_LOADER_TIMEOUT="1"), timeout=100)
    assert proc.returncode == 4, proc.stderr
    assert "did not finish within 1 s (the loader's limit for a program it runs): killed" in proc.stderr, proc.stderr
    for pid in map(int, pids.read_text().split()):
        assert killed(pid), f"process {pid} of the script still runs and was not sent SIGKILL"


def killed(pid: int) -> bool:
    """Whether process `pid` is gone, a zombie, or has SIGKILL pending (kill() queues the signal
    and returns; the process dies when next scheduled, which on a busy machine is a moment later)."""
    try:
        status = dict(line.split(":\t", 1) for line in
                      Path(f"/proc/{pid}/status").read_text().splitlines() if ":\t" in line)
    except (FileNotFoundError, ProcessLookupError):
        return True
    sigkill = 1 << (9 - 1)
    pending = int(status.get("SigPnd", "0"), 16) | int(status.get("ShdPnd", "0"), 16)
    return status.get("State", "").startswith(("Z", "X")) or bool(pending & sigkill)


def test_recorded_interpreter_must_be_an_absolute_path(host, unpacked, tmp_path):
    """<model>.python holding bin/python3 is refused, and bin/python3 of the host's working folder
    is not run."""
    folder = tmp_path / AWKWARD
    shutil.copytree(unpacked["SeaWave"], folder)
    (folder / "binaries" / "linux64" / "SeaWave.python").write_text("bin/python3\n")
    cwd = tmp_path / "cwd"
    marker = tmp_path / "ran"
    (cwd / "bin").mkdir(parents=True)
    fake = cwd / "bin" / "python3"
    fake.write_text(f"#!/bin/sh\n/usr/bin/touch {marker}\n")
    fake.chmod(0o755)
    args = host_args(folder, "SeaWave", uri_forms(folder / "resources")[0], 5)
    proc = subprocess.run([str(host), *args], capture_output=True, text=True, cwd=cwd,
                          env=no_python_env(tmp_path), timeout=120)
    assert proc.returncode == 4, proc.stderr
    assert "recorded at build time: bin/python3: not an absolute path" in proc.stderr, proc.stderr
    assert not marker.exists()


def test_every_loader_part_is_compiled_and_in_the_build_hash():
    """native_loader.PARTS (FMI 2.0) and PARTS_FMI3 (FMI 3.0: native_fmi3.c for native_fmi2.c) name
    every native_*.c and .h of fmu_src/ (a part left out would not be compiled, or not rebuild the
    FMU when it changes), all are in each FMU's content hash, and no part is over 600 lines."""
    from rockiso import build, native_loader

    folder = native_loader.lock_source().parent
    on_disk = {p.name for p in (*folder.glob("native_*.c"), *folder.glob("native_*.h"))}
    assert on_disk - {"native_start_lock.c"} == set(native_loader.PARTS) | set(native_loader.PARTS_FMI3)
    assert set(native_loader.PARTS) ^ set(native_loader.PARTS_FMI3) == {"native_fmi2.c", "native_fmi3.c"}
    for fmi in (2, 3):
        _, paths = build._content_hash("SeaWave", fmi=fmi)
        for part in (*native_loader.sources(fmi), native_loader.lock_source()):
            assert str(part) in paths
            assert len(part.read_text().splitlines()) <= 600, part.name


def test_a_signal_during_the_probe_does_not_lift_the_limit(host, unpacked, tmp_path):
    """A host signal (caught, no SA_RESTART) interrupting the loader's wait for a probe that holds
    its stdout: the wait goes on under the same limit (before: poll's EINTR fell into a read that
    blocked until the program ended, 120 s here)."""
    script = fake_python(tmp_path, "sleep 120\n")
    folder = unpacked["SeaWave"]
    args = host_args(folder, "SeaWave", uri_forms(folder / "resources")[0], 5)
    proc = run_host(host, [*args, "alarm=300"], no_python_env(tmp_path, ROCKISO_PYTHON=str(script),
                                                                ROCKISO_LOADER_TIMEOUT="2"), timeout=100)
    assert proc.returncode == 4, proc.stderr
    assert "alarms 1" in proc.stdout.splitlines()  # the signal came while the probe ran
    assert "did not finish within 2 s" in proc.stderr, proc.stderr


def test_long_path_and_long_messages_are_not_cut(host, unpacked, tmp_path):
    """PATH longer than 8 KiB with python3 only in its last folder is searched to its end, and the
    list of what was tried (120 unusable python3 on PATH, some 20 KiB) reaches the host whole (the
    loader had 8 KiB buffers for both)."""
    folder = tmp_path / AWKWARD
    shutil.copytree(unpacked["SeaWave"], folder)
    recorded = folder / "binaries" / "linux64" / "SeaWave.python"
    good = recorded.read_text().strip()
    recorded.unlink()
    args = host_args(folder, "SeaWave", uri_forms(folder / "resources")[0], 5)
    fakes = []
    for i in range(120):
        fakes.append(fake_python(tmp_path / f"f{i:03d}", probe_lines("3 7")).parent)
    env = no_python_env(tmp_path, PATH=":".join(map(str, fakes)))
    proc = run_host(host, args, env, timeout=300)
    assert proc.returncode == 4, proc.stderr
    assert len(proc.stderr) > 8192
    assert proc.stderr.count(": Python 3.7; 3.") == 120, proc.stderr[-2000:]
    assert f"python3 on PATH: {fakes[-1]}/python3: Python 3.7" in proc.stderr
    assert "set ROCKISO_PYTHON to its executable" in proc.stderr
    real = fake_python(tmp_path / "real", f'exec {good} "$@"\n').parent  # the venv's Python
    long_path = ":".join(str(tmp_path / ("nowhere-" + "x" * 90 + str(i))) for i in range(100))
    assert len(long_path) > 9000
    proc = run_host(host, args, no_python_env(tmp_path, PATH=f"{long_path}:{real}"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert len(outputs(proc)) == 5
