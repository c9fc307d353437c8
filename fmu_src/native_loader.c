/* rockiso's native loading layer: binaries/linux64/<model>.so of every rockiso FMU on Linux.
 *
 * pythonfmu 0.7.0's binary is not linked to libpython (its 45 Py* symbols stay undefined), so a
 * native host that dlopens it with RTLD_LOCAL fails, and it mishandles several FMI inputs. This
 * library is what the host loads instead; it carries pythonfmu's binary beside it
 * (<model>.pythonfmu.so) and forwards every fmi2 function to it, after:
 *
 * 1. Python. If the process already runs Python (a Python host such as fmpy or libcosimpy:
 *    Py_IsInitialized is in the global scope and true), nothing about the interpreter changes.
 *    Otherwise it picks a Python (ROCKISO_PYTHON, else the interpreter recorded at build time in
 *    <model>.python beside this file, else the first python3 on PATH; each must import numpy and
 *    scipy, checked by running it once), dlopens that Python's libpython with RTLD_GLOBAL and
 *    initializes it with that interpreter as program name, so that its own prefix and a venv's
 *    site-packages are used (the host's signal handlers are put back afterwards). Only then is
 *    pythonfmu's binary loaded. When no Python is usable, fmi2Instantiate logs what was tried and
 *    how to fix it and returns NULL.
 * 2. The resource location: any RFC 3986 file URI (file:///p, file://localhost/p, file:/p) is
 *    percent-decoded into the plain path pythonfmu expects (it decodes only %20 itself).
 * 3. Logging: pythonfmu gets a logger of ours with logging on, so that the Python side's messages
 *    always reach this layer; warnings and errors go to the host's logger whether or not the host
 *    turned debug logging on, the rest as fmi2SetDebugLogging says (handled here). A '%' in a
 *    message reaches the host escaped as "%%" (pythonfmu passes text as the printf format).
 * 4. Statuses: the Python base slave reports a recoverable rejection by logging it with fmi2Error
 *    and returning normally (pythonfmu itself knows only OK, Discard and Fatal); a call during
 *    which an error was logged returns fmi2Error. After fmi2Fatal the instance is refused.
 * 5. Calls pythonfmu would crash on: NULL or foreign instance and state pointers, NULL arrays, a
 *    serialization buffer of the wrong size, state bytes that are not a state of this FMU (header
 *    checked here, payload in fmu_src/fmu_state.py), a wrong fmuType or GUID.
 *
 * Compiled by rockiso.native_loader with -DROCKISO_MODEL_IDENTIFIER and -DROCKISO_GUID.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <link.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "fmi2Functions.h"

#if !defined(ROCKISO_MODEL_IDENTIFIER) || !defined(ROCKISO_GUID)
#error "compile with -DROCKISO_MODEL_IDENTIFIER=\"Name\" -DROCKISO_GUID=\"{...}\""
#endif

#define EXPORT __attribute__((visibility("default")))
#define MODEL ROCKISO_MODEL_IDENTIFIER
#define MAX_NVR (1u << 20)     /* more value references in one call is a host bug, not a model */
#define PROBE_TIMEOUT_MS 120000 /* importing scipy from a cold disk can take a while */
#define STATE_MAGIC "RKSTATE" /* 7 characters and a NUL: fmu_src/fmu_state.py, MAGIC */
#define STATE_VERSION 1

extern char **environ;

/* The handshake: the Python base slave looks for this symbol in its own binaries/linux64/<model>.so
 * (ctypes, RTLD_NOLOAD) to know that recoverable rejections may be logged instead of raised. */
EXPORT int rockiso_loader_abi(void) { return 1; }

/* ---------------------------------------------------------------------------------- pythonfmu */
#define INNER_FUNCTIONS(X)                                                                        \
    X(Instantiate) X(FreeInstance) X(SetupExperiment) X(EnterInitializationMode)                \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal) X(GetInteger) X(GetBoolean)       \
    X(GetString) X(SetReal) X(SetInteger) X(SetBoolean) X(SetString) X(GetFMUstate)             \
    X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize) X(SerializeFMUstate)                \
    X(DeSerializeFMUstate) X(DoStep)

static struct {
#define DECLARE(name) fmi2##name##TYPE *name;
    INNER_FUNCTIONS(DECLARE)
#undef DECLARE
} inner;
static void *inner_lib;
static pthread_mutex_t global_lock = PTHREAD_MUTEX_INITIALIZER; /* this copy's statics */
/* pythonfmu's fmi2Instantiate sets up static state of its binary on its first call, unguarded */
static pthread_mutex_t instantiate_lock = PTHREAD_MUTEX_INITIALIZER;
static int live_instances;

/* ------------------------------------------------------------------------------- instances */
#define INSTANCE_MAGIC 0x524b4953u /* "RKIS" */
#define STATE_BOX_MAGIC 0x524b5354u /* "RKST" */

typedef struct StateBox {
    uint32_t magic;
    fmi2FMUstate inner;
    struct StateBox *next;
} StateBox;

