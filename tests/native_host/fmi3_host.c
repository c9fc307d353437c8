/* A minimal native FMI 3.0 co-simulation host, as a C/C++ system tool would import an FMU: the
 * FMI 3.0 twin of fmi2_host.c.
 *
 *   fmi3_host LIBRARY TOKEN RESOURCE_PATH STEPS H A T [KEY=VALUE ...]
 *
 * Loads LIBRARY (binaries/x86_64-linux/<model>.so) with dlopen(RTLD_NOW | RTLD_LOCAL) and nothing
 * preloaded, instantiates it with fmi3InstantiateCoSimulation and RESOURCE_PATH exactly as given,
 * and runs STEPS steps of H from t = START, printing "t out..." per step with %.17g. Keys:
 *
 *   in=VR,VR,VR   set before each step to A sin(w t), its rate and its acceleration, w = 2 pi/T
 *   out=VR,...    Float64 outputs printed after each step
 *   real=VR:X  int=VR:N  bool=VR:0|1   set before fmi3EnterInitializationMode (several allowed)
 *   reject=VR:X   fmi3SetFloat64(VR, X) before initialization; prints "rejected STATUS"
 *   start=T0      startTime of fmi3EnterInitializationMode (default 0)
 *   logging=0|1   loggingOn (default 0)
 *   state=K       after step K: fmi3GetFMUState and fmi3SerializeFMUState, run on, then restore the
 *                 deserialized state and run the same steps again; prints "state-identical 0|1"
 *   abuse=1       calls a careless host makes, each printed "abuse NAME STATUS": refused, no crash
 *
 * Log messages go to stderr as "[category] (status): message". No FMI SDK: the entry points are
 * resolved by hand.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    fprintf(stderr, "[%s] (%d): %s\n", category ? category : "", (int)status, message ? message : "");
}

#define LOAD(var, name)                                                                           \
    fmi3##name##TYPE *var = (fmi3##name##TYPE *)dlsym(lib, "fmi3" #name);                         \
    if (!var) { fprintf(stderr, "missing symbol fmi3%s\n", #name); return 3; }

#define MAXV 64
#define MAXSTEPS 100000
typedef struct { fmi3ValueReference vr; double x; } Pair;

static size_t parse_vrs(const char *s, fmi3ValueReference *out) {
    size_t n = 0;
    while (*s && n < MAXV) {
        out[n++] = (fmi3ValueReference)strtoul(s, (char **)&s, 10);
        if (*s == ',') s++;
    }
    return n;
}

static Pair parse_pair(const char *s) {
    Pair p;
    char *end;
    p.vr = (fmi3ValueReference)strtoul(s, &end, 10);
    p.x = atof(end + 1);
    return p;
}

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: see the source\n");
        return 2;
    }
    const char *path = argv[1], *token = argv[2], *resources = argv[3];
    long steps = atol(argv[4]);
    double h = atof(argv[5]), A = atof(argv[6]), T = atof(argv[7]), start = 0.0;
    fmi3ValueReference vr_in[MAXV], vr_out[MAXV];
    size_t n_in = 0, n_out = 0, n_real = 0, n_int = 0, n_bool = 0;
    Pair reals[MAXV], ints[MAXV], bools[MAXV], reject = {0, 0};
    int has_reject = 0, logging_on = 0, abuse = 0;
    long state_at = -1;
    for (int i = 8; i < argc; i++) {
        const char *a = argv[i];
        if (!strncmp(a, "in=", 3)) n_in = parse_vrs(a + 3, vr_in);
        else if (!strncmp(a, "out=", 4)) n_out = parse_vrs(a + 4, vr_out);
        else if (!strncmp(a, "real=", 5) && n_real < MAXV) reals[n_real++] = parse_pair(a + 5);
        else if (!strncmp(a, "int=", 4) && n_int < MAXV) ints[n_int++] = parse_pair(a + 4);
        else if (!strncmp(a, "bool=", 5) && n_bool < MAXV) bools[n_bool++] = parse_pair(a + 5);
        else if (!strncmp(a, "reject=", 7)) { reject = parse_pair(a + 7); has_reject = 1; }
        else if (!strncmp(a, "start=", 6)) start = atof(a + 6);
        else if (!strncmp(a, "logging=", 8)) logging_on = atoi(a + 8);
        else if (!strncmp(a, "state=", 6)) state_at = atol(a + 6);
        else if (!strncmp(a, "abuse=", 6)) abuse = atoi(a + 6);
        else { fprintf(stderr, "unknown argument %s\n", a); return 2; }
    }
    if (steps > MAXSTEPS || n_out > MAXV) return 2;

    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    LOAD(get_version, GetVersion)
    LOAD(instantiate, InstantiateCoSimulation)
    LOAD(instantiate_me, InstantiateModelExchange)
    LOAD(enter_init, EnterInitializationMode)
    LOAD(exit_init, ExitInitializationMode)
    LOAD(set_float64, SetFloat64)
    LOAD(get_float64, GetFloat64)
    LOAD(set_int32, SetInt32)
    LOAD(set_boolean, SetBoolean)
    LOAD(do_step, DoStep)
    LOAD(terminate, Terminate)
    LOAD(free_instance, FreeInstance)
    LOAD(get_state, GetFMUState)
    LOAD(set_state, SetFMUState)
    LOAD(free_state, FreeFMUState)
    LOAD(state_size, SerializedFMUStateSize)
    LOAD(serialize, SerializeFMUState)
    LOAD(deserialize, DeserializeFMUState)
    LOAD(enter_event_mode, EnterEventMode)
    printf("version %s\n", get_version());

    if (abuse) {
#define ABUSE(name, expr) printf("abuse %s %d\n", name, (int)(expr))
        ABUSE("instantiate-wrong-token", instantiate("x", "{wrong}", resources, fmi3False, fmi3False, fmi3False, fmi3False,
                                                     NULL, 0, NULL, logger, NULL) != NULL);
        ABUSE("instantiate-null-path", instantiate("x", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False,
                                                   NULL, 0, NULL, logger, NULL) != NULL);
        ABUSE("instantiate-missing-folder", instantiate("x", token, "/nonexistent/resources/", fmi3False, fmi3False,
                                                        fmi3False, fmi3False, NULL, 0, NULL, logger, NULL) != NULL);
        ABUSE("instantiate-event-mode", instantiate("x", token, resources, fmi3False, fmi3False, fmi3True, fmi3False,
                                                    NULL, 0, NULL, logger, NULL) != NULL);
        ABUSE("instantiate-model-exchange", instantiate_me("x", token, resources, fmi3False, fmi3False, NULL, logger) != NULL);
    }
    fmi3Instance c = instantiate("native", token, resources, fmi3False, logging_on ? fmi3True : fmi3False,
                                 fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
    if (!c) { fprintf(stderr, "fmi3InstantiateCoSimulation failed\n"); return 4; }
    if (abuse) {
        fmi3Float64 x = 1.0;
        fmi3ValueReference unknown = 999999, first = vr_out[0], time_vr = 0;
        fmi3FMUState bogus = (fmi3FMUState)&x;
        fmi3Boolean e, t, r;
        fmi3Float64 last;
        ABUSE("getFloat64-null-values", get_float64(c, &first, 1, NULL, 1));
        ABUSE("getFloat64-nValues", get_float64(c, &first, 1, &x, 2));
        ABUSE("getFloat64-unknown-vr", get_float64(c, &unknown, 1, &x, 1));
        ABUSE("setFloat64-unknown-vr", set_float64(c, &unknown, 1, &x, 1));
        ABUSE("setFloat64-time", set_float64(c, &time_vr, 1, &x, 1));
        ABUSE("setFloat64-output", set_float64(c, &first, 1, &x, 1));
        ABUSE("setFloat64-foreign-instance", set_float64((fmi3Instance)&x, &first, 1, &x, 1));
        ABUSE("doStep-before-init", do_step(c, 0.0, h, fmi3True, &e, &t, &r, &last));
        ABUSE("doStep-null-flags", do_step(c, 0.0, h, fmi3True, NULL, &t, &r, &last));
        ABUSE("setFMUState-foreign", set_state(c, bogus));
        ABUSE("enterEventMode", enter_event_mode(c));
    }
    if (has_reject) printf("rejected %d\n", (int)set_float64(c, &reject.vr, 1, &reject.x, 1));
    for (size_t i = 0; i < n_real; i++)
        if (set_float64(c, &reals[i].vr, 1, &reals[i].x, 1) > fmi3Warning) return 5;
    for (size_t i = 0; i < n_int; i++) {
        fmi3Int32 v = (fmi3Int32)ints[i].x;
        if (set_int32(c, &ints[i].vr, 1, &v, 1) > fmi3Warning) return 5;
    }
    for (size_t i = 0; i < n_bool; i++) {
        fmi3Boolean v = bools[i].x != 0.0;
        if (set_boolean(c, &bools[i].vr, 1, &v, 1) > fmi3Warning) return 5;
    }
    if (enter_init(c, fmi3False, 0.0, start, fmi3False, 0.0) > fmi3Warning) return 5;
    if (exit_init(c) > fmi3Warning) return 5;
    double w = 2.0 * M_PI / T;
    static double rows[MAXSTEPS][MAXV];
    fmi3FMUState saved = NULL;
    fmi3Byte *bytes = NULL;
    size_t size = 0;
    for (int pass = 0; pass < (state_at >= 0 ? 2 : 1); pass++) {
        long from = pass == 0 ? 0 : state_at;
        if (pass == 1) {
            fmi3FMUState back = NULL;
            if (deserialize(c, bytes, size, &back) > fmi3Warning || set_state(c, back) > fmi3Warning) return 7;
            free_state(c, &back);
        }
        int identical = 1;
        for (long n = from; n < steps; n++) {
            double t = start + n * h;
            fmi3Float64 in[3] = {A * sin(w * t), A * w * cos(w * t), -A * w * w * sin(w * t)}, out[MAXV];
            fmi3Boolean event, term, early;
            fmi3Float64 last;
            if (n_in && set_float64(c, vr_in, n_in, in, n_in) > fmi3Warning) return 6;
            if (do_step(c, t, h, fmi3False, &event, &term, &early, &last) > fmi3Warning) return 6;
            if (event || term || early || last != t + h) return 8;
            if (n_out && get_float64(c, vr_out, n_out, out, n_out) > fmi3Warning) return 6;
            if (pass == 0) {
                memcpy(rows[n], out, sizeof out);
                printf("%.17g", t + h);
                for (size_t i = 0; i < n_out; i++) printf(" %.17g", out[i]);
                printf("\n");
            } else {
                identical &= memcmp(rows[n], out, n_out * sizeof *out) == 0;
            }
            if (pass == 0 && n + 1 == state_at) {
                if (get_state(c, &saved) > fmi3Warning || state_size(c, saved, &size) > fmi3Warning) return 7;
                bytes = malloc(size);
                if (!bytes || serialize(c, saved, bytes, size) > fmi3Warning) return 7;
                if (abuse) ABUSE("serialize-wrong-size", serialize(c, saved, bytes, size - 1));
            }
        }
        if (pass == 1) printf("state-identical %d\n", identical);
    }
    if (saved) free_state(c, &saved);
    free(bytes);
    terminate(c);
    free_instance(c);
    if (abuse) free_instance(c); /* a freed instance: noticed, not a crash */
    return 0;
}
