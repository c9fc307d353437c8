/* rockiso's native loading layer, FMI 3.0: the fmi3 entry points of binaries/x86_64-linux/<model>.so
 * of every FMI 3.0 build of a rockiso FMU on Linux (rockiso build --fmi 3). The twin of native_fmi2.c,
 * with the same registry, Python and text parts (native_loader.h); what it does and why is said
 * there, point by point. Here only what differs:
 *
 * - pythonfmu3 0.3.4's binary is carried beside this library as <model>.pythonfmu.so; like
 *   pythonfmu's it is not linked to libpython (39 undefined Py* symbols), turns every Python
 *   exception into fmi3Fatal (after which its instance is released), decodes only "%20" of the path
 *   it is given, and logs only when the importer turned logging on.
 * - Statuses: the base slave, seeing this library (rockiso_loader_abi), logs a rejection with
 *   fmi3Error and returns normally; a call during which an error was logged returns fmi3Error and
 *   the instance stays usable (FMI 3.0, 2.2.3).
 * - The resource path is a plain path in FMI 3.0 (no URI), ending in a separator: checked to be a
 *   folder holding this FMU's resources, then handed over as native_text.c's pythonfmu_path says.
 * - pythonfmu3's fmi3EnterInitializationMode drops its startTime: this library hands it to the slave
 *   first, as a write of the independent variable time (value reference 0), which the slave accepts
 *   only from here, before initialization (fmu_src/base.py, _set_time). A host's own write of time is
 *   refused (FMI 3.0: the independent variable is never set).
 * - fmi3DoStep's out-arguments are always written (pythonfmu3 leaves eventHandlingNeeded and
 *   earlyReturn unset): no event handling, no early return, lastSuccessfulTime the step's end (its
 *   start when the step was not accepted).
 * - The FMU is co-simulation only, without clocks, events or derivatives: those functions, and
 *   calls on variable types it has none of, are refused with fmi3Error and a message.
 */
#include "native_loader.h"

#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

/* native_loader.h's ENTER and CHECK_ARRAYS, returning FMI 3.0's status type (same values) */
#undef ENTER
#define ENTER(call)                                                                               \
    fmi2Status refusal_;                                                                          \
    Instance *in = enter(c, call, &refusal_);                                                     \
    if (!in) return (fmi3Status)refusal_
#undef CHECK_ARRAYS
#define CHECK_ARRAYS(call, nvr, vr, value)                                                        \
    do {                                                                                          \
        if ((nvr) > 0 && (!(vr) || !(value))) {                                                   \
            say(in, fmi2Error, "%s: NULL value reference or value array with nValueReferences = %zu", \
                call, (size_t)(nvr));                                                             \
            return fmi3Error;                                                                     \
        }                                                                                         \
        if ((nvr) > MAX_NVR) {                                                                    \
            say(in, fmi2Error, "%s: %zu value references in one call; at most %u", call,          \
                (size_t)(nvr), MAX_NVR);                                                          \
            return fmi3Error;                                                                     \
        }                                                                                         \
    } while (0)

#define TIME_VR 0u /* the independent variable time: value reference 0 (fmu_src/base.py) */

/* ---------------------------------------------------------------------------------- pythonfmu3 */
#define INNER_FUNCTIONS(X)                                                                        \
    X(InstantiateCoSimulation) X(FreeInstance) X(EnterInitializationMode)                        \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetFloat64) X(GetInt32) X(GetInt64)        \
    X(GetUInt64) X(GetBoolean) X(GetString) X(SetFloat64) X(SetInt32) X(SetInt64) X(SetUInt64)  \
    X(SetBoolean) X(SetString) X(GetFMUState) X(SetFMUState) X(FreeFMUState)                     \
    X(SerializedFMUStateSize) X(SerializeFMUState) X(DeserializeFMUState) X(DoStep)

#define FMI_TYPE(name) fmi3##name##TYPE
#define FMI_NAME "fmi3"
#include "native_inner.h"
static pthread_mutex_t instantiate_lock = PTHREAD_MUTEX_INITIALIZER;

