/* rockiso's native loading layer, FMI 2.0: the fmi2 entry points of binaries/linux64/<model>.so of
 * every rockiso FMU on Linux (the other parts: native_loader.h).
 *
 * pythonfmu 0.7.0's binary is not linked to libpython (its 45 Py* symbols stay undefined), so a
 * native host that dlopens it with RTLD_LOCAL fails, and it mishandles several FMI inputs. This
 * library is what the host loads instead; it carries pythonfmu's binary beside it
 * (<model>.pythonfmu.so) and forwards every fmi2 function to it, after:
 *
 * 1. Python (native_python.c). If the process already runs Python (a Python host such as fmpy or
 *    libcosimpy: Py_IsInitialized is in the global scope and true), nothing about the interpreter
 *    changes. Otherwise it picks a Python (ROCKISO_PYTHON, else the interpreter recorded at build
 *    time in <model>.python beside this file, which must be an absolute path, else the first
 *    python3 on PATH; each must be Python 3.PY_MIN_MINOR to 3.PY_MAX_MINOR and import numpy and
 *    scipy, checked by running it once, within CHILD_LIMIT_S seconds), dlopens that Python's
 *    libpython with RTLD_GLOBAL and initializes it with that interpreter as program name, so that
 *    its own prefix and a venv's site-packages are used (the host's signal handlers are put back
 *    afterwards). Only then is pythonfmu's binary loaded. When no Python is usable,
 *    fmi2Instantiate logs what was tried and how to fix it and returns NULL.
 * 2. The resource location (native_text.c): any RFC 3986 file URI (file:///p, file://localhost/p,
 *    file:/p) is percent-decoded into the plain path pythonfmu expects (it decodes only %20
 *    itself; a path that really holds "%20" is given as /proc/self/fd/<fd>/resources, through a
 *    descriptor the instance holds).
 * 3. Logging (native_instances.c): pythonfmu gets a logger of ours with logging on, so that the
 *    Python side's messages always reach this layer; warnings and errors go to the host's logger
 *    whether or not the host turned debug logging on, the rest as fmi2SetDebugLogging says
 *    (handled here). A '%' in a message reaches the host escaped as "%%" (pythonfmu passes text
 *    as the printf format).
 * 4. Statuses: the Python base slave reports a recoverable rejection by logging it with fmi2Error
 *    and returning normally (pythonfmu itself knows only OK, Discard and Fatal); a call during
 *    which an error was logged returns fmi2Error. After fmi2Fatal the instance is refused.
 * 5. Calls pythonfmu would crash on: NULL or foreign instance and state pointers, NULL arrays, a
 *    serialization buffer of the wrong size, state bytes that are not a state of this FMU (header
 *    checked in native_state.c, payload in fmu_src/fmu_state.py), a wrong fmuType or GUID, and
 *    resources that are not this FMU's own (resources/rockiso_guid.txt names another model or GUID).
 * 6. Memory: fmi2FreeInstance keeps pythonfmu's instance as a spare (up to MAX_SPARES,
 *    the oldest freed first) and an fmi2Instantiate with the same name, resources and visible flag
 *    takes it back through pythonfmu's fmi2Reset, which makes a new Python slave: pythonfmu's
 *    re-run of the slave's module, its class search (which leaks three bytes objects each time)
 *    and its sys.path insertion happen once, not at every instantiation ("spares" below).
 *
 * Everything FMI-2.0-specific is in this file: its FMI 3.0 twin is native_fmi3.c beside it
 * (rockiso build --fmi 3), forwarding to pythonfmu3's binary with the same registry, Python and
 * text parts.
 */
#include "native_loader.h"

#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---------------------------------------------------------------------------------- pythonfmu */
#define INNER_FUNCTIONS(X)                                                                        \
    X(Instantiate) X(FreeInstance) X(SetupExperiment) X(EnterInitializationMode)                \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal) X(GetInteger) X(GetBoolean)       \
    X(GetString) X(SetReal) X(SetInteger) X(SetBoolean) X(SetString) X(GetFMUstate)             \
    X(SetFMUstate) X(FreeFMUstate) X(SerializedFMUstateSize) X(SerializeFMUstate)                \
    X(DeSerializeFMUstate) X(DoStep)

#define FMI_TYPE(name) fmi2##name##TYPE
#define FMI_NAME "fmi2"
#include "native_inner.h"
/* pythonfmu's fmi2Instantiate sets up static state of its binary on its first call, unguarded */
static pthread_mutex_t instantiate_lock = PTHREAD_MUTEX_INITIALIZER;

/* pythonfmu's FMU-state functions for native_forward.c */
static fmi2Status get_state(void *c, void **s) { return inner.GetFMUstate(c, s); }
static fmi2Status set_state(void *c, void *s) { return inner.SetFMUstate(c, s); }
static fmi2Status free_state(void *c, void **s) { return inner.FreeFMUstate(c, s); }
static fmi2Status state_bytes(void *c, void *s, size_t *n) { return inner.SerializedFMUstateSize(c, s, n); }
static fmi2Status serialize(void *c, void *s, void *b, size_t n) { return inner.SerializeFMUstate(c, s, b, n); }
static fmi2Status deserialize(void *c, const void *b, size_t n, void **s) { return inner.DeSerializeFMUstate(c, b, n, s); }
static const StateCalls STATES = {"fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
                                  "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate", "FMUstate", get_state, set_state,
                                  free_state, state_bytes, serialize, deserialize};

