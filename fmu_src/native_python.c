/* The native loader's Python: finding an interpreter (ROCKISO_PYTHON, else the one recorded at
 * build time in <model>.python, else the first python3 on PATH; each is run once to check it, a
 * run bounded in time as a whole) and starting it in a process that runs no Python yet. */
#include "native_loader.h"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <link.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

typedef struct {
    char executable[PATH_MAX];
    char libpython[PATH_MAX];
    int major, minor;
} Python;

static const char PROBE[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "print('executable', sys.executable)\n"
    "print('version', '%d %d' % sys.version_info[:2])\n"
    "lib, d = '', v('LIBDIR') or ''\n"
    "for n in (v('INSTSONAME'), v('LDLIBRARY')):\n"
    "    for p in ((os.path.join(d, n), os.path.join(d, v('MULTIARCH') or '', n)) if n and '.so' in n else ()):\n"
    "        lib = lib or (p if os.path.isfile(p) else '')\n"
    "print('libpython', lib or v('INSTSONAME') or '')\n"
    "try:\n"
    "    import numpy, scipy\n"
    "    print('usable')\n"
    "except Exception as e:\n"
    "    print('problem', str(e).replace(chr(10), ' '))\n";

#define PROBE_OUTPUT_MAX 65536 /* the probe prints a few lines: more is not our probe talking */

/* CHILD_LIMIT_S, or the shorter ROCKISO_LOADER_TIMEOUT (for tests). */
static int child_limit_s(void) {
    const char *s = getenv("ROCKISO_LOADER_TIMEOUT");
    char *end = NULL;
    long v = s ? strtol(s, &end, 10) : 0;
    return s && end != s && *end == 0 && v >= 1 && v <= CHILD_LIMIT_S ? (int)v : CHILD_LIMIT_S;
}

static long elapsed_ms(const struct timespec *t0) {
    struct timespec t1;
    clock_gettime(CLOCK_MONOTONIC, &t1);
    return (t1.tv_sec - t0->tv_sec) * 1000L + (t1.tv_nsec - t0->tv_nsec) / 1000000L;
}

/* Read the child's stdout until EOF, the limit or PROBE_OUTPUT_MAX; then wait for the child
 * until the limit. At the end its process group is killed (a program that outlived its output, or
 * left something behind holding it), and the child reaped. 0 if it ended in time. */
static int collect(pid_t pid, int fd, char *out, size_t *len, long limit_ms, int *overflow) {
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    int eof = 0, ended = 0, reaped = 0, status = 0;
    *len = 0;
    *overflow = 0;
    while (!eof && !*overflow) {
        long left = limit_ms - elapsed_ms(&t0);
        if (left <= 0) break;
        struct pollfd pfd = {fd, POLLIN, 0};
        int r = poll(&pfd, 1, (int)left);
        if (r < 0 && errno == EINTR) continue; /* a signal: poll again (never fall into a blocking read) */
        if (r == 0) continue;
        ssize_t n = r < 0 ? -1 : read(fd, out + *len, PROBE_OUTPUT_MAX - 1 - *len);
        if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
        if (n <= 0) eof = 1;
        else if ((*len += (size_t)n) == PROBE_OUTPUT_MAX - 1) *overflow = 1;
    }
    out[*len] = 0;
    while (eof && !ended) { /* WNOWAIT: the child stays a zombie, so its group id stays ours */
        siginfo_t info = {0};
        int r = waitid(P_PID, (id_t)pid, &info, WEXITED | WNOHANG | WNOWAIT);
        if (r == 0 && info.si_pid == pid) ended = 1;
        else if (r < 0 && errno == ECHILD) ended = reaped = 1; /* the host ignores SIGCHLD: reaped already */
        else if (r < 0 && errno != EINTR) break;
        else if (elapsed_ms(&t0) >= limit_ms) break;
        else nanosleep(&(struct timespec){0, 10 * 1000000L}, NULL);
    }
    if (!reaped) {
        kill(-pid, SIGKILL); /* the child if it still runs, and whatever it started */
        while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
        }
    }
    return ended ? 0 : -1;
}