typedef struct Instance {
    uint32_t magic;
    struct Instance *next;  /* registry of live instances */
    fmi2Component inner;
    char *name;
    fmi2CallbackFunctions host;  /* the host's callbacks (copied: the host's struct may go away) */
    fmi2CallbackFunctions relay; /* what pythonfmu gets: our logger, environment = this */
    int has_host_logger;
    int debug_logging;
    char **categories;
    size_t n_categories;
    fmi2Status worst; /* worst status logged during the current call */
    int lost;         /* pythonfmu returned fmi2Fatal: its Python objects are released */
    int stepped;      /* a doStep succeeded: last_time is meaningful */
    double last_time; /* end of the last successful step (fmi2LastSuccessfulTime) */
    StateBox *states;
} Instance;

static Instance *instances; /* guarded by global_lock */

static const char *category_of(fmi2Status s) {
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

static int category_enabled(const Instance *in, const char *category) {
    if (in->n_categories == 0) return 1;
    for (size_t i = 0; i < in->n_categories; i++)
        if (strcmp(in->categories[i], "logAll") == 0 || (category && strcmp(in->categories[i], category) == 0))
            return 1;
    return 0;
}

/* Pass one message on to the host (or to stderr when the host gave no logger: never silent). */
static void emit(Instance *in, fmi2Status status, const char *category, const char *message) {
    if (in->has_host_logger) {
        /* FMI's message is a printf format: a literal '%' is written "%%" (not passed as a "%s"
         * argument, which hosts that print the format as it is, such as fmpy, would show) */
        char text[8192];
        size_t n = 0;
        for (const char *p = message; *p && n + 2 < sizeof text; p++) {
            if (*p == '%') text[n++] = '%';
            text[n++] = *p;
        }
        text[n] = 0;
        in->host.logger(in->host.componentEnvironment, in->name, status, category, text);
    } else if (status >= fmi2Warning) {
        fprintf(stderr, "[%s] %s: %s\n", in->name, category ? category : "", message);
    }
}

/* pythonfmu's messages: `message` is text, not a format (pythonfmu passes it as the format). */
static void relay_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                         fmi2String category, fmi2String message, ...) {
    (void)name;
    Instance *in = (Instance *)env;
    if (!in || in->magic != INSTANCE_MAGIC) return;
    if (status > in->worst && status <= fmi2Fatal) in->worst = status;
    if (status >= fmi2Warning || (in->debug_logging && category_enabled(in, category)))
        emit(in, status, category, message ? message : "");
}