/* ------------------------------------------------------------ spares: pythonfmu's instances reused */
/* pythonfmu's fmi2Instantiate runs the slave's module again, looks for the class in it and inserts
 * the resources folder into sys.path, and its findClass leaks three bytes objects each time
 * (fmu_src/pythonfmu_compat.py, 15); the module's recompilation is also most of what an
 * instantiation allocates for a moment. fmi2FreeInstance therefore keeps pythonfmu's instance
 * (up to MAX_SPARES of them, the oldest really freed first) and an fmi2Instantiate with the same
 * instance name, resources path and visible flag takes it back with pythonfmu's fmi2Reset, which
 * makes a new Python slave of the class found before: the host gets a fresh instance, pythonfmu
 * builds nothing else. Never an instance that was lost to an fmi2Fatal, nor one reached through a
 * descriptor of the FMU's folder (pythonfmu_path's "%20" case). */
#define MAX_SPARES 2
typedef struct Spare {
    fmi2CallbackFunctions relay; /* what pythonfmu's logger holds: lives as long as its instance */
    fmi2Component inner;
    char *name;
    char given[PATH_MAX];
    fmi2Boolean visible;
    struct Spare *next;
} Spare;
static Spare *spares; /* guarded by global_lock, newest first; kept_instances counts them */

static void free_spare(Spare *sp) {
    inner.FreeInstance(sp->inner);
    free(sp->name);
    free(sp);
}

/* A new spare for the instance `in` is about to make (its relay is the one pythonfmu gets), or NULL. */
static Spare *new_spare(const Instance *in, const char *given, fmi2Boolean visible) {
    Spare *sp = calloc(1, sizeof *sp);
    if (!sp || !(sp->name = strdup(in->name))) {
        free(sp);
        return NULL;
    }
    snprintf(sp->given, sizeof sp->given, "%s", given);
    sp->visible = visible;
    sp->relay = in->relay;
    return sp;
}

/* A spare for (name, given, visible), taken out of the list, or NULL. */
static Spare *take_spare(const char *name, const char *given, fmi2Boolean visible) {
    pthread_mutex_lock(&global_lock);
    Spare *found = NULL;
    for (Spare **p = &spares; *p; p = &(*p)->next)
        if (strcmp((*p)->name, name) == 0 && strcmp((*p)->given, given) == 0 && (*p)->visible == visible) {
            found = *p;
            *p = found->next;
            kept_instances--;
            break;
        }
    pthread_mutex_unlock(&global_lock);
    return found;
}

/* Keep `sp` (its host is gone: no messages reach anyone until it is reused); past MAX_SPARES the
 * oldest is freed. */
static void keep_spare(Spare *sp) {
    sp->relay.componentEnvironment = NULL; /* relay_logger drops messages without an instance */
    Spare *evicted = NULL;
    pthread_mutex_lock(&global_lock);
    sp->next = spares;
    spares = sp;
    if (++kept_instances > MAX_SPARES) {
        Spare **p = &spares;
        while ((*p)->next) p = &(*p)->next;
        evicted = *p;
        *p = NULL;
        kept_instances--;
    }
    pthread_mutex_unlock(&global_lock);
    if (evicted) free_spare(evicted);
}