/* pythonfmu3's FMU-state functions for native_forward.c */
static fmi2Status get_state(void *c, void **s) { return (fmi2Status)inner.GetFMUState(c, s); }
static fmi2Status set_state(void *c, void *s) { return (fmi2Status)inner.SetFMUState(c, s); }
static fmi2Status free_state(void *c, void **s) { return (fmi2Status)inner.FreeFMUState(c, s); }
static fmi2Status state_bytes(void *c, void *s, size_t *n) { return (fmi2Status)inner.SerializedFMUStateSize(c, s, n); }
static fmi2Status serialize(void *c, void *s, void *b, size_t n) { return (fmi2Status)inner.SerializeFMUState(c, s, b, n); }
static fmi2Status deserialize(void *c, const void *b, size_t n, void **s) {
    return (fmi2Status)inner.DeserializeFMUState(c, b, n, s);
}
static const StateCalls STATES = {"fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState", "fmi3SerializedFMUStateSize",
                                  "fmi3SerializeFMUState", "fmi3DeserializeFMUState", "FMUState", get_state, set_state,
                                  free_state, state_bytes, serialize, deserialize};

/* pythonfmu3's messages to the instance that made the call (its environment is ours) */
static void relay3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    relay_logger((fmi2ComponentEnvironment)env, NULL, (fmi2Status)status, category, message);
}

/* ------------------------------------------------------------------------ FMI: instantiation */
EXPORT const char *fmi3GetVersion(void) { return fmi3Version; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                                fmi3String resourcePath, fmi3Boolean visible,
                                                fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                                fmi3Boolean earlyReturnAllowed,
                                                const fmi3ValueReference requiredIntermediateVariables[],
                                                size_t nRequiredIntermediateVariables,
                                                fmi3InstanceEnvironment instanceEnvironment,
                                                fmi3LogMessageCallback logMessage,
                                                fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)intermediateUpdate;
    forwarding(NULL); /* no slave attaches its thin path while pythonfmu3 makes it */
    Instance *in = new_instance(instanceName, NULL, loggingOn ? fmi2True : fmi2False);
    if (!in) return NULL;
    in->log3 = (void (*)(void *, int, const char *, const char *))logMessage;
    in->env3 = instanceEnvironment;
    in->has_host_logger = logMessage != NULL;
    char resources[PATH_MAX], given[PATH_MAX];
    if (!instantiationToken || strcmp(instantiationToken, ROCKISO_GUID) != 0) {
        say(in, fmi2Error, "fmi3InstantiateCoSimulation: instantiationToken %s does not match this %s binary's %s "
            "(a modelDescription.xml of another build?)", instantiationToken ? instantiationToken : "NULL", MODEL, ROCKISO_GUID);
        goto fail;
    }
    if (eventModeUsed) {
        say(in, fmi2Error, "fmi3InstantiateCoSimulation: eventModeUsed = true, but %s has no events or clocks "
            "(instantiate it with eventModeUsed = false)", MODEL);
        goto fail;
    }
    if (!resourcePath || !*resourcePath || snprintf(resources, sizeof resources, "%s", resourcePath) >= (int)sizeof resources) {
        say(in, fmi2Error, "fmi3InstantiateCoSimulation: the resource path %s", resourcePath ? "is too long" : "is NULL");
        goto fail;
    }
    size_t n = strlen(resources);
    while (n > 1 && resources[n - 1] == '/') resources[--n] = 0; /* FMI 3.0: it ends in a separator */
    if (!is_dir(resources)) {
        say(in, fmi2Error, "fmi3InstantiateCoSimulation: the resource path %s is not a folder (FMI 3.0 gives a plain "
            "path, not a URI)", resourcePath);
        goto fail;
    }
    if (prepare_instance(in, "fmi3InstantiateCoSimulation", resources, load_inner, given, sizeof given) != 0) goto fail;
    pthread_mutex_lock(&instantiate_lock);
    in->inner = inner.InstantiateCoSimulation(in->name, instantiationToken, given, visible, fmi3True, fmi3False,
                                              fmi3False, NULL, 0, (fmi3InstanceEnvironment)in, relay3, NULL);
    pthread_mutex_unlock(&instantiate_lock);
    if (!in->inner) {
        say(in, fmi2Error, "fmi3InstantiateCoSimulation: pythonfmu3 could not create the instance (see the messages before)");
        goto fail;
    }
    register_instance(in);
    return in;