static void say(Instance *in, fmi2Status status, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void say(Instance *in, fmi2Status status, const char *fmt, ...) {
    char text[8192];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (status > in->worst && status <= fmi2Fatal) in->worst = status;
    emit(in, status, category_of(status), text);
}

/* The instance behind `c`, or NULL (with fmi2Error returned by the caller) for a pointer that is
 * not a live instance of this FMU: freed, from another FMU, or garbage. */
static Instance *find(fmi2Component c) {
    Instance *found = NULL;
    pthread_mutex_lock(&global_lock);
    for (Instance *in = instances; in; in = in->next)
        if ((void *)in == c) { found = in; break; }
    pthread_mutex_unlock(&global_lock);
    return found;
}

static Instance *enter(fmi2Component c, const char *call, fmi2Status *refusal) {
    Instance *in = find(c);
    if (!in) {
        fprintf(stderr, "%s (%s): %p is not a live instance of this FMU\n", call, MODEL, c);
        *refusal = fmi2Error;
        return NULL;
    }
    in->worst = fmi2OK;
    if (in->lost) {
        say(in, fmi2Fatal, "%s: the instance was lost by an earlier fmi2Fatal; only fmi2FreeInstance is allowed", call);
        *refusal = fmi2Fatal;
        return NULL;
    }
    return in;
}

static fmi2Status leave(Instance *in, fmi2Status status) {
    if (status == fmi2Fatal) in->lost = 1;
    fmi2Status logged = in->worst > fmi2Error ? fmi2Error : in->worst;
    return status > logged ? status : logged;
}

#define ENTER(call)                                                                               \
    fmi2Status refusal_;                                                                          \
    Instance *in = enter(c, call, &refusal_);                                                     \
    if (!in) return refusal_;

#define CHECK_ARRAYS(call, nvr, vr, value)                                                        \
    if ((nvr) > 0 && (!(vr) || !(value))) {                                                       \
        say(in, fmi2Error, "%s: NULL value reference or value array with nvr = %zu", call, (size_t)(nvr)); \
        return fmi2Error;                                                                         \
    }                                                                                             \
    if ((nvr) > MAX_NVR) {                                                                        \
        say(in, fmi2Error, "%s: nvr = %zu value references in one call; at most %u", call, (size_t)(nvr), MAX_NVR); \
        return fmi2Error;                                                                         \
    }

/* -------------------------------------------------------------------------------- text utils */
typedef struct {
    char text[8192];
    size_t len;
} Buffer;

static void append(Buffer *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void append(Buffer *b, const char *fmt, ...) {
    if (b->len >= sizeof b->text - 1) return;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(b->text + b->len, sizeof b->text - b->len, fmt, ap);
    va_end(ap);
    if (n > 0) b->len = b->len + (size_t)n < sizeof b->text ? b->len + (size_t)n : sizeof b->text - 1;
}

static int hexval(int ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* The plain path of a file URI (RFC 8089: file:///p, file://localhost/p, file:/p) with every
 * percent-escape decoded; a bare absolute path is taken as it is. 0 on success, else *why. */
static int uri_to_path(const char *uri, char *out, size_t size, const char **why, int decode) {
    const char *p;
    if (strncmp(uri, "file://localhost/", 17) == 0) p = uri + 16;
    else if (strncmp(uri, "file:///", 8) == 0) p = uri + 7;
    else if (strncmp(uri, "file://", 7) == 0) { *why = "names a remote host (only file:///, file://localhost/ and file:/ are local)"; return -1; }
    else if (strncmp(uri, "file:/", 6) == 0) p = uri + 5;
    else if (uri[0] == '/') { snprintf(out, size, "%s", uri); return strlen(uri) < size ? 0 : ((*why = "is too long"), -1); }
    else { *why = "is not a file: URI"; return -1; }
    size_t n = 0;
    /* '?' and '#' are taken literally: a resource location has no query or fragment, and hosts that
     * do not escape their paths at all then still work */
    for (; *p; p++) {
        int ch = (unsigned char)*p;
        if (decode && ch == '%' && hexval(p[1]) >= 0 && hexval(p[2]) >= 0) {
            ch = hexval(p[1]) * 16 + hexval(p[2]);
            p += 2;
            if (ch == 0) { *why = "contains %00"; return -1; }
        }
        /* a '%' not followed by two hex digits is kept, for the same reason */
        if (n + 1 >= size) { *why = "is too long"; return -1; }
        out[n++] = (char)ch;
    }
    while (n > 1 && out[n - 1] == '/') n--; /* .../resources/ names the same folder */
    out[n] = 0;
    return 0;
}

static void dirname_of(const char *path, char *out, size_t size) {
    snprintf(out, size, "%s", path);
    char *slash = strrchr(out, '/');
    if (slash && slash != out) *slash = 0;
    else if (slash) slash[1] = 0;
}

static int is_dir(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

static int is_file(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

/* ---------------------------------------------------------------------------------- Python */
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

/* Run `python -c PROBE`; fill `py` and return 0 if it is usable, else write why into `why`. */
static int probe(const char *python, Python *py, char *why, size_t why_size) {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) { snprintf(why, why_size, "pipe: %s", strerror(errno)); return -1; }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    char *argv[] = {(char *)python, (char *)"-c", (char *)PROBE, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, python, &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    if (rc != 0) { close(fds[0]); snprintf(why, why_size, "cannot run it: %s", strerror(rc)); return -1; }
    char out[16384];
    size_t len = 0;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
        clock_gettime(CLOCK_MONOTONIC, &t1);
        long left = PROBE_TIMEOUT_MS - ((t1.tv_sec - t0.tv_sec) * 1000 + (t1.tv_nsec - t0.tv_nsec) / 1000000);
        struct pollfd pfd = {fds[0], POLLIN, 0};
        if (left <= 0 || poll(&pfd, 1, (int)left) == 0) { kill(pid, SIGKILL); break; }
        ssize_t n = read(fds[0], out + len, sizeof out - 1 - len);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        len += (size_t)n;
        if (len == sizeof out - 1) break;
    }
    out[len] = 0;
    close(fds[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    } /* ECHILD when the host ignores SIGCHLD: the output decides */
    memset(py, 0, sizeof *py);
    int usable = 0;
    why[0] = 0;
    char *save = NULL;
    for (char *line = strtok_r(out, "\n", &save); line; line = strtok_r(NULL, "\n", &save)) {
        if (strncmp(line, "executable ", 11) == 0) snprintf(py->executable, sizeof py->executable, "%s", line + 11);
        else if (strncmp(line, "libpython ", 10) == 0) snprintf(py->libpython, sizeof py->libpython, "%s", line + 10);
        else if (strncmp(line, "version ", 8) == 0) sscanf(line + 8, "%d %d", &py->major, &py->minor);
        else if (strcmp(line, "usable") == 0) usable = 1;
        else if (strncmp(line, "problem ", 8) == 0) snprintf(why, why_size, "%s", line + 8);
    }
    if (!py->executable[0]) { snprintf(why, why_size, "it did not run as a Python interpreter"); return -1; }
    if (py->major != 3 || py->minor < 8) { snprintf(why, why_size, "Python %d.%d; 3.8 or later is needed", py->major, py->minor); return -1; }
    if (!usable) { if (!why[0]) snprintf(why, why_size, "numpy or scipy does not import"); return -1; }
    if (!py->libpython[0]) { snprintf(why, why_size, "it has no shared libpython (built without --enable-shared)"); return -1; }
    return 0;
}

/* The interpreter recorded at build time: the first line of <model>.python beside this library. */
static int recorded_python(const char *self_dir, char *out, size_t size) {
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s.python", self_dir, MODEL);
    FILE *f = fopen(path, "r");
    if (!f) return -1;
    int ok = fgets(out, (int)size, f) != NULL;
    fclose(f);
    if (!ok) return -1;
    out[strcspn(out, "\r\n")] = 0;
    return out[0] ? 0 : -1;
}

typedef struct {
    int type;
    const char *func;
    const char *err_msg;
    int exitcode;
} PyStatus_; /* PyStatus, the same layout from 3.8 to 3.13 */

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
    if (!config) { append(err, "out of memory"); return -1; }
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

/* Make sure a Python runs in this process (see the file comment, 1). Called under global_lock. */
static int ensure_python(const char *self_dir, Buffer *err) {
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

    Buffer tried = {{0}, 0};
    Python py;
    char why[1024], candidate[PATH_MAX];
    int found = 0;
    const char *override = getenv("ROCKISO_PYTHON");
    if (override && override[0]) {
        /* an explicit choice is used or reported, never silently passed over */
        if (probe(override, &py, why, sizeof why) == 0) found = 1;
        else append(&tried, "\n  ROCKISO_PYTHON=%s: %s", override, why);
    } else {
        append(&tried, "\n  ROCKISO_PYTHON: not set");
        if (recorded_python(self_dir, candidate, sizeof candidate) != 0) {
            append(&tried, "\n  recorded at build time (%s/%s.python): none", self_dir, MODEL);
        } else if (access(candidate, X_OK) != 0) {
            append(&tried, "\n  recorded at build time: %s: %s", candidate, strerror(errno));
        } else if (probe(candidate, &py, why, sizeof why) == 0) {
            found = 1;
        } else {
            append(&tried, "\n  recorded at build time: %s: %s", candidate, why);
        }
        const char *path = getenv("PATH");
        char dirs[8192];
        snprintf(dirs, sizeof dirs, "%s", path ? path : "");
        int any = 0;
        char *save = NULL;
        for (char *dir = strtok_r(dirs, ":", &save); dir && !found; dir = strtok_r(NULL, ":", &save)) {
            snprintf(candidate, sizeof candidate, "%s/python3", dir[0] ? dir : ".");
            if (access(candidate, X_OK) != 0 || is_dir(candidate)) continue;
            any = 1;
            if (probe(candidate, &py, why, sizeof why) == 0) found = 1;
            else append(&tried, "\n  python3 on PATH: %s: %s", candidate, why);
        }
        if (!any && !found) append(&tried, "\n  python3 on PATH: none (PATH=%s)", path ? path : "");
    }
    if (found && have_major && (py.major != have_major || py.minor != have_minor)) {
        append(&tried, "\n  %s is Python %d.%d, but this process already holds libpython %d.%d", py.executable,
               py.major, py.minor, have_major, have_minor);
        found = 0;
    }
    if (found) {
        /* (RTLD_DEFAULT is NULL in glibc: the already-global libpython is used through it) */
        void *lib = have_major ? RTLD_DEFAULT : dlopen(py.libpython, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE);
        if (!have_major && !lib) {
            append(&tried, "\n  %s: dlopen %s: %s", py.executable, py.libpython, dlerror());
        } else {
            Buffer why_init = {{0}, 0};
            if (start_python(lib, &py, &why_init) == 0) return 0;
            append(&tried, "\n  %s: %s", py.executable, why_init.text);
        }
    }
    append(err, "no usable Python for %s (its Python code needs a Python >= 3.8 with numpy and scipy). Tried:%s\n"
           "Fix: install numpy and scipy into a Python (python3 -m pip install numpy scipy, or "
           "pythonfmu deploy -f %s.fmu run by that Python) and put it first on PATH, or set "
           "ROCKISO_PYTHON to its executable.", MODEL, tried.text, MODEL);
    return -1;
}

/* At exit pythonfmu's static shared_ptr<PyState> is destroyed by the exit handlers, and then its
 * destructor function resets it again: a use after free that corrupts the heap of a host that exits
 * with the library loaded (valgrind: "Invalid read ... in finalizePythonInterpreter"; glibc then
 * aborts in another library's destructor). Resetting it first, while it is alive, makes both later
 * steps no-ops. */
static void release_pythonfmu(void) {
    void (*finalize)(void) = inner_lib ? (void (*)(void))dlsym(inner_lib, "finalizePythonInterpreter") : NULL;
    if (finalize) finalize();
}

static int load_inner(const char *self_dir, const char *resources, Buffer *err) {
    if (inner_lib) return 0;
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s.pythonfmu.so", self_dir, MODEL);
    if (!is_file(path)) /* a host that copied only <model>.so elsewhere: the unpacked FMU has it */
        snprintf(path, sizeof path, "%s/../binaries/linux64/%s.pythonfmu.so", resources, MODEL);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { append(err, "cannot load pythonfmu's binary: %s", dlerror()); return -1; }
#define RESOLVE(name)                                                                             \
    if (!(inner.name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name))) {                           \
        append(err, "%s lacks fmi2" #name, path);                                               \
        dlclose(lib);                                                                             \
        return -1;                                                                                \
    }
    INNER_FUNCTIONS(RESOLVE)
#undef RESOLVE
    inner_lib = lib;
    atexit(release_pythonfmu); /* registered after pythonfmu's static constructors: runs first */
    return 0;
}

static void self_dir(char *out, size_t size) {
    Dl_info info;
    if (dladdr((void *)rockiso_loader_abi, &info) && info.dli_fname) {
        char real[PATH_MAX];
        dirname_of(realpath(info.dli_fname, real) ? real : info.dli_fname, out, size);
    } else {
        snprintf(out, size, ".");
    }
}

/* pythonfmu turns every "%20" of the path it is given into a space: a path that really contains
 * "%20" is handed over through a symbolic link to the unpacked FMU in a fresh temporary folder. */
static int pythonfmu_path(const char *resources, char *out, size_t size, Buffer *err) {
    if (!strstr(resources, "%20")) { snprintf(out, size, "%s", resources); return 0; }
    char root[PATH_MAX], tmpl[] = "/tmp/rockiso-fmu-XXXXXX", link_path[PATH_MAX];
    dirname_of(resources, root, sizeof root);
    if (!mkdtemp(tmpl)) { append(err, "mkdtemp: %s", strerror(errno)); return -1; }
    snprintf(link_path, sizeof link_path, "%s/fmu", tmpl);
    if (symlink(root, link_path) != 0) { append(err, "symlink: %s", strerror(errno)); return -1; }
    snprintf(out, size, "%s/resources", link_path);
    return 0;
}

/* The process-wide lock under which Python is started (native_start_lock.c): loaded from
 * <model>.startlock.so beside this library (or in the unpacked FMU, like pythonfmu's binary) into
 * the global scope, then found by name, so that every rockiso FMU of the process finds the same one.
 * Without it (a host that copied <model>.so alone) this copy's own lock is used: FMUs instantiated
 * at the same moment from several threads could then race to start Python. */
#define START_LOCK_SYMBOL "rockiso_python_start_lock_v1"
static pthread_mutex_t *start_lock(const char *self_dir, const char *resources) {
    static pthread_mutex_t *lock; /* guarded by global_lock */
    pthread_mutex_lock(&global_lock);
    if (!lock) lock = (pthread_mutex_t *)dlsym(RTLD_DEFAULT, START_LOCK_SYMBOL);
    if (!lock) {
        char path[PATH_MAX];
        snprintf(path, sizeof path, "%s/%s.startlock.so", self_dir, MODEL);
        if (!is_file(path)) snprintf(path, sizeof path, "%s/../binaries/linux64/%s.startlock.so", resources, MODEL);
        if (dlopen(path, RTLD_NOW | RTLD_GLOBAL | RTLD_NODELETE))
            lock = (pthread_mutex_t *)dlsym(RTLD_DEFAULT, START_LOCK_SYMBOL);
    }
    pthread_mutex_t *found = lock;
    pthread_mutex_unlock(&global_lock);
    return found;
}

/* ------------------------------------------------------------------------ FMI: instantiation */
EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

static void free_shell(Instance *in) {
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    free(in->name);
    in->magic = 0;
    free(in);
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    in->magic = INSTANCE_MAGIC;
    in->name = strdup(instanceName ? instanceName : "");
    if (functions) in->host = *functions;
    in->has_host_logger = functions && functions->logger;
    in->debug_logging = loggingOn == fmi2True;
    in->relay.logger = relay_logger;
    in->relay.allocateMemory = in->host.allocateMemory ? in->host.allocateMemory : calloc;
    in->relay.freeMemory = in->host.freeMemory ? in->host.freeMemory : free;
    in->relay.componentEnvironment = in;
    in->last_time = NAN;
    if (!in->name) { free(in); return NULL; }

    if (fmuType != fmi2CoSimulation) {
        say(in, fmi2Error, "fmi2Instantiate: %s is a co-simulation FMU only (fmuType = %d)", MODEL, (int)fmuType);
        free_shell(in);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, ROCKISO_GUID) != 0) {
        say(in, fmi2Error, "fmi2Instantiate: GUID %s does not match this %s binary's %s (a modelDescription.xml of another build?)",
            fmuGUID ? fmuGUID : "NULL", MODEL, ROCKISO_GUID);
        free_shell(in);
        return NULL;
    }
    char resources[PATH_MAX], literal[PATH_MAX], given[PATH_MAX], dir[PATH_MAX];
    const char *why = NULL;
    if (!fmuResourceLocation || uri_to_path(fmuResourceLocation, resources, sizeof resources, &why, 1) != 0) {
        say(in, fmi2Error, "fmi2Instantiate: the resource location %s %s", fmuResourceLocation ? fmuResourceLocation : "NULL",
            why ? why : "is missing");
        free_shell(in);
        return NULL;
    }
    /* Some hosts put a plain path after file:// without escaping it (fmu-manipulation-toolbox's
     * container does): a literal "%41" in such a path is not an escape. */
    if (!is_dir(resources) && uri_to_path(fmuResourceLocation, literal, sizeof literal, &why, 0) == 0 && is_dir(literal))
        snprintf(resources, sizeof resources, "%s", literal);
    if (!is_dir(resources)) {
        say(in, fmi2Error, "fmi2Instantiate: the resource location %s is not a folder (decoded: %s)", fmuResourceLocation, resources);
        free_shell(in);
        return NULL;
    }
    self_dir(dir, sizeof dir);
    Buffer err = {{0}, 0};
    pthread_mutex_t *start = start_lock(dir, resources); /* lock order: start, then global_lock */
    if (start) pthread_mutex_lock(start);
    pthread_mutex_lock(&global_lock);
    int ready = ensure_python(dir, &err) == 0 && load_inner(dir, resources, &err) == 0 &&
                pythonfmu_path(resources, given, sizeof given, &err) == 0;
    pthread_mutex_unlock(&global_lock);
    if (start) pthread_mutex_unlock(start);
    if (!ready) {
        say(in, fmi2Error, "fmi2Instantiate: %s", err.text);
        free_shell(in);
        return NULL;
    }
    /* logging on: pythonfmu forwards a message only when it is, and this layer filters */
    pthread_mutex_lock(&instantiate_lock);
    in->inner = inner.Instantiate(in->name, fmuType, fmuGUID, given, &in->relay, visible, fmi2True);
    pthread_mutex_unlock(&instantiate_lock);
    if (!in->inner) {
        say(in, fmi2Error, "fmi2Instantiate: pythonfmu could not create the instance (see the messages before)");
        free_shell(in);
        return NULL;
    }
    pthread_mutex_lock(&global_lock);
    in->next = instances;
    instances = in;
    live_instances++;
    pthread_mutex_unlock(&global_lock);
    return in;
}

static void free_box(Instance *in, StateBox *box) {
    fmi2FMUstate s = box->inner;
    if (!in->lost) inner.FreeFMUstate(in->inner, &s);
    box->magic = 0;
    free(box);
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *in = find(c);
    if (!in) {
        if (c) fprintf(stderr, "fmi2FreeInstance (%s): %p is not a live instance of this FMU\n", MODEL, c);
        return;
    }
    pthread_mutex_lock(&global_lock);
    for (Instance **p = &instances; *p; p = &(*p)->next)
        if (*p == in) { *p = in->next; break; }
    live_instances--;
    pthread_mutex_unlock(&global_lock);
    while (in->states) {
        StateBox *next = in->states->next;
        free_box(in, in->states);
        in->states = next;
    }
    inner.FreeInstance(in->inner); /* after a Fatal too: fmu_src keeps pythonfmu's objects alive */
    free_shell(in);
}

__attribute__((destructor)) static void unload(void) {
    /* never unload pythonfmu's code while an instance of it lives */
    if (inner_lib && live_instances == 0) {
        dlclose(inner_lib);
        inner_lib = NULL;
    }
}

/* -------------------------------------------------------------------------- FMI: the rest */
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging");
    if (nCategories > 0 && !categories) {
        say(in, fmi2Error, "fmi2SetDebugLogging: nCategories = %zu with a NULL array", nCategories);
        return fmi2Error;
    }
    static const char *known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};
    char **copy = calloc(nCategories ? nCategories : 1, sizeof *copy);
    if (!copy) return fmi2Error;
    size_t n = 0;
    fmi2Status status = fmi2OK;
    for (size_t i = 0; i < nCategories; i++) {
        int ok = 0;
        for (size_t k = 0; categories[i] && k < sizeof known / sizeof *known; k++) ok |= strcmp(categories[i], known[k]) == 0;
        if (!ok) {
            say(in, fmi2Warning, "fmi2SetDebugLogging: unknown log category %s ignored (known: logStatusWarning, "
                "logStatusDiscard, logStatusError, logStatusFatal, logAll)", categories[i] ? categories[i] : "NULL");
            status = fmi2Warning;
            continue;
        }
        copy[n++] = strdup(categories[i]);
    }
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = copy;
    in->n_categories = n;
    in->debug_logging = loggingOn == fmi2True;
    return status;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER("fmi2SetupExperiment");
    return leave(in, inner.SetupExperiment(in->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

#define SIMPLE(name)                                                                              \
    EXPORT fmi2Status fmi2##name(fmi2Component c) {                                               \
        ENTER("fmi2" #name);                                                                      \
        return leave(in, inner.name(in->inner));                                                  \
    }
SIMPLE(EnterInitializationMode)
SIMPLE(ExitInitializationMode)
SIMPLE(Terminate)

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    ENTER("fmi2Reset");
    in->stepped = 0;
    in->last_time = NAN;
    return leave(in, inner.Reset(in->inner));
}

#define GETSET(name, type)                                                                        \
    EXPORT fmi2Status fmi2##name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) { \
        ENTER("fmi2" #name);                                                                      \
        CHECK_ARRAYS("fmi2" #name, nvr, vr, value);                                                \
        if (nvr == 0) return fmi2OK;                                                              \
        return leave(in, inner.name(in->inner, vr, nvr, value));                                  \
    }
GETSET(GetReal, fmi2Real)
GETSET(GetInteger, fmi2Integer)
GETSET(GetBoolean, fmi2Boolean)
GETSET(GetString, fmi2String)
GETSET(SetReal, const fmi2Real)
GETSET(SetInteger, const fmi2Integer)
GETSET(SetBoolean, const fmi2Boolean)

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    ENTER("fmi2SetString");
    CHECK_ARRAYS("fmi2SetString", nvr, vr, value);
    for (size_t i = 0; i < nvr; i++)
        if (!value[i]) { say(in, fmi2Error, "fmi2SetString: value[%zu] is NULL", i); return fmi2Error; }
    if (nvr == 0) return fmi2OK;
    return leave(in, inner.SetString(in->inner, vr, nvr, value));
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER("fmi2DoStep");
    fmi2Status s = leave(in, inner.DoStep(in->inner, currentCommunicationPoint, communicationStepSize,
                                          noSetFMUStatePriorToCurrentPoint));
    if (s <= fmi2Warning) {
        in->stepped = 1;
        in->last_time = currentCommunicationPoint + communicationStepSize;
    }
    return s;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep");
    say(in, fmi2Error, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending here, so there is nothing to cancel");
    return fmi2Error;
}

/* pythonfmu's own answers are wrong for our FMUs (a discarded step set "terminated"): answer here. */
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ENTER("fmi2GetStatus");
    (void)value;
    say(in, fmi2Discard, "fmi2GetStatus(%d): no asynchronous step is ever pending", (int)s);
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ENTER("fmi2GetRealStatus");
    if (s == fmi2LastSuccessfulTime && value) { *value = in->last_time; return fmi2OK; }
    say(in, fmi2Discard, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available (asked %d)", (int)s);
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ENTER("fmi2GetIntegerStatus");
    (void)value;
    say(in, fmi2Discard, "fmi2GetIntegerStatus(%d): not available", (int)s);
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ENTER("fmi2GetBooleanStatus");
    if (s == fmi2Terminated && value) { *value = fmi2False; return fmi2OK; } /* never asks to stop */
    say(in, fmi2Discard, "fmi2GetBooleanStatus: only fmi2Terminated is available (asked %d)", (int)s);
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ENTER("fmi2GetStringStatus");
    (void)value;
    say(in, fmi2Discard, "fmi2GetStringStatus(%d): not available", (int)s);
    return fmi2Discard;
}

#define UNSUPPORTED(name, ...)                                                                    \
    EXPORT fmi2Status fmi2##name(fmi2Component c, __VA_ARGS__) {                                  \
        ENTER("fmi2" #name);                                                                      \
        say(in, fmi2Error, "fmi2" #name " is not supported by %s (see its modelDescription)", MODEL); \
        return fmi2Error;                                                                         \
    }
UNSUPPORTED(GetDirectionalDerivative, const fmi2ValueReference a[], size_t b, const fmi2ValueReference d[],
            size_t e, const fmi2Real f[], fmi2Real g[])
UNSUPPORTED(SetRealInputDerivatives, const fmi2ValueReference a[], size_t b, const fmi2Integer d[], const fmi2Real e[])
UNSUPPORTED(GetRealOutputDerivatives, const fmi2ValueReference a[], size_t b, const fmi2Integer d[], fmi2Real e[])

/* ------------------------------------------------------------------------------- FMU state */
static StateBox *find_box(Instance *in, fmi2FMUstate state) {
    for (StateBox *b = in->states; b; b = b->next)
        if ((void *)b == state) return b;
    return NULL;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER("fmi2GetFMUstate");
    if (!state) { say(in, fmi2Error, "fmi2GetFMUstate: NULL state pointer"); return fmi2Error; }
    StateBox *box = *state ? find_box(in, *state) : NULL;
    if (*state && !box) {
        say(in, fmi2Error, "fmi2GetFMUstate: *FMUstate = %p is neither NULL nor a state of this instance", *state);
        return fmi2Error;
    }
    fmi2FMUstate got = NULL;
    fmi2Status s = leave(in, inner.GetFMUstate(in->inner, &got));
    if (s > fmi2Warning || !got) return s > fmi2Warning ? s : fmi2Error;
    if (box) { /* FMI: a given state is overwritten */
        fmi2FMUstate old = box->inner;
        inner.FreeFMUstate(in->inner, &old);
        box->inner = got;
        return s;
    }
    box = calloc(1, sizeof *box);
    if (!box) { inner.FreeFMUstate(in->inner, &got); return fmi2Error; }
    box->magic = STATE_BOX_MAGIC;
    box->inner = got;
    box->next = in->states;
    in->states = box;
    *state = box;
    return s;
}

#define FIND_BOX(call)                                                                            \
    StateBox *box = find_box(in, state);                                                          \
    if (!box) {                                                                                   \
        say(in, fmi2Error, "%s: %p is not a live FMU state of this instance", call, (void *)state); \
        return fmi2Error;                                                                         \
    }

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    ENTER("fmi2SetFMUstate");
    FIND_BOX("fmi2SetFMUstate");
    fmi2Status s = leave(in, inner.SetFMUstate(in->inner, box->inner));
    if (s <= fmi2Warning) in->stepped = 0;
    return s;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER("fmi2FreeFMUstate");
    if (!state || !*state) return fmi2OK; /* FMI: freeing NULL does nothing */
    fmi2FMUstate target = *state;
    for (StateBox **p = &in->states; *p; p = &(*p)->next)
        if ((void *)*p == target) {
            StateBox *box = *p;
            *p = box->next;
            free_box(in, box);
            *state = NULL;
            return fmi2OK;
        }
    say(in, fmi2Error, "fmi2FreeFMUstate: %p is not a live FMU state of this instance (freed twice?)", target);
    return fmi2Error;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize");
    FIND_BOX("fmi2SerializedFMUstateSize");
    if (!size) { say(in, fmi2Error, "fmi2SerializedFMUstateSize: NULL size pointer"); return fmi2Error; }
    return leave(in, inner.SerializedFMUstateSize(in->inner, box->inner, size));
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    ENTER("fmi2SerializeFMUstate");
    FIND_BOX("fmi2SerializeFMUstate");
    size_t need = 0;
    fmi2Status s = leave(in, inner.SerializedFMUstateSize(in->inner, box->inner, &need));
    if (s > fmi2Warning) return s;
    if (!bytes || size != need) { /* pythonfmu would copy `size` bytes out of a `need`-byte buffer */
        say(in, fmi2Error, "fmi2SerializeFMUstate: a buffer of %zu bytes%s; this state needs exactly %zu "
            "(fmi2SerializedFMUstateSize)", size, bytes ? "" : " (NULL)", need);
        return fmi2Error;
    }
    return leave(in, inner.SerializeFMUstate(in->inner, box->inner, bytes, size));
}

static uint32_t crc32_of(const unsigned char *p, size_t n) { /* zlib's CRC-32, bitwise */
    uint32_t crc = 0xffffffffu;
    while (n--) {
        crc ^= *p++;
        for (int k = 0; k < 8; k++) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

static uint32_t le32(const unsigned char *p) { return p[0] | p[1] << 8 | p[2] << 16 | (uint32_t)p[3] << 24; }

/* The envelope of fmu_src/fmu_state.py's format: magic, version, model, GUID, length, CRC-32. The
 * payload is checked by the slave when the state is set. NULL if acceptable, else why not. */
static const char *check_envelope(const unsigned char *b, size_t n, char *why, size_t why_size) {
    size_t magic = sizeof STATE_MAGIC; /* with its NUL */
    if (n < magic + 2 || memcmp(b, STATE_MAGIC, magic) != 0) return "they are not a rockiso FMU state (no RKSTATE header)";
    unsigned version = b[magic] | b[magic + 1] << 8;
    if (version != STATE_VERSION) {
        snprintf(why, why_size, "they are a rockiso state of format version %u; this FMU reads version %d", version, STATE_VERSION);
        return why;
    }
    size_t at = magic + 2;
    const unsigned char *model = NULL, *guid = NULL;
    size_t model_len = 0, guid_len = 0;
    for (int field = 0; field < 2; field++) {
        if (at >= n || at + 1 + b[at] > n) return "they are truncated (in the header)";
        if (field == 0) { model_len = b[at]; model = b + at + 1; }
        else { guid_len = b[at]; guid = b + at + 1; }
        at += 1 + b[at];
    }
    if (model_len != strlen(MODEL) || memcmp(model, MODEL, model_len) != 0) {
        snprintf(why, why_size, "they are a state of FMU %.*s, not of %s", (int)model_len, (const char *)model, MODEL);
        return why;
    }
    if (guid_len != strlen(ROCKISO_GUID) || memcmp(guid, ROCKISO_GUID, guid_len) != 0) {
        snprintf(why, why_size, "they are a state of another build of %s (GUID %.*s; this one is %s)", MODEL,
                 (int)guid_len, (const char *)guid, ROCKISO_GUID);
        return why;
    }
    if (at + 4 > n) return "they are truncated (in the header)";
    size_t payload = le32(b + at);
    if (payload > n || n - at - 4 - 4 != payload) {
        snprintf(why, why_size, "they are %zu bytes, the header announces %zu", n, at + 4 + payload + 4);
        return why;
    }
    if (crc32_of(b, n - 4) != le32(b + n - 4)) return "their CRC-32 does not match: they were altered or damaged";
    return NULL;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *state) {
    ENTER("fmi2DeSerializeFMUstate");
    if (!state || (!serializedState && size > 0)) {
        say(in, fmi2Error, "fmi2DeSerializeFMUstate: NULL %s", state ? "bytes" : "state pointer");
        return fmi2Error;
    }
    char why[512];
    const char *bad = check_envelope((const unsigned char *)serializedState, size, why, sizeof why);
    if (bad) {
        say(in, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes refused: %s", size, bad);
        return fmi2Error;
    }
    fmi2FMUstate got = NULL;
    fmi2Status s = leave(in, inner.DeSerializeFMUstate(in->inner, serializedState, size, &got));
    if (s > fmi2Warning || !got) return s > fmi2Warning ? s : fmi2Error;
    StateBox *box = calloc(1, sizeof *box);
    if (!box) { inner.FreeFMUstate(in->inner, &got); return fmi2Error; }
    box->magic = STATE_BOX_MAGIC;
    box->inner = got;
    box->next = in->states;
    in->states = box;
    *state = box;
    return s;
}
