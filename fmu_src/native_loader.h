/* rockiso's native loading layer: what its parts share. The layer is binaries/linux64/<model>.so of
 * every rockiso FMU on Linux (binaries/x86_64-linux/<model>.so of an FMI 3.0 build);
 * rockiso.native_loader compiles these parts into it:
 *
 *   native_fmi2.c       the FMI 2.0 entry points: pythonfmu's binary and the forwarding to it (the
 *                       only FMI-version-specific part) -- or, in an FMI 3.0 build, instead:
 *   native_fmi3.c       the FMI 3.0 entry points: pythonfmu3's binary and the forwarding to it
 *   native_instances.c  the registry of live instances and their FMU states, logging, statuses
 *   native_python.c     finding a Python (every program it runs is bounded in time) and starting it
 *   native_text.c       growing text buffers, file URIs, paths, the path for a "%20" folder
 *   native_state.c      the envelope of rockiso's FMU state bytes
 *   native_inner.h      the table of pythonfmu's functions and their loading, included by both
 *   native_fast.c       the thin path: a step's Real inputs, fmi2DoStep and Real outputs served
 *                       here, without Python, while the slave allows it (its FastBlock)
 *   native_forward.c    what the two versions' forwarding shares: the handshake with the base
 *                       slave, loading pythonfmu's binary, starting Python for an instance, and
 *                       the FMU-state calls (on a StateCalls table of each version's functions)
 *
 * What the layer does, and why, is in native_fmi2.c's head comment. Compiled with
 * -DROCKISO_MODEL_IDENTIFIER and -DROCKISO_GUID; everything but the fmi2 functions and
 * rockiso_loader_abi is hidden (-fvisibility=hidden).
 */
#ifndef ROCKISO_NATIVE_LOADER_H
#define ROCKISO_NATIVE_LOADER_H

#define _GNU_SOURCE
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include "fmi2Functions.h"

#if !defined(ROCKISO_MODEL_IDENTIFIER) || !defined(ROCKISO_GUID)
#error "compile with -DROCKISO_MODEL_IDENTIFIER=\"Name\" -DROCKISO_GUID=\"{...}\""
#endif

#define EXPORT __attribute__((visibility("default")))
#define PRINTF(f, a) __attribute__((format(printf, f, a)))
#define MODEL ROCKISO_MODEL_IDENTIFIER
#define MAX_NVR (1u << 20) /* more value references in one call is a host bug, not a model */
/* The FMU's binaries folder: linux64 (FMI 2.0), x86_64-linux (FMI 3.0; -DROCKISO_PLATFORM_DIR) */
#ifndef ROCKISO_PLATFORM_DIR
#define ROCKISO_PLATFORM_DIR "linux64"
#endif
/* The tool whose "deploy -f <model>.fmu" installs the FMU's requirements: pythonfmu (FMI 2.0),
 * pythonfmu3 (FMI 3.0; -DROCKISO_DEPLOY_TOOL) */
#ifndef ROCKISO_DEPLOY_TOOL
#define ROCKISO_DEPLOY_TOOL "pythonfmu"
#endif

/* Python versions: the FMUs' Python code runs from PY_MIN_MINOR on (tests/test_loader_advice.py runs
 * all three on 3.8; docs/fmus-in-other-tools.md says the same); the start-up (PyStatus and the
 * PyConfig calls of native_python.c) is verified up to PY_MAX_MINOR. Others are refused with a
 * message that names the versions known. An FMI 3.0 build is compiled with -DPY_MIN_MINOR=9:
 * pythonfmu3 0.3.4 does not import on 3.8 (a list[float] annotation, tests/test_fmi3.py). */
#ifndef PY_MIN_MINOR
#define PY_MIN_MINOR 8
#endif
#define PY_MAX_MINOR 13

/* Every program the loader runs (the probe of a candidate Python) ends within this many seconds,
 * EOF or not, or is killed with its process group. ROCKISO_LOADER_TIMEOUT (whole seconds, 1 to
 * this) shortens it: for tests. */
#define CHILD_LIMIT_S 30

/* ---------------------------------------------------------------- native_text.c: text, paths */
typedef struct {
    char *text; /* NUL-terminated, or NULL before the first append */
    size_t len, cap;
    int lost; /* an allocation failed: text ends in "..." */
} Buffer;

