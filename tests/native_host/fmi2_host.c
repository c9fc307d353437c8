/* A minimal native FMI 2.0 co-simulation host, as a C/C++ system tool would import an FMU.
 *
 *   fmi2_host LIBRARY MODEL_ID GUID RESOURCE_URI STEPS H A T [KEY=VALUE ...]
 *
 * Loads LIBRARY (binaries/linux64/MODEL_ID.so) with dlopen(RTLD_NOW | RTLD_LOCAL) and nothing
 * preloaded, instantiates it with RESOURCE_URI exactly as given, and runs STEPS steps of H from
 * t = 0, printing "t out..." per step with %.17g. Keys (value references are numbers):
 *
 *   in=VR,VR,VR   set before each step to A sin(w t), its rate and its acceleration, w = 2 pi/T
 *   out=VR,...    Real outputs printed after each step
 *   real=VR:X  int=VR:N  bool=VR:0|1   set in initialization mode (several allowed)
 *   reject=VR:X   fmi2SetReal(VR, X) in initialization mode; prints "rejected STATUS"
 *   logging=0|1   loggingOn of fmi2Instantiate (default 0)
 *   abuse=1       first make the calls a careless or hostile host makes (NULL and foreign pointers,
 *                 unknown value references, wrong buffers, a wrong GUID ...) and print
 *                 "abuse NAME STATUS" for each: the FMU must refuse them without crashing
 *   tmpcheck=DIR  print "tmp-live N" before and "tmp-after N" after fmi2FreeInstance: the number of
 *                 entries of DIR whose name starts with "rockiso-" (what the loader left there)
 *   nofree=1      exit without fmi2Terminate and fmi2FreeInstance (as a host that crashes or forgets)
 *   alarm=MS      one SIGALRM MS milliseconds after the start, caught by a handler installed without
 *                 SA_RESTART (as hosts with timers have): system calls under way fail with EINTR
 *
 * Log messages go to stderr as "[instance] category (status): message". No FMI SDK: the entry
 * points are resolved by hand, as the standard allows.
 */
#include <dirent.h>
#include <dlfcn.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s] %s (%d): ", name ? name : "?", category ? category : "", (int)status);
    vfprintf(stderr, message, ap);
    fprintf(stderr, "\n");
    va_end(ap);
}