/* Run `python -c PROBE`; fill `py` and return 0 if it is usable, else write why into `why`. */
static int probe(const char *python, Python *py, char *why, size_t why_size) {
    int fds[2];
    char *out = malloc(PROBE_OUTPUT_MAX);
    if (!out || pipe2(fds, O_CLOEXEC) != 0) {
        snprintf(why, why_size, "%s", out ? strerror(errno) : "out of memory");
        free(out);
        return -1;
    }
    posix_spawn_file_actions_t fa;
    posix_spawnattr_t attr;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    posix_spawnattr_init(&attr);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP); /* a group of its own, killed as one */
    posix_spawnattr_setpgroup(&attr, 0);
    char *argv[] = {(char *)python, (char *)"-c", (char *)PROBE, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, python, &fa, &attr, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    posix_spawnattr_destroy(&attr);
    close(fds[1]);
    int result = -1, overflow = 0, limit = child_limit_s();
    size_t len = 0;
    memset(py, 0, sizeof *py);
    why[0] = 0;
    if (rc != 0) {
        snprintf(why, why_size, "cannot run it: %s", strerror(rc));
        goto done;
    }
    int ended = collect(pid, fds[0], out, &len, limit * 1000L, &overflow) == 0;
    if (overflow) {
        snprintf(why, why_size, "it printed more than %d bytes: not the answer of a Python interpreter (killed)",
                 PROBE_OUTPUT_MAX - 1);
        goto done;
    }
    if (!ended) {
        snprintf(why, why_size, "it did not finish within %d s (the loader's limit for a program it runs): killed", limit);
        goto done;
    }
    int usable = 0;
    char *save = NULL;
    for (char *line = strtok_r(out, "\n", &save); line; line = strtok_r(NULL, "\n", &save)) {
        char *target = strncmp(line, "executable ", 11) == 0 ? py->executable
                     : strncmp(line, "libpython ", 10) == 0  ? py->libpython : NULL;
        if (target && strlen(strchr(line, ' ') + 1) >= PATH_MAX) {
            snprintf(why, why_size, "it names a path longer than %d bytes", PATH_MAX - 1);
            goto done;
        }
        if (target) snprintf(target, PATH_MAX, "%s", strchr(line, ' ') + 1);
        else if (strncmp(line, "version ", 8) == 0) sscanf(line + 8, "%d %d", &py->major, &py->minor);
        else if (strcmp(line, "usable") == 0) usable = 1;
        else if (strncmp(line, "problem ", 8) == 0) snprintf(why, why_size, "%s", line + 8);
    }
    if (!py->executable[0]) {
        snprintf(why, why_size, "it did not run as a Python interpreter");
    } else if (py->major != 3 || py->minor < PY_MIN_MINOR) {
        snprintf(why, why_size, "Python %d.%d; 3.%d or later is needed", py->major, py->minor, PY_MIN_MINOR);
    } else if (py->minor > PY_MAX_MINOR) {
        int n = snprintf(why, why_size, "Python 3.%d is newer than this loader knows: its start-up of Python "
                         "(PyConfig) is verified for Python", py->minor);
        for (int m = PY_MIN_MINOR; m <= PY_MAX_MINOR && n > 0 && (size_t)n < why_size; m++)
            n += snprintf(why + n, why_size - (size_t)n, " 3.%d%s", m, m < PY_MAX_MINOR ? "," : "");
    } else if (!usable) {
        if (!why[0]) snprintf(why, why_size, "numpy or scipy does not import");
    } else if (!py->libpython[0]) {
        snprintf(why, why_size, "it has no shared libpython (built without --enable-shared)");
    } else {
        result = 0;
    }
done:
    close(fds[0]);
    free(out);
    return result;
}

/* The interpreter recorded at build time: the first line of <model>.python beside this library.
 * 1 if there is none, -1 (with *why) if it is unusable as written, 0 if `out` holds it. */
static int recorded_python(const char *self_dir, char *out, size_t size, const char **why) {
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s.python", self_dir, MODEL);
    FILE *f = fopen(path, "r");
    if (!f) return 1;
    int ok = fgets(out, (int)size, f) != NULL;
    fclose(f);
    if (!ok) return 1;
    if (!strchr(out, '\n') && strlen(out) == size - 1) {
        *why = "longer than PATH_MAX";
        return -1;
    }
    out[strcspn(out, "\r\n")] = 0;
    if (!out[0]) return 1;
    if (out[0] != '/') { /* never looked up from the host's working folder */
        *why = "not an absolute path (write the interpreter's full path into that file)";
        return -1;
    }
    return 0;
}

typedef struct {
    int type;
    const char *func;
    const char *err_msg;
    int exitcode;
} PyStatus_; /* PyStatus, the same layout from 3.8 to 3.13 (PY_MAX_MINOR) */