void append(Buffer *b, const char *fmt, ...) PRINTF(2, 3);
const char *text_of(const Buffer *b); /* "" for an empty buffer */
void buffer_free(Buffer *b);
char *format_text(const char *fmt, va_list ap); /* malloc'd, or NULL */
int uri_to_path(const char *uri, char *out, size_t size, const char **why, int decode);
void dirname_of(const char *path, char *out, size_t size);
int is_dir(const char *path);
int is_file(const char *path);
int own_resources(const char *resources, char *why, size_t why_size); /* resources/rockiso_guid.txt */
void self_dir(char *out, size_t size);
/* The path to hand pythonfmu for `resources` (see native_text.c); *root_fd is the descriptor it
 * goes through (-1 if none was needed), held by the instance and closed with it. */
int pythonfmu_path(const char *resources, char *out, size_t size, int *root_fd, Buffer *err);

/* -------------------------------------------------- native_python.c: finding and starting Python */
int ensure_python(const char *self_dir, Buffer *err); /* under global_lock */
pthread_mutex_t *start_lock(const char *self_dir, const char *resources);

/* ------------------------------------------------------------- native_state.c: state envelope */
#define STATE_MAGIC "RKSTATE" /* 7 characters and a NUL: fmu_src/fmu_state.py, MAGIC */
#define STATE_VERSION 1
const char *check_envelope(const unsigned char *b, size_t n, char *why, size_t why_size);

/* ---------------------------------------------------- native_instances.c: registry and logging */
#define INSTANCE_MAGIC 0x524b4953u  /* "RKIS" */
#define STATE_BOX_MAGIC 0x524b5354u /* "RKST" */

typedef struct StateBox {
    uint32_t magic;
    fmi2FMUstate inner;
    struct StateBox *next;
} StateBox;

/* ---------------------------------------------------------------- native_fast.c: the thin path */
/* What the base slave hands this layer (fmu_src/thin_path.py mirrors it; Python owns its memory):
 * its Real variables by value reference and how a step may be taken without it. */
#define FAST_MAGIC 0x524b4650u /* "RKFP" */
#define FAST_VERSION 1
#define FAST_INPUT 2 /* kinds[vr]: a Real input (set and read here) */
#define FAST_READ 1  /* kinds[vr]: another Real variable (read here); 0: not served here */
typedef struct FastBlock {
    uint32_t magic, version;
    int32_t active; /* the slave allows the thin path now (stepComplete) */
    uint32_t n;     /* value references 0 .. n-1 are described */
    double *values; /* [n] the Real variables' values (the slave's own storage of them) */
    const double *limits; /* [n] the largest magnitude of an input at a step, of an output after it */
    const uint8_t *kinds; /* [n] FAST_INPUT, FAST_READ or 0 */
    const uint32_t *inputs; /* the Real inputs' value references */
    uint32_t n_inputs, reserved;
    double next_time;      /* where the next step must start (the slave's own, shared) */
    double time_tolerance; /* relative to max(1 s, |next_time|): the same point */
    /* the slave's compiled step, or NULL: 1 and the outputs written into values, or 0 and nothing
     * changed (then the call is forwarded) */
    int (*step)(void *kernel, double *values, const double *limits, double t, double h);
    void *kernel;
    uint64_t steps;     /* steps taken here */
    uint64_t forwarded; /* steps the compiled step left to Python */
} FastBlock;

typedef struct Instance {
    uint32_t magic;
    struct Instance *next; /* registry of live instances */
    fmi2Component inner;
    char *name;
    int root_fd;                 /* pythonfmu_path's descriptor of the FMU's folder, or -1 */
    fmi2CallbackFunctions host;  /* the host's callbacks (copied: the host's struct may go away) */
    fmi2CallbackFunctions relay; /* what pythonfmu gets: our logger, environment = this */
    int has_host_logger;
    /* FMI 3.0: the host's fmi3LogMessageCallback and its environment (the message is text, not a
     * format, and names no instance); NULL in an FMI 2.0 instance, whose host.logger is used */
    void (*log3)(void *env, int status, const char *category, const char *message);
    void *env3;
    int debug_logging;
    char **categories;
    size_t n_categories;
    fmi2Status worst; /* worst status logged during the current call */
    int lost;         /* pythonfmu returned fmi2Fatal: its Python objects are released */
    int stepped;      /* a doStep succeeded: last_time is meaningful */
    double last_time; /* end of the last successful step (fmi2LastSuccessfulTime) */
    StateBox *states;
    void *spare; /* FMI 2.0: the reusable part of pythonfmu's instance (native_fmi2.c), or NULL */
    FastBlock *fast; /* the slave's thin path (native_fast.c), or NULL */
} Instance;

extern pthread_mutex_t global_lock; /* this copy's statics */
extern int live_instances;          /* guarded by global_lock */