#define LOAD(var, name)                                                                           \
    fmi2##name##TYPE *var = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name);                         \
    if (!var) { fprintf(stderr, "missing symbol fmi2%s\n", #name); return 3; }

#define MAXV 64

static volatile sig_atomic_t alarms;
static void on_alarm(int sig) { (void)sig; alarms++; }

static int count_rockiso(const char *dir) {
    DIR *d = opendir(dir);
    if (!d) return -1;
    int n = 0;
    for (struct dirent *e; (e = readdir(d));) n += strncmp(e->d_name, "rockiso-", 8) == 0;
    closedir(d);
    return n;
}
typedef struct { fmi2ValueReference vr; double x; } Pair;

static size_t parse_vrs(const char *s, fmi2ValueReference *out) {
    size_t n = 0;
    while (*s && n < MAXV) {
        out[n++] = (fmi2ValueReference)strtoul(s, (char **)&s, 10);
        if (*s == ',') s++;
    }
    return n;
}

static Pair parse_pair(const char *s) {
    Pair p;
    char *end;
    p.vr = (fmi2ValueReference)strtoul(s, &end, 10);
    p.x = atof(end + 1);
    return p;
}

int main(int argc, char **argv) {
    if (argc < 9) {
        fprintf(stderr, "usage: see the source\n");
        return 2;
    }
    const char *path = argv[1], *id = argv[2], *guid = argv[3], *uri = argv[4];
    long steps = atol(argv[5]);
    double h = atof(argv[6]), A = atof(argv[7]), T = atof(argv[8]);
    fmi2ValueReference vr_in[MAXV], vr_out[MAXV];
    size_t n_in = 0, n_out = 0, n_real = 0, n_int = 0, n_bool = 0;
    Pair reals[MAXV], ints[MAXV], bools[MAXV], reject = {0, 0};
    int has_reject = 0, logging_on = 0, abuse = 0;
    const char *tmpcheck = NULL;
    int nofree = 0, alarm_ms = 0;
    for (int i = 9; i < argc; i++) {
        const char *a = argv[i];
        if (!strncmp(a, "in=", 3)) n_in = parse_vrs(a + 3, vr_in);
        else if (!strncmp(a, "out=", 4)) n_out = parse_vrs(a + 4, vr_out);
        else if (!strncmp(a, "real=", 5) && n_real < MAXV) reals[n_real++] = parse_pair(a + 5);
        else if (!strncmp(a, "int=", 4) && n_int < MAXV) ints[n_int++] = parse_pair(a + 4);
        else if (!strncmp(a, "bool=", 5) && n_bool < MAXV) bools[n_bool++] = parse_pair(a + 5);
        else if (!strncmp(a, "reject=", 7)) { reject = parse_pair(a + 7); has_reject = 1; }
        else if (!strncmp(a, "logging=", 8)) logging_on = atoi(a + 8);
        else if (!strncmp(a, "abuse=", 6)) abuse = atoi(a + 6);
        else if (!strncmp(a, "tmpcheck=", 9)) tmpcheck = a + 9;
        else if (!strncmp(a, "nofree=", 7)) nofree = atoi(a + 7);
        else if (!strncmp(a, "alarm=", 6)) alarm_ms = atoi(a + 6);
        else { fprintf(stderr, "unknown argument %s\n", a); return 2; }
    }

    if (alarm_ms > 0) {
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = on_alarm; /* no SA_RESTART */
        sigaction(SIGALRM, &sa, NULL);
        struct itimerval it = {{0, 0}, {alarm_ms / 1000, (alarm_ms % 1000) * 1000}};
        setitimer(ITIMER_REAL, &it, NULL);
    }
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    LOAD(instantiate, Instantiate)
    LOAD(setup, SetupExperiment)
    LOAD(enter_init, EnterInitializationMode)
    LOAD(exit_init, ExitInitializationMode)
    LOAD(set_real, SetReal)
    LOAD(get_real, GetReal)
    LOAD(set_integer, SetInteger)
    LOAD(set_boolean, SetBoolean)
    LOAD(set_string, SetString)
    LOAD(do_step, DoStep)
    LOAD(terminate, Terminate)
    LOAD(free_instance, FreeInstance)
    LOAD(get_state, GetFMUstate)
    LOAD(set_state, SetFMUstate)
    LOAD(free_state, FreeFMUstate)
    LOAD(state_size, SerializedFMUstateSize)
    LOAD(serialize, SerializeFMUstate)
    LOAD(deserialize, DeSerializeFMUstate)
    LOAD(set_debug_logging, SetDebugLogging)
    LOAD(get_real_status, GetRealStatus)
    LOAD(get_boolean_status, GetBooleanStatus)
    printf("platform %s version %s\n", ((fmi2GetTypesPlatformTYPE *)dlsym(lib, "fmi2GetTypesPlatform"))(),
           ((fmi2GetVersionTYPE *)dlsym(lib, "fmi2GetVersion"))());

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    if (abuse) {
#define ABUSE(name, expr) printf("abuse %s %d\n", name, (int)(expr))
        ABUSE("instantiate-wrong-guid", instantiate("x", fmi2CoSimulation, "{wrong}", uri, &cb, fmi2False, fmi2False) != NULL);
        ABUSE("instantiate-model-exchange", instantiate("x", fmi2ModelExchange, guid, uri, &cb, fmi2False, fmi2False) != NULL);
        ABUSE("instantiate-null-uri", instantiate("x", fmi2CoSimulation, guid, NULL, &cb, fmi2False, fmi2False) != NULL);
        ABUSE("instantiate-http-uri", instantiate("x", fmi2CoSimulation, guid, "http://example.org/r", &cb, fmi2False, fmi2False) != NULL);
        ABUSE("instantiate-missing-folder", instantiate("x", fmi2CoSimulation, guid, "file:///nonexistent/resources", &cb, fmi2False, fmi2False) != NULL);
        fmi2Component quiet = instantiate(NULL, fmi2CoSimulation, guid, uri, NULL, fmi2False, fmi2False);
        ABUSE("instantiate-null-name-and-callbacks", quiet != NULL);
        free_instance(quiet);
        free_instance(quiet); /* twice: the FMU must notice, not crash */
        free_instance(NULL);
    }
    fmi2Component c = instantiate("native", fmi2CoSimulation, guid, uri, &cb, fmi2False, logging_on ? fmi2True : fmi2False);
    if (alarm_ms > 0) printf("alarms %d\n", (int)alarms);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
    if (abuse) {
        fmi2Real x = 1.0;
        fmi2ValueReference unknown = 999999, first = vr_out[0];
        fmi2FMUstate bogus = (fmi2FMUstate)&x, s = NULL;
        fmi2Byte junk[64] = "RKSTATE";
        const char *cats[] = {"nonsense"};
        fmi2String null_string[] = {NULL};
        size_t size = 0;
        ABUSE("getReal-null-array", get_real(c, NULL, 1, &x));
        ABUSE("getReal-null-values", get_real(c, &first, 1, NULL));
        ABUSE("getReal-unknown-vr", get_real(c, &unknown, 1, &x));
        ABUSE("setReal-unknown-vr", set_real(c, &unknown, 1, &x));
        ABUSE("setReal-huge-nvr", set_real(c, &first, (size_t)1 << 40, &x));
        ABUSE("setReal-null-instance", set_real(NULL, &first, 1, &x));
        ABUSE("setReal-foreign-instance", set_real((fmi2Component)&x, &first, 1, &x));
        ABUSE("setString-null-string", set_string(c, &first, 1, null_string));
        ABUSE("doStep-before-init", do_step(c, 0.0, h, fmi2True));
        ABUSE("getFMUstate-null", get_state(c, NULL));
        ABUSE("setFMUstate-foreign", set_state(c, bogus));
        ABUSE("freeFMUstate-foreign", free_state(c, &bogus));
        ABUSE("getFMUstate", get_state(c, &s));
        ABUSE("serializedSize", state_size(c, s, &size));
        fmi2Byte *buf = malloc(size + 16);
        ABUSE("serialize-too-big-buffer", serialize(c, s, buf, size + 16));
        ABUSE("serialize-null-buffer", serialize(c, s, NULL, size));
        ABUSE("serialize", serialize(c, s, buf, size));
        fmi2FMUstate back = NULL;
        ABUSE("deserialize-truncated", deserialize(c, buf, size / 2, &back));
        ABUSE("deserialize-junk", deserialize(c, junk, sizeof junk, &back));
        ABUSE("deserialize-null-bytes", deserialize(c, NULL, 10, &back));
        ABUSE("deserialize", deserialize(c, buf, size, &back));
        ABUSE("setFMUstate", set_state(c, back));
        ABUSE("freeFMUstate", free_state(c, &back));
        fmi2FMUstate copy = s;
        ABUSE("freeFMUstate-own", free_state(c, &s));
        ABUSE("freeFMUstate-twice", free_state(c, &copy));
        free(buf);
        ABUSE("setDebugLogging-unknown-category", set_debug_logging(c, fmi2True, 1, cats));
        ABUSE("setDebugLogging-null-categories", set_debug_logging(c, fmi2True, 2, NULL));
        ABUSE("setDebugLogging-off", set_debug_logging(c, fmi2False, 0, NULL));
    }
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) return 5;
    if (enter_init(c) > fmi2Warning) return 5;
    if (has_reject) printf("rejected %d\n", (int)set_real(c, &reject.vr, 1, &reject.x));
    for (size_t i = 0; i < n_real; i++)
        if (set_real(c, &reals[i].vr, 1, &reals[i].x) > fmi2Warning) return 5;
    for (size_t i = 0; i < n_int; i++) {
        fmi2Integer v = (fmi2Integer)ints[i].x;
        if (set_integer(c, &ints[i].vr, 1, &v) > fmi2Warning) return 5;
    }
    for (size_t i = 0; i < n_bool; i++) {
        fmi2Boolean v = bools[i].x != 0.0;
        if (set_boolean(c, &bools[i].vr, 1, &v) > fmi2Warning) return 5;
    }
    if (exit_init(c) > fmi2Warning) return 5;
    double w = 2.0 * M_PI / T;
    for (long n = 0; n < steps; n++) {
        double t = n * h;
        fmi2Real in[3] = {A * sin(w * t), A * w * cos(w * t), -A * w * w * sin(w * t)}, out[MAXV];
        if (n_in && set_real(c, vr_in, n_in, in) > fmi2Warning) return 6;
        if (do_step(c, t, h, fmi2True) > fmi2Warning) return 6;
        if (n_out && get_real(c, vr_out, n_out, out) > fmi2Warning) return 6;
        printf("%.17g", (n + 1) * h);
        for (size_t i = 0; i < n_out; i++) printf(" %.17g", out[i]);
        printf("\n");
    }
    if (abuse) {
        fmi2Real last;
        fmi2Boolean done = fmi2True;
        ABUSE("lastSuccessfulTime", get_real_status(c, fmi2LastSuccessfulTime, &last));
        printf("lastSuccessfulTime %.17g\n", last);
        ABUSE("terminated", get_boolean_status(c, fmi2Terminated, &done));
        printf("terminated %d\n", (int)done);
        ABUSE("doStep-jump-1e300", do_step(c, 1e300, h, fmi2True));
        ABUSE("doStep-1e6", do_step(c, steps * h, 1e6, fmi2True));
    }
    if (tmpcheck) printf("tmp-live %d\n", count_rockiso(tmpcheck));
    if (nofree) return 0;
    terminate(c);
    free_instance(c);
    if (tmpcheck) printf("tmp-after %d\n", count_rockiso(tmpcheck));
    if (abuse) free_instance(c); /* a freed instance: noticed, not a crash */
    return 0;
}
