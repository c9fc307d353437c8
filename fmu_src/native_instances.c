/* The native loader's instances: the registry of live instances (so that NULL, freed and foreign
 * pointers are refused, not followed), their FMU states, logging to the host, and the status of a
 * call (the worst status logged during it). */
#include "native_loader.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

pthread_mutex_t global_lock = PTHREAD_MUTEX_INITIALIZER;
int live_instances;
static Instance *instances; /* guarded by global_lock */

/* ------------------------------------------------------------------------------------ logging */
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
    if (in->log3) { /* FMI 3.0: text as it is */
        in->log3(in->env3, (int)status, category, message);
        return;
    }
    if (!in->has_host_logger) {
        if (status >= fmi2Warning) fprintf(stderr, "[%s] %s: %s\n", in->name, category ? category : "", message);
        return;
    }
    /* FMI's message is a printf format: a literal '%' is written "%%" (not passed as a "%s"
     * argument, which hosts that print the format as it is, such as fmpy, would show) */
    size_t n = 0, len = strlen(message);
    char *text = malloc(2 * len + 1);
    if (!text) {
        in->host.logger(in->host.componentEnvironment, in->name, status, category,
                        "(a message of this FMU was lost: out of memory)");
        return;
    }
    for (const char *p = message; *p; p++) {
        if (*p == '%') text[n++] = '%';
        text[n++] = *p;
    }
    text[n] = 0;
    in->host.logger(in->host.componentEnvironment, in->name, status, category, text);
    free(text);
}

/* pythonfmu's messages: `message` is text, not a format (pythonfmu passes it as the format). */
void relay_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                  fmi2String message, ...) {
    (void)name;
    Instance *in = (Instance *)env;
    if (!in || in->magic != INSTANCE_MAGIC) return;
    if (status > in->worst && status <= fmi2Fatal) in->worst = status;
    if (status >= fmi2Warning || (in->debug_logging && category_enabled(in, category)))
        emit(in, status, category, message ? message : "");
}

void say(Instance *in, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    char *text = format_text(fmt, ap);
    va_end(ap);
    if (status > in->worst && status <= fmi2Fatal) in->worst = status;
    emit(in, status, category_of(status), text ? text : fmt); /* out of memory: the bare format */
    free(text);
}

/* ----------------------------------------------------------------------------------- registry */
Instance *new_instance(fmi2String name, const fmi2CallbackFunctions *functions, fmi2Boolean logging_on) {
    Instance *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    in->name = strdup(name ? name : "");
    if (!in->name) {
        free(in);
        return NULL;
    }
    in->magic = INSTANCE_MAGIC;
    in->root_fd = -1;
    if (functions) in->host = *functions;
    in->has_host_logger = functions && functions->logger;
    in->debug_logging = logging_on == fmi2True;
    in->relay.logger = relay_logger;
    in->relay.allocateMemory = in->host.allocateMemory ? in->host.allocateMemory : calloc;
    in->relay.freeMemory = in->host.freeMemory ? in->host.freeMemory : free;
    in->relay.componentEnvironment = in;
    in->last_time = NAN;
    return in;
}

void register_instance(Instance *in) {
    pthread_mutex_lock(&global_lock);
    in->next = instances;
    instances = in;
    live_instances++;
    pthread_mutex_unlock(&global_lock);
}

/* The live instance behind `c`, taken out of the registry in the same locked step that finds it:
 * of two fmi2FreeInstance calls on one pointer, only one gets it. NULL for a pointer that is not
 * a live instance of this FMU (freed, of another FMU, or garbage). */
Instance *take_instance(fmi2Component c) {
    Instance *found = NULL;
    pthread_mutex_lock(&global_lock);
    for (Instance **p = &instances; *p; p = &(*p)->next)
        if ((void *)*p == c) {
            found = *p;
            *p = found->next;
            live_instances--;
            break;
        }
    pthread_mutex_unlock(&global_lock);
    return found;
}

static Instance *find(fmi2Component c) {
    Instance *found = NULL;
    pthread_mutex_lock(&global_lock);
    for (Instance *in = instances; in; in = in->next)
        if ((void *)in == c) {
            found = in;
            break;
        }
    pthread_mutex_unlock(&global_lock);
    /* used after the lock: FMI forbids calls on an instance during its fmi2FreeInstance */
    return found;
}