Instance *new_instance(fmi2String name, const fmi2CallbackFunctions *functions, fmi2Boolean logging_on);
void register_instance(Instance *in);
Instance *take_instance(fmi2Component c); /* find and unlink, in one locked step */
void free_shell(Instance *in);           /* what new_instance made, and root_fd */
Instance *enter(fmi2Component c, const char *call, fmi2Status *refusal);
fmi2Status leave(Instance *in, fmi2Status status);
void say(Instance *in, fmi2Status status, const char *fmt, ...) PRINTF(3, 4);
void relay_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                  fmi2String category, fmi2String message, ...);
/* fmi2SetDebugLogging and fmi3SetDebugLogging (named ``call`` in messages): the categories kept
 * (an unknown one is ignored with a warning), ``logging_on`` as the caller's FMI version reads it */
fmi2Status set_debug_logging(Instance *in, const char *call, int logging_on, size_t n_categories,
                             const char *const categories[]);
StateBox *find_box(Instance *in, fmi2FMUstate state);
fmi2FMUstate add_box(Instance *in, fmi2FMUstate inner_state); /* NULL: out of memory */
StateBox *unlink_box(Instance *in, fmi2FMUstate state);

/* the thin path (native_fast.c): 1 when served, 0 to forward the call */
void forwarding(Instance *in); /* the instance a call is forwarded for (NULL: none) */
int fast_get(Instance *in, const fmi2ValueReference vr[], size_t nvr, double value[]);
int fast_set(Instance *in, const fmi2ValueReference vr[], size_t nvr, const double value[]);
int fast_step(Instance *in, double t, double h);

/* --------------------------------------- native_forward.c: what both FMI versions' forwarding shares */
extern int kept_instances; /* pythonfmu instances kept past their FreeInstance (guarded by global_lock) */
/* dlopen <model>.pythonfmu.so (beside this library, else in the FMU's binaries folder next to
 * `resources`), or the library opened before; NULL with the reason in err. The caller resolves
 * its functions and hands the library to adopt_pythonfmu with the first one missing (or NULL). */
void *open_pythonfmu(const char *self_dir, const char *resources, Buffer *err);
int adopt_pythonfmu(void *lib, const char *missing, Buffer *err);
/* For a new instance: its resources checked to be this FMU's own, Python started and pythonfmu's
 * binary loaded (``load``), and the path to hand pythonfmu written into `given`; -1 after saying
 * why (``call`` names the instantiation call in the message). */
int prepare_instance(Instance *in, const char *call, const char *resources, int (*load)(const char *, const char *, Buffer *),
                 char *given, size_t given_size);

/* One FMI version's FMU-state functions of pythonfmu's binary, and their names for messages. */
typedef struct {
    const char *get_call, *set_call, *free_call, *size_call, *serialize_call, *deserialize_call;
    const char *word; /* "FMUstate" (FMI 2.0) or "FMUState" (FMI 3.0) */
    fmi2Status (*get)(void *inner, void **state);
    fmi2Status (*set)(void *inner, void *state);
    fmi2Status (*free)(void *inner, void **state);
    fmi2Status (*size)(void *inner, void *state, size_t *size);
    fmi2Status (*serialize)(void *inner, void *state, void *bytes, size_t size);
    fmi2Status (*deserialize)(void *inner, const void *bytes, size_t size, void **state);
} StateCalls;

void free_states(Instance *in, const StateCalls *calls); /* every state the host did not free */
fmi2Status state_get(Instance *in, const StateCalls *calls, void **state);
fmi2Status state_set(Instance *in, const StateCalls *calls, void *state);
fmi2Status state_free(Instance *in, const StateCalls *calls, void **state);
fmi2Status state_size(Instance *in, const StateCalls *calls, void *state, size_t *size);
fmi2Status state_serialize(Instance *in, const StateCalls *calls, void *state, void *bytes, size_t size);
fmi2Status state_deserialize(Instance *in, const StateCalls *calls, const void *bytes, size_t size, void **state);

#define ENTER(call)                                                                               \
    fmi2Status refusal_;                                                                          \
    Instance *in = enter(c, call, &refusal_);                                                     \
    if (!in) return refusal_

#define CHECK_ARRAYS(call, nvr, vr, value)                                                        \
    do {                                                                                          \
        if ((nvr) > 0 && (!(vr) || !(value))) {                                                   \
            say(in, fmi2Error, "%s: NULL value reference or value array with nvr = %zu", call,    \
                (size_t)(nvr));                                                                   \
            return fmi2Error;                                                                     \
        }                                                                                         \
        if ((nvr) > MAX_NVR) {                                                                    \
            say(in, fmi2Error, "%s: nvr = %zu value references in one call; at most %u", call,    \
                (size_t)(nvr), MAX_NVR);                                                          \
            return fmi2Error;                                                                     \
        }                                                                                         \
    } while (0)

#endif