fail:
    free_shell(in);
    return NULL;
}

static void refuse_kind(fmi3InstanceEnvironment env, fmi3LogMessageCallback log, const char *call) {
    char text[256];
    snprintf(text, sizeof text, "%s: %s is a co-simulation FMU only (fmi3InstantiateCoSimulation)", call, MODEL);
    if (log) log(env, fmi3Error, "logStatusError", text);
    else fprintf(stderr, "%s\n", text);
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                 fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                 fmi3InstanceEnvironment instanceEnvironment,
                                                 fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    refuse_kind(instanceEnvironment, logMessage, "fmi3InstantiateModelExchange");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                                      fmi3LockPreemptionCallback lockPreemption,
                                                      fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    refuse_kind(instanceEnvironment, logMessage, "fmi3InstantiateScheduledExecution");
    return NULL;
}

EXPORT void fmi3FreeInstance(fmi3Instance c) {
    forwarding(NULL);
    Instance *in = take_instance(c);
    if (!in) {
        if (c) fprintf(stderr, "fmi3FreeInstance (%s): %p is not a live instance of this FMU\n", MODEL, c);
        return;
    }
    free_states(in, &STATES);
    inner.FreeInstance(in->inner);
    free_shell(in);
}

/* -------------------------------------------------------------------------- FMI: the rest */
EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                                      const fmi3String categories[]) {
    ENTER("fmi3SetDebugLogging");
    return (fmi3Status)set_debug_logging(in, "fmi3SetDebugLogging", loggingOn ? 1 : 0, nCategories, categories);
}