void free_shell(Instance *in) {
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    free(in->name);
    if (in->root_fd >= 0) close(in->root_fd);
    in->magic = 0;
    free(in);
}

Instance *enter(fmi2Component c, const char *call, fmi2Status *refusal) {
    Instance *in = find(c);
    if (!in) {
        fprintf(stderr, "%s (%s): %p is not a live instance of this FMU\n", call, MODEL, c);
        *refusal = fmi2Error;
        return NULL;
    }
    in->worst = fmi2OK;
    if (in->lost) {
        const char *v = strncmp(call, "fmi3", 4) == 0 ? "fmi3" : "fmi2"; /* the calls of the caller's version */
        say(in, fmi2Fatal, "%s: the instance was lost by an earlier %sFatal; only %sFreeInstance is allowed", call, v, v);
        *refusal = fmi2Fatal;
        return NULL;
    }
    forwarding(in); /* until leave(): the slave may attach its thin path to this instance */
    return in;
}

/* The status of a call: pythonfmu's, or fmi2Error if an error was logged during it. */
fmi2Status leave(Instance *in, fmi2Status status) {
    forwarding(NULL);
    if (status == fmi2Fatal) {
        in->lost = 1;
        in->fast = NULL; /* pythonfmu has released the slave and the memory the block is in */
    }
    fmi2Status logged = in->worst > fmi2Error ? fmi2Error : in->worst;
    return status > logged ? status : logged;
}

/* ----------------------------------------------------------------------------------- states */
/* The host holds a StateBox of ours, never pythonfmu's state: a foreign or freed pointer is found
 * out here. */
StateBox *find_box(Instance *in, fmi2FMUstate state) {
    for (StateBox *b = in->states; b; b = b->next)
        if ((void *)b == state) return b;
    return NULL;
}

fmi2FMUstate add_box(Instance *in, fmi2FMUstate inner_state) {
    StateBox *box = calloc(1, sizeof *box);
    if (!box) return NULL;
    box->magic = STATE_BOX_MAGIC;
    box->inner = inner_state;
    box->next = in->states;
    in->states = box;
    return box;
}

StateBox *unlink_box(Instance *in, fmi2FMUstate state) {
    for (StateBox **p = &in->states; *p; p = &(*p)->next)
        if ((void *)*p == state) {
            StateBox *box = *p;
            *p = box->next;
            return box;
        }
    return NULL;
}

/* ----------------------------------------------------------------------------- debug logging */
fmi2Status set_debug_logging(Instance *in, const char *call, int logging_on, size_t n_categories,
                             const char *const categories[]) {
    if (n_categories > 0 && !categories) {
        say(in, fmi2Error, "%s: nCategories = %zu with a NULL array", call, n_categories);
        return fmi2Error;
    }
    static const char *known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logAll"};
    if (n_categories > MAX_NVR) {
        say(in, fmi2Error, "%s: nCategories = %zu; at most %u", call, n_categories, MAX_NVR);
        return fmi2Error;
    }
    char **copy = calloc(n_categories ? n_categories : 1, sizeof *copy);
    size_t n = 0;
    if (!copy) goto out_of_memory;
    fmi2Status status = fmi2OK;
    for (size_t i = 0; i < n_categories; i++) {
        int ok = 0;
        for (size_t k = 0; categories[i] && k < sizeof known / sizeof *known; k++) ok |= strcmp(categories[i], known[k]) == 0;
        if (!ok) {
            say(in, fmi2Warning, "%s: unknown log category %s ignored (known: logStatusWarning, "
                "logStatusDiscard, logStatusError, logStatusFatal, logAll)", call, categories[i] ? categories[i] : "NULL");
            status = fmi2Warning;
            continue;
        }
        if (!(copy[n] = strdup(categories[i]))) goto out_of_memory;
        n++;
    }
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = copy;
    in->n_categories = n;
    in->debug_logging = logging_on;
    return status;
out_of_memory: /* the categories set before stay as they were */
    for (size_t k = 0; k < n; k++) free(copy[k]);
    free(copy);
    say(in, fmi2Error, "%s: out of memory", call);
    return fmi2Error;
}
