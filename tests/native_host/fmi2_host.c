/* A minimal native FMI 2.0 co-simulation host, as a C/C++ system tool would import an FMU.
 *
 *   fmi2_host UNZIPDIR MODEL_ID GUID STEPS H AMPLITUDE PERIOD VR_THETA VR_THETA_DOT VR_THETA_DDOT
 *             VR_PHI VR_USE_RATES [VR_BAD_REAL BAD_VALUE]
 *
 * Loads UNZIPDIR/binaries/linux64/MODEL_ID.so with dlopen, drives theta = A sin(2 pi t/T) (with its
 * exact rates) through STEPS steps of H and prints "t phi" per step with %.17g. With the optional
 * pair it first tries to set VR_BAD_REAL to BAD_VALUE and prints the returned status ("rejected N").
 * No FMI SDK: the few entry points are resolved by hand, as the standard allows.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

#define LOAD(var, type, name)                                                   \
    type var = (type)dlsym(lib, name);                                          \
    if (!var) { fprintf(stderr, "missing symbol %s\n", name); return 3; }

int main(int argc, char **argv) {
    if (argc != 13 && argc != 15) {
        fprintf(stderr, "usage: see the source\n");
        return 2;
    }
    const char *dir = argv[1], *id = argv[2], *guid = argv[3];
    long steps = atol(argv[4]);
    double h = atof(argv[5]), A = atof(argv[6]), T = atof(argv[7]);
    fmi2ValueReference vr_in[3] = {(fmi2ValueReference)atol(argv[8]), (fmi2ValueReference)atol(argv[9]),
                                   (fmi2ValueReference)atol(argv[10])};
    fmi2ValueReference vr_phi = (fmi2ValueReference)atol(argv[11]);
    fmi2ValueReference vr_rates = (fmi2ValueReference)atol(argv[12]);

    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);  /* dir is absolute: file:///... */
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    LOAD(instantiate, fmi2InstantiateTYPE *, "fmi2Instantiate");
    LOAD(setup, fmi2SetupExperimentTYPE *, "fmi2SetupExperiment");
    LOAD(enter_init, fmi2EnterInitializationModeTYPE *, "fmi2EnterInitializationMode");
    LOAD(exit_init, fmi2ExitInitializationModeTYPE *, "fmi2ExitInitializationMode");
    LOAD(set_real, fmi2SetRealTYPE *, "fmi2SetReal");
    LOAD(get_real, fmi2GetRealTYPE *, "fmi2GetReal");
    LOAD(set_boolean, fmi2SetBooleanTYPE *, "fmi2SetBoolean");
    LOAD(do_step, fmi2DoStepTYPE *, "fmi2DoStep");
    LOAD(terminate, fmi2TerminateTYPE *, "fmi2Terminate");
    LOAD(free_instance, fmi2FreeInstanceTYPE *, "fmi2FreeInstance");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("native", fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2True);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
    if (argc == 15) {
        fmi2ValueReference vr_bad = (fmi2ValueReference)atol(argv[13]);
        fmi2Real bad = atof(argv[14]);
        printf("rejected %d\n", (int)set_real(c, &vr_bad, 1, &bad));
    }
    fmi2Boolean yes = fmi2True;
    if (set_boolean(c, &vr_rates, 1, &yes) > fmi2Warning) return 5;
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) return 5;
    if (enter_init(c) > fmi2Warning || exit_init(c) > fmi2Warning) return 5;
    double w = 2.0 * M_PI / T;
    for (long n = 0; n < steps; n++) {
        double t = n * h;
        fmi2Real in[3] = {A * sin(w * t), A * w * cos(w * t), -A * w * w * sin(w * t)};
        fmi2Real phi;
        if (set_real(c, vr_in, 3, in) > fmi2Warning) return 6;
        if (do_step(c, t, h, fmi2True) > fmi2Warning) return 6;
        if (get_real(c, &vr_phi, 1, &phi) > fmi2Warning) return 6;
        printf("%.17g %.17g\n", (n + 1) * h, phi);
    }
    terminate(c);
    free_instance(c);
    return 0;
}