/* Initialize the interpreter of `py` from `lib` (its libpython, global) as if `py->executable` ran:
 * prefix, stdlib and a venv's site-packages come from that executable. */
static int start_python(void *lib, const Python *py, Buffer *err) {
    PyStatus_ (*set_argv)(void *, ssize_t, char *const *) = (PyStatus_(*)(void *, ssize_t, char *const *))dlsym(lib, "PyConfig_SetBytesArgv");
    PyStatus_ (*init)(const void *) = (PyStatus_(*)(const void *))dlsym(lib, "Py_InitializeFromConfig");
    void (*clear)(void *) = (void (*)(void *))dlsym(lib, "PyConfig_Clear");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(lib, "PyEval_SaveThread");
    void *init_config = dlsym(lib, "PyConfig_InitPythonConfig");
    if (!set_argv || !init || !clear || !save_thread || !init_config) {
        append(err, "%s lacks the PEP 587 initialization API", py->libpython);
        return -1;
    }
    /* PyConfig's size varies by version; this is far more than any version needs. */
    void *config = calloc(1, 1 << 16);
    if (!config) {
        append(err, "out of memory");
        return -1;
    }
    if (py->minor == 8) ((PyStatus_(*)(void *))init_config)(config); /* 3.8 returns a status */
    else ((void (*)(void *))init_config)(config);
    char *argv[] = {(char *)py->executable, NULL};
    PyStatus_ st = set_argv(config, 1, argv);
    if (st.type == 0) {
        /* Python installs handlers for SIGINT, SIGPIPE, SIGXFSZ: they belong to the host. */
        int sigs[] = {SIGINT, SIGPIPE, SIGXFSZ};
        struct sigaction old[3];
        for (int i = 0; i < 3; i++) sigaction(sigs[i], NULL, &old[i]);
        st = init(config);
        for (int i = 0; i < 3; i++) sigaction(sigs[i], &old[i], NULL);
    }
    clear(config);
    free(config);
    if (st.type != 0) {
        append(err, "initializing Python from %s failed: %s%s%s", py->executable, st.func ? st.func : "",
               st.func ? ": " : "", st.err_msg ? st.err_msg : "?");
        return -1;
    }
    save_thread(); /* release the GIL: pythonfmu takes it with PyGILState_Ensure on every call */
    return 0;
}

static int libpython_mapped(struct dl_phdr_info *info, size_t size, void *data) {
    (void)size;
    const char *base = strrchr(info->dlpi_name, '/');
    if (base && strncmp(base + 1, "libpython3", 10) == 0) {
        snprintf((char *)data, PATH_MAX, "%s", info->dlpi_name);
        return 1;
    }
    return 0;
}

static int python_state(void) { /* 0: no libpython global, 1: global, not initialized, 2: running */
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    return is_initialized ? 1 + (is_initialized() != 0) : 0;
}

/* Try the interpreters in order until one is usable (into `py`); what was tried goes to `tried`. */
static int choose(const char *self_dir, Python *py, Buffer *tried) {
    char why[1024], candidate[PATH_MAX];
    const char *override = getenv("ROCKISO_PYTHON"), *bad = NULL;
    if (override && override[0]) { /* an explicit choice is used or reported, never passed over */
        if (probe(override, py, why, sizeof why) == 0) return 1;
        append(tried, "\n  ROCKISO_PYTHON=%s: %s", override, why);
        return 0;
    }
    append(tried, "\n  ROCKISO_PYTHON: not set");
    int recorded = recorded_python(self_dir, candidate, sizeof candidate, &bad);
    if (recorded > 0) append(tried, "\n  recorded at build time (%s/%s.python): none", self_dir, MODEL);
    else if (recorded < 0) append(tried, "\n  recorded at build time: %s: %s", candidate, bad);
    else if (access(candidate, X_OK) != 0) append(tried, "\n  recorded at build time: %s: %s", candidate, strerror(errno));
    else if (probe(candidate, py, why, sizeof why) == 0) return 1;
    else append(tried, "\n  recorded at build time: %s: %s", candidate, why);

    const char *path = getenv("PATH");
    char *dirs = strdup(path ? path : ""); /* any length */
    if (!dirs) {
        append(tried, "\n  python3 on PATH: not searched (out of memory)");
        return 0;
    }
    int any = 0, found = 0;
    char *save = NULL;
    for (char *dir = strtok_r(dirs, ":", &save); dir && !found; dir = strtok_r(NULL, ":", &save)) {
        if ((size_t)snprintf(candidate, sizeof candidate, "%s/python3", dir[0] ? dir : ".") >= sizeof candidate) {
            append(tried, "\n  python3 on PATH: %s/python3: longer than PATH_MAX, skipped", dir);
            continue;
        }
        if (access(candidate, X_OK) != 0 || is_dir(candidate)) continue;
        any = 1;
        if (probe(candidate, py, why, sizeof why) == 0) found = 1;
        else append(tried, "\n  python3 on PATH: %s: %s", candidate, why);
    }
    if (!any && !found) append(tried, "\n  python3 on PATH: none (PATH=%s)", path ? path : "");
    free(dirs);
    return found;
}