/* ------------------------------------------------------------------------ FMI: instantiation */
EXPORT const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
EXPORT const char *fmi2GetVersion(void) { return fmi2Version; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    forwarding(NULL); /* no slave attaches its thin path while pythonfmu makes it */
    Instance *in = new_instance(instanceName, functions, loggingOn);
    if (!in) return NULL;
    char resources[PATH_MAX], literal[PATH_MAX], given[PATH_MAX];
    const char *why = NULL;
    if (fmuType != fmi2CoSimulation) {
        say(in, fmi2Error, "fmi2Instantiate: %s is a co-simulation FMU only (fmuType = %d)", MODEL, (int)fmuType);
        goto fail;
    }
    if (!fmuGUID || strcmp(fmuGUID, ROCKISO_GUID) != 0) {
        say(in, fmi2Error, "fmi2Instantiate: GUID %s does not match this %s binary's %s (a modelDescription.xml of another build?)",
            fmuGUID ? fmuGUID : "NULL", MODEL, ROCKISO_GUID);
        goto fail;
    }
    if (!fmuResourceLocation || uri_to_path(fmuResourceLocation, resources, sizeof resources, &why, 1) != 0) {
        say(in, fmi2Error, "fmi2Instantiate: the resource location %s %s", fmuResourceLocation ? fmuResourceLocation : "NULL",
            why ? why : "is missing");
        goto fail;
    }
    /* Some hosts put a plain path after file:// without escaping it (fmu-manipulation-toolbox's
     * container does): a literal "%41" in such a path is not an escape. */
    if (!is_dir(resources) && uri_to_path(fmuResourceLocation, literal, sizeof literal, &why, 0) == 0 && is_dir(literal))
        snprintf(resources, sizeof resources, "%s", literal);
    if (!is_dir(resources)) {
        say(in, fmi2Error, "fmi2Instantiate: the resource location %s is not a folder (decoded: %s)", fmuResourceLocation, resources);
        goto fail;
    }
    if (prepare_instance(in, "fmi2Instantiate", resources, load_inner, given, sizeof given) != 0) goto fail;
    Spare *sp = in->root_fd < 0 ? take_spare(in->name, given, visible) : NULL;
    if (sp) { /* a kept instance of pythonfmu's: a new Python slave in it (see "spares" above) */
        sp->relay = in->relay;
        if (inner.Reset(sp->inner) == fmi2OK) {
            in->inner = sp->inner;
        } else { /* cannot be (it was made with these arguments): free it, instantiate anew */
            sp->relay.componentEnvironment = NULL;
            free_spare(sp);
            sp = NULL;
        }
    }
    if (!sp) {
        sp = in->root_fd < 0 ? new_spare(in, given, visible) : NULL; /* NULL: not reusable, or no memory */
        /* logging on: pythonfmu forwards a message only when it is, and this layer filters */
        pthread_mutex_lock(&instantiate_lock);
        in->inner = inner.Instantiate(in->name, fmuType, fmuGUID, given, sp ? &sp->relay : &in->relay, visible, fmi2True);
        pthread_mutex_unlock(&instantiate_lock);
        if (!in->inner) {
            if (sp) {
                free(sp->name);
                free(sp);
            }
            say(in, fmi2Error, "fmi2Instantiate: pythonfmu could not create the instance (see the messages before)");
            goto fail;
        }
        if (sp) sp->inner = in->inner;
    }
    in->spare = sp;
    register_instance(in);
    return in;
fail:
    free_shell(in);
    return NULL;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    forwarding(NULL);
    Instance *in = take_instance(c); /* of two calls at once, one gets it */
    if (!in) {
        if (c) fprintf(stderr, "fmi2FreeInstance (%s): %p is not a live instance of this FMU\n", MODEL, c);
        return;
    }
    free_states(in, &STATES);
    Spare *sp = in->spare;
    if (sp && !in->lost) {
        keep_spare(sp); /* see "spares" above */
    } else {
        inner.FreeInstance(in->inner); /* after a Fatal too: fmu_src keeps pythonfmu's objects alive */
        if (sp) {
            free(sp->name);
            free(sp);
        }
    }
    free_shell(in); /* and its descriptor of the FMU's folder, if it has one */
}

/* -------------------------------------------------------------------------- FMI: the rest */
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging");
    return set_debug_logging(in, "fmi2SetDebugLogging", loggingOn == fmi2True, nCategories, categories);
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
    in->fast = NULL; /* pythonfmu's fmi2Reset makes a new slave: the block goes with the old one */
    return leave(in, inner.Reset(in->inner));
}

#define GETSET(name, type)                                                                        \
    EXPORT fmi2Status fmi2##name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, type value[]) { \
        ENTER("fmi2" #name);                                                                      \
        CHECK_ARRAYS("fmi2" #name, nvr, vr, value);                                                \
        if (nvr == 0) return fmi2OK;                                                              \
        return leave(in, inner.name(in->inner, vr, nvr, value));                                  \
    }
/* fmi2GetReal and fmi2SetReal: the thin path first (native_fast.c) */
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    ENTER("fmi2GetReal");
    CHECK_ARRAYS("fmi2GetReal", nvr, vr, value);
    if (nvr == 0 || fast_get(in, vr, nvr, value)) return fmi2OK;
    return leave(in, inner.GetReal(in->inner, vr, nvr, value));
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    ENTER("fmi2SetReal");
    CHECK_ARRAYS("fmi2SetReal", nvr, vr, value);
    if (nvr == 0 || fast_set(in, vr, nvr, value)) return fmi2OK;
    return leave(in, inner.SetReal(in->inner, vr, nvr, value));
}

GETSET(GetInteger, fmi2Integer)
GETSET(GetBoolean, fmi2Boolean)
GETSET(GetString, fmi2String)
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
    if (fast_step(in, currentCommunicationPoint, communicationStepSize)) return fmi2OK;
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
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER("fmi2GetFMUstate");
    return state_get(in, &STATES, state);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    ENTER("fmi2SetFMUstate");
    return state_set(in, &STATES, state);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER("fmi2FreeFMUstate");
    return state_free(in, &STATES, state);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize");
    return state_size(in, &STATES, state, size);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    ENTER("fmi2SerializeFMUstate");
    return state_serialize(in, &STATES, state, bytes, size);
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                          fmi2FMUstate *state) {
    ENTER("fmi2DeSerializeFMUstate");
    return state_deserialize(in, &STATES, serializedState, size, state);
}