#define LEAVE(call) return (fmi3Status)leave(in, (fmi2Status)(call))

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                              fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER("fmi3EnterInitializationMode");
    /* the start time, which pythonfmu3 would drop: the slave checks it (finite, |t| bounded) */
    const fmi3ValueReference time_vr = TIME_VR;
    fmi3Status s = (fmi3Status)leave(in, (fmi2Status)inner.SetFloat64(in->inner, &time_vr, 1, &startTime, 1));
    if (s > fmi3Warning) return s;
    LEAVE(inner.EnterInitializationMode(in->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

#define SIMPLE(name)                                                                              \
    EXPORT fmi3Status fmi3##name(fmi3Instance c) {                                                \
        ENTER("fmi3" #name);                                                                      \
        LEAVE(inner.name(in->inner));                                                             \
    }
SIMPLE(ExitInitializationMode)
SIMPLE(Terminate)

EXPORT fmi3Status fmi3Reset(fmi3Instance c) {
    ENTER("fmi3Reset");
    in->stepped = 0;
    in->last_time = NAN;
    in->fast = NULL; /* pythonfmu3's fmi3Reset makes a new slave: the block goes with the old one */
    LEAVE(inner.Reset(in->inner));
}

/* FMI 3.0 scalars: nValues must equal nValueReferences (the FMUs have no arrays) */
#define CHECK_VALUES(call, nvr, nvalues)                                                          \
    if ((nvalues) != (nvr)) {                                                                     \
        say(in, fmi2Error, "%s: nValues = %zu for %zu value references; %s has scalar variables "  \
            "only, so they must be equal", call, (size_t)(nvalues), (size_t)(nvr), MODEL);         \
        return fmi3Error;                                                                         \
    }

#define GET(name, type)                                                                           \
    EXPORT fmi3Status fmi3##name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, type value[], \
                                 size_t nValues) {                                                \
        ENTER("fmi3" #name);                                                                      \
        CHECK_ARRAYS("fmi3" #name, nvr, vr, value);                                                \
        CHECK_VALUES("fmi3" #name, nvr, nValues);                                                  \
        if (nvr == 0) return fmi3OK;                                                              \
        LEAVE(inner.name(in->inner, vr, nvr, value, nValues));                                    \
    }
EXPORT fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 value[],
                                 size_t nValues) {
    ENTER("fmi3GetFloat64");
    CHECK_ARRAYS("fmi3GetFloat64", nvr, vr, value);
    CHECK_VALUES("fmi3GetFloat64", nvr, nValues);
    if (nvr == 0 || fast_get(in, vr, nvr, value)) return fmi3OK; /* the thin path (native_fast.c) */
    LEAVE(inner.GetFloat64(in->inner, vr, nvr, value, nValues));
}
GET(GetInt32, fmi3Int32)
GET(GetInt64, fmi3Int64)
GET(GetUInt64, fmi3UInt64)
GET(GetBoolean, fmi3Boolean)
GET(GetString, fmi3String)

/* A host never sets the independent variable (FMI 3.0); its writes go through here. */
#define REFUSE_TIME(call, nvr, vr)                                                                \
    for (size_t i = 0; i < (nvr); i++)                                                            \
        if (vr[i] == TIME_VR) {                                                                   \
            say(in, fmi2Error, "%s: time (value reference %u) is the independent variable: it cannot be set", \
                call, TIME_VR);                                                                   \
            return fmi3Error;                                                                     \
        }

#define SET(name, type)                                                                           \
    EXPORT fmi3Status fmi3##name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const type value[], \
                                 size_t nValues) {                                                \
        ENTER("fmi3" #name);                                                                      \
        CHECK_ARRAYS("fmi3" #name, nvr, vr, value);                                                \
        CHECK_VALUES("fmi3" #name, nvr, nValues);                                                  \
        REFUSE_TIME("fmi3" #name, nvr, vr);                                                       \
        if (nvr == 0) return fmi3OK;                                                              \
        LEAVE(inner.name(in->inner, vr, nvr, value, nValues));                                    \
    }
EXPORT fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 value[],
                                 size_t nValues) {
    ENTER("fmi3SetFloat64");
    CHECK_ARRAYS("fmi3SetFloat64", nvr, vr, value);
    CHECK_VALUES("fmi3SetFloat64", nvr, nValues);
    REFUSE_TIME("fmi3SetFloat64", nvr, vr);
    if (nvr == 0 || fast_set(in, vr, nvr, value)) return fmi3OK; /* the thin path (native_fast.c) */
    LEAVE(inner.SetFloat64(in->inner, vr, nvr, value, nValues));
}
SET(SetInt32, fmi3Int32)
SET(SetInt64, fmi3Int64)
SET(SetUInt64, fmi3UInt64)
SET(SetBoolean, fmi3Boolean)

EXPORT fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String value[],
                                size_t nValues) {
    ENTER("fmi3SetString");
    CHECK_ARRAYS("fmi3SetString", nvr, vr, value);
    CHECK_VALUES("fmi3SetString", nvr, nValues);
    REFUSE_TIME("fmi3SetString", nvr, vr);
    for (size_t i = 0; i < nvr; i++)
        if (!value[i]) { say(in, fmi2Error, "fmi3SetString: value[%zu] is NULL", i); return fmi3Error; }
    if (nvr == 0) return fmi3OK;
    LEAVE(inner.SetString(in->inner, vr, nvr, value, nValues));
}

/* Types the FMUs have no variables of: any value reference is not one of them. */
#define NO_SUCH_TYPE(name, type, konst)                                                           \
    EXPORT fmi3Status fmi3##name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, konst type value[], \
                                 size_t nValues) {                                                \
        ENTER("fmi3" #name);                                                                      \
        (void)value; (void)nValues;                                                               \
        if (nvr == 0) return fmi3OK;                                                              \
        say(in, fmi2Error, "fmi3" #name ": %s has no variable of this type (value reference %u)", MODEL, \
            vr ? vr[0] : 0u);                                                                     \
        return fmi3Error;                                                                         \
    }
NO_SUCH_TYPE(GetFloat32, fmi3Float32, )
NO_SUCH_TYPE(GetInt8, fmi3Int8, )
NO_SUCH_TYPE(GetUInt8, fmi3UInt8, )
NO_SUCH_TYPE(GetInt16, fmi3Int16, )
NO_SUCH_TYPE(GetUInt16, fmi3UInt16, )
NO_SUCH_TYPE(GetUInt32, fmi3UInt32, )
NO_SUCH_TYPE(SetFloat32, fmi3Float32, const)
NO_SUCH_TYPE(SetInt8, fmi3Int8, const)
NO_SUCH_TYPE(SetUInt8, fmi3UInt8, const)
NO_SUCH_TYPE(SetInt16, fmi3Int16, const)
NO_SUCH_TYPE(SetUInt16, fmi3UInt16, const)
NO_SUCH_TYPE(SetUInt32, fmi3UInt32, const)

EXPORT fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                                fmi3Binary values[], size_t nValues) {
    ENTER("fmi3GetBinary");
    (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return fmi3OK;
    say(in, fmi2Error, "fmi3GetBinary: %s has no Binary variable (value reference %u)", MODEL, vr ? vr[0] : 0u);
    return fmi3Error;
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                                const fmi3Binary values[], size_t nValues) {
    ENTER("fmi3SetBinary");
    (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return fmi3OK;
    say(in, fmi2Error, "fmi3SetBinary: %s has no Binary variable (value reference %u)", MODEL, vr ? vr[0] : 0u);
    return fmi3Error;
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                             fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                             fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    ENTER("fmi3DoStep");
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        say(in, fmi2Error, "fmi3DoStep: NULL %s pointer", !eventHandlingNeeded ? "eventHandlingNeeded" :
            !terminateSimulation ? "terminateSimulation" : !earlyReturn ? "earlyReturn" : "lastSuccessfulTime");
        return fmi3Error;
    }
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    if (fast_step(in, currentCommunicationPoint, communicationStepSize)) { /* the thin path (native_fast.c) */
        *lastSuccessfulTime = in->last_time;
        return fmi3OK;
    }
    fmi3Boolean terminate = fmi3False, event = fmi3False, early = fmi3False;
    fmi3Float64 end = currentCommunicationPoint;
    fmi3Status s = (fmi3Status)leave(in, (fmi2Status)inner.DoStep(in->inner, currentCommunicationPoint,
                                                                    communicationStepSize, noSetFMUStatePriorToCurrentPoint,
                                                                    &event, &terminate, &early, &end));
    if (s <= fmi3Warning) {
        in->stepped = 1;
        in->last_time = currentCommunicationPoint + communicationStepSize;
        *lastSuccessfulTime = in->last_time;
    } else {
        *lastSuccessfulTime = currentCommunicationPoint;
    }
    return s;
}

/* ------------------------------------------------------------------- what the FMU does not have */
#define UNSUPPORTED(name, ...)                                                                    \
    EXPORT fmi3Status fmi3##name(fmi3Instance c, __VA_ARGS__) {                                   \
        ENTER("fmi3" #name);                                                                      \
        say(in, fmi2Error, "fmi3" #name " is not supported by %s (a co-simulation FMU without events, " \
            "clocks or derivatives; see its modelDescription)", MODEL);                           \
        return fmi3Error;                                                                         \
    }
#define UNSUPPORTED0(name)                                                                        \
    EXPORT fmi3Status fmi3##name(fmi3Instance c) {                                                \
        ENTER("fmi3" #name);                                                                      \
        say(in, fmi2Error, "fmi3" #name " is not supported by %s (a co-simulation FMU without events, " \
            "clocks or derivatives; see its modelDescription)", MODEL);                           \
        return fmi3Error;                                                                         \
    }
UNSUPPORTED0(EnterEventMode)
UNSUPPORTED0(EnterConfigurationMode)
UNSUPPORTED0(ExitConfigurationMode)
UNSUPPORTED0(EvaluateDiscreteStates)
UNSUPPORTED0(EnterContinuousTimeMode)
UNSUPPORTED0(EnterStepMode)
UNSUPPORTED(GetClock, const fmi3ValueReference a[], size_t b, fmi3Clock d[])
UNSUPPORTED(SetClock, const fmi3ValueReference a[], size_t b, const fmi3Clock d[])
UNSUPPORTED(GetNumberOfVariableDependencies, fmi3ValueReference a, size_t *b)
UNSUPPORTED(GetVariableDependencies, fmi3ValueReference a, size_t b[], fmi3ValueReference d[], size_t e[],
            fmi3DependencyKind f[], size_t g)
UNSUPPORTED(GetDirectionalDerivative, const fmi3ValueReference a[], size_t b, const fmi3ValueReference d[], size_t e,
            const fmi3Float64 f[], size_t g, fmi3Float64 h[], size_t i)
UNSUPPORTED(GetAdjointDerivative, const fmi3ValueReference a[], size_t b, const fmi3ValueReference d[], size_t e,
            const fmi3Float64 f[], size_t g, fmi3Float64 h[], size_t i)
UNSUPPORTED(GetIntervalDecimal, const fmi3ValueReference a[], size_t b, fmi3Float64 d[], fmi3IntervalQualifier e[])
UNSUPPORTED(GetIntervalFraction, const fmi3ValueReference a[], size_t b, fmi3UInt64 d[], fmi3UInt64 e[],
            fmi3IntervalQualifier f[])
UNSUPPORTED(GetShiftDecimal, const fmi3ValueReference a[], size_t b, fmi3Float64 d[])
UNSUPPORTED(GetShiftFraction, const fmi3ValueReference a[], size_t b, fmi3UInt64 d[], fmi3UInt64 e[])
UNSUPPORTED(SetIntervalDecimal, const fmi3ValueReference a[], size_t b, const fmi3Float64 d[])
UNSUPPORTED(SetIntervalFraction, const fmi3ValueReference a[], size_t b, const fmi3UInt64 d[], const fmi3UInt64 e[])
UNSUPPORTED(SetShiftDecimal, const fmi3ValueReference a[], size_t b, const fmi3Float64 d[])
UNSUPPORTED(SetShiftFraction, const fmi3ValueReference a[], size_t b, const fmi3UInt64 d[], const fmi3UInt64 e[])
UNSUPPORTED(UpdateDiscreteStates, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *d, fmi3Boolean *e, fmi3Boolean *f,
            fmi3Float64 *g)
UNSUPPORTED(CompletedIntegratorStep, fmi3Boolean a, fmi3Boolean *b, fmi3Boolean *d)
UNSUPPORTED(SetTime, fmi3Float64 a)
UNSUPPORTED(SetContinuousStates, const fmi3Float64 a[], size_t b)
UNSUPPORTED(GetContinuousStateDerivatives, fmi3Float64 a[], size_t b)
UNSUPPORTED(GetEventIndicators, fmi3Float64 a[], size_t b)
UNSUPPORTED(GetContinuousStates, fmi3Float64 a[], size_t b)
UNSUPPORTED(GetNominalsOfContinuousStates, fmi3Float64 a[], size_t b)
UNSUPPORTED(GetNumberOfEventIndicators, size_t *a)
UNSUPPORTED(GetNumberOfContinuousStates, size_t *a)
UNSUPPORTED(GetOutputDerivatives, const fmi3ValueReference a[], size_t b, const fmi3Int32 d[], fmi3Float64 e[], size_t f)
UNSUPPORTED(ActivateModelPartition, fmi3ValueReference a, fmi3Float64 b)

/* ------------------------------------------------------------------------------- FMU state */
EXPORT fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    ENTER("fmi3GetFMUState");
    return (fmi3Status)state_get(in, &STATES, state);
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    ENTER("fmi3SetFMUState");
    return (fmi3Status)state_set(in, &STATES, state);
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    ENTER("fmi3FreeFMUState");
    return (fmi3Status)state_free(in, &STATES, state);
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    ENTER("fmi3SerializedFMUStateSize");
    return (fmi3Status)state_size(in, &STATES, state, size);
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    ENTER("fmi3SerializeFMUState");
    return (fmi3Status)state_serialize(in, &STATES, state, bytes, size);
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                          fmi3FMUState *state) {
    ENTER("fmi3DeserializeFMUState");
    return (fmi3Status)state_deserialize(in, &STATES, serializedState, size, state);
}