/* Make sure a Python runs in this process (native_fmi2.c's head comment, 1). Under global_lock. */
int ensure_python(const char *self_dir, Buffer *err) {
    if (python_state() == 2) return 0;
    char mapped[PATH_MAX] = "";
    if (python_state() == 0 && dl_iterate_phdr(libpython_mapped, mapped)) {
        /* a libpython loaded with RTLD_LOCAL by the host: promote it rather than load a second one */
        dlopen(mapped, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
        if (python_state() == 2) return 0;
    }
    int have_major = 0, have_minor = 0; /* a libpython already global but not running */
    if (python_state() == 1) {
        const char *(*version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
        if (version) sscanf(version(), "%d.%d", &have_major, &have_minor);
    }
    Buffer tried = {0};
    Python py;
    int found = choose(self_dir, &py, &tried), result = -1;
    if (found && have_major && (py.major != have_major || py.minor != have_minor)) {
        append(&tried, "\n  %s is Python %d.%d, but this process already holds libpython %d.%d", py.executable,
               py.major, py.minor, have_major, have_minor);
        found = 0;
    }
    if (found) {
        /* (RTLD_DEFAULT is NULL in glibc: the already-global libpython is used through it) */
        void *lib = have_major ? RTLD_DEFAULT : dlopen(py.libpython, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
        Buffer why_init = {0};
        if (!have_major && !lib) append(&tried, "\n  %s: dlopen %s: %s", py.executable, py.libpython, dlerror());
        else if (start_python(lib, &py, &why_init) == 0) result = 0;
        else append(&tried, "\n  %s: %s", py.executable, text_of(&why_init));
        buffer_free(&why_init);
    }
    if (result != 0)
        append(err, "no usable Python for %s (its Python code needs a Python 3.%d to 3.%d with numpy and scipy). "
               "Tried:%s\nFix: install numpy and scipy into a Python (python3 -m pip install numpy scipy, or "
               ROCKISO_DEPLOY_TOOL " deploy -f %s.fmu run by that Python) and put it first on PATH, or set "
               "ROCKISO_PYTHON to its executable.", MODEL, PY_MIN_MINOR, PY_MAX_MINOR, text_of(&tried), MODEL);
    buffer_free(&tried);
    return result;
}

/* The process-wide lock under which Python is started (native_start_lock.c): loaded from
 * <model>.startlock.so beside this library (or in the unpacked FMU, like pythonfmu's binary) into
 * the global scope, then found by name, so that every rockiso FMU of the process finds the same one.
 * Without it (a host that copied <model>.so alone) this copy's own lock is used: FMUs instantiated
 * at the same moment from several threads could then race to start Python. */
#define START_LOCK_SYMBOL "rockiso_python_start_lock_v1"
pthread_mutex_t *start_lock(const char *self_dir, const char *resources) {
    static pthread_mutex_t *lock; /* guarded by global_lock */
    pthread_mutex_lock(&global_lock);
    if (!lock) lock = (pthread_mutex_t *)dlsym(RTLD_DEFAULT, START_LOCK_SYMBOL);
    if (!lock) {
        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s/%s.startlock.so", self_dir, MODEL);
        if (!is_file(path)) snprintf(path, sizeof path, "%s/../binaries/" ROCKISO_PLATFORM_DIR "/%s.startlock.so", resources, MODEL);
        if (dlopen(path, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE))
            lock = (pthread_mutex_t *)dlsym(RTLD_DEFAULT, START_LOCK_SYMBOL);
    }
    pthread_mutex_t *found = lock;
    pthread_mutex_unlock(&global_lock);
    return found;
}
