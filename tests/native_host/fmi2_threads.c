/* A native FMI 2.0 host that instantiates several FMUs at the same moment from threads of its own,
 * as a multi-threaded system tool may (FMI 2.0 allows calls on different instances from different
 * threads): the first fmi2Instantiate calls of a process race to start Python.
 *
 *   fmi2_threads STEPS H  LIBRARY MODEL_ID GUID RESOURCE_URI OUT_VRS  [LIBRARY ... OUT_VRS] ...
 *
 * Every LIBRARY is dlopen'ed (RTLD_NOW | RTLD_LOCAL) by the main thread; then one thread per FMU
 * waits at a barrier, and all call fmi2Instantiate together, then set up, initialize and run STEPS
 * steps of H from t = 0 with the start values. Afterwards the main thread prints, per FMU,
 * "fmu I t out..." per step (%.17g) and "status I S" (0: every call returned fmi2OK). OUT_VRS is
 * a comma-separated list of Real value references. Log messages go to stderr.
 *
 *   fmi2_threads racefree ROUNDS LIBRARY MODEL_ID GUID RESOURCE_URI
 *
 * A host bug the FMU must survive: per round, one instance is created and two threads, released
 * together by a barrier, both call fmi2FreeInstance on it. Exactly one of the two calls may free it;
 * the other must be refused (the FMU logs "not a live instance" to stderr). Prints "racefree done".
 */
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAXV 16
#define MAXF 8

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    va_list ap;
    va_start(ap, message);
    char text[4096];
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    fprintf(stderr, "[%s] %s (%d): %s\n", name ? name : "?", category ? category : "", (int)status, text);
}

typedef struct {
    void *lib;
    const char *id, *guid, *uri;
    fmi2ValueReference out[MAXV];
    size_t n_out;
    long steps;
    double h;
    double *rows; /* steps x (1 + n_out) */
    int status;   /* 0 ok, else the step that failed (or -1: instantiate) */
} Job;

static pthread_barrier_t barrier;

#define RESOLVE(var, name)                                                                        \
    fmi2##name##TYPE *var = (fmi2##name##TYPE *)dlsym(job->lib, "fmi2" #name);                    \
    if (!var) { job->status = -2; return NULL; }

static void *run(void *arg) {
    Job *job = arg;
    RESOLVE(instantiate, Instantiate)
    RESOLVE(setup, SetupExperiment)
    RESOLVE(enter_init, EnterInitializationMode)
    RESOLVE(exit_init, ExitInitializationMode)
    RESOLVE(do_step, DoStep)
    RESOLVE(get_real, GetReal)
    RESOLVE(terminate, Terminate)
    RESOLVE(free_instance, FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    pthread_barrier_wait(&barrier);
    fmi2Component c = instantiate(job->id, fmi2CoSimulation, job->guid, job->uri, &cb, fmi2False, fmi2False);
    if (!c) { job->status = -1; return NULL; }
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || enter_init(c) != fmi2OK || exit_init(c) != fmi2OK) {
        job->status = -3;
        free_instance(c);
        return NULL;
    }
    for (long n = 0; n < job->steps; n++) {
        double *row = job->rows + n * (1 + job->n_out);
        if (do_step(c, n * job->h, job->h, fmi2True) != fmi2OK || get_real(c, job->out, job->n_out, row + 1) != fmi2OK) {
            job->status = (int)n + 1;
            break;
        }
        row[0] = (n + 1) * job->h;
    }
    terminate(c);
    free_instance(c);
    return NULL;
}

typedef struct {
    fmi2FreeInstanceTYPE *free_instance;
    fmi2Component c;
} Race;

static void *free_it(void *arg) {
    Race *race = arg;
    pthread_barrier_wait(&barrier);
    race->free_instance(race->c);
    return NULL;
}

static int racefree(int argc, char **argv) {
    if (argc != 7) { fprintf(stderr, "usage: see the source\n"); return 2; }
    long rounds = atol(argv[2]);
    void *lib = dlopen(argv[3], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    Race race = {(fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance"), NULL};
    if (!instantiate || !race.free_instance) return 3;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    pthread_barrier_init(&barrier, NULL, 2);
    for (long r = 0; r < rounds; r++) {
        race.c = instantiate("race", fmi2CoSimulation, argv[5], argv[6], &cb, fmi2False, fmi2False);
        if (!race.c) { fprintf(stderr, "fmi2Instantiate failed in round %ld\n", r); return 4; }
        pthread_t a, b;
        pthread_create(&a, NULL, free_it, &race);
        pthread_create(&b, NULL, free_it, &race);
        pthread_join(a, NULL);
        pthread_join(b, NULL);
    }
    printf("racefree done\n");
    return 0;
}

int main(int argc, char **argv) {
    if (argc > 1 && strcmp(argv[1], "racefree") == 0) return racefree(argc, argv);
    if (argc < 8 || (argc - 3) % 5 != 0 || (argc - 3) / 5 > MAXF) {
        fprintf(stderr, "usage: see the source\n");
        return 2;
    }
    long steps = atol(argv[1]);
    double h = atof(argv[2]);
    int n = (argc - 3) / 5;
    Job jobs[MAXF];
    memset(jobs, 0, sizeof jobs);
    for (int i = 0; i < n; i++) {
        char **a = argv + 3 + 5 * i;
        Job *job = &jobs[i];
        job->lib = dlopen(a[0], RTLD_NOW | RTLD_LOCAL);
        if (!job->lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
        job->id = a[1];
        job->guid = a[2];
        job->uri = a[3];
        for (const char *s = a[4]; *s && job->n_out < MAXV;) {
            job->out[job->n_out++] = (fmi2ValueReference)strtoul(s, (char **)&s, 10);
            if (*s == ',') s++;
        }
        job->steps = steps;
        job->h = h;
        job->rows = calloc((size_t)steps * (1 + job->n_out), sizeof(double));
    }
    pthread_barrier_init(&barrier, NULL, (unsigned)n);
    pthread_t threads[MAXF];
    for (int i = 0; i < n; i++) pthread_create(&threads[i], NULL, run, &jobs[i]);
    for (int i = 0; i < n; i++) pthread_join(threads[i], NULL);
    int worst = 0;
    for (int i = 0; i < n; i++) {
        for (long k = 0; jobs[i].status == 0 && k < steps; k++) {
            double *row = jobs[i].rows + k * (1 + jobs[i].n_out);
            printf("fmu %d", i);
            for (size_t j = 0; j <= jobs[i].n_out; j++) printf(" %.17g", row[j]);
            printf("\n");
        }
        printf("status %d %d\n", i, jobs[i].status);
        if (jobs[i].status) worst = 1;
    }
    return worst ? 4 : 0;
}
