/* The forwarding both FMI versions share: the handshake with the Python base slave, loading
 * pythonfmu's (pythonfmu3's) binary, starting Python for a new instance, and the FMU-state calls.
 * native_fmi2.c and native_fmi3.c keep only what differs between the versions (their entry
 * points, argument checks and messages' names); what this part does for them is said here once.
 */
#include "native_loader.h"

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The handshake: the Python base slave looks for this symbol in its own binaries/<platform>/<model>.so
 * (ctypes, RTLD_NOLOAD) to know that recoverable rejections may be logged instead of raised. */
EXPORT int rockiso_loader_abi(void) { return 1; }

/* ---------------------------------------------------------------------- pythonfmu's binary */
static void *inner_lib; /* guarded by global_lock */
int kept_instances;      /* pythonfmu instances kept after their fmi2FreeInstance (native_fmi2.c) */

/* At exit pythonfmu's static shared_ptr<PyState> is destroyed by the exit handlers, and then its
 * destructor function resets it again: a use after free that corrupts the heap of a host that exits
 * with the library loaded (valgrind: "Invalid read ... in finalizePythonInterpreter"; glibc then
 * aborts in another library's destructor). Resetting it first, while it is alive, makes both later
 * steps no-ops. pythonfmu3's static PyState is the same. */
static void release_pythonfmu(void) {
    void (*finalize)(void) = inner_lib ? (void (*)(void))dlsym(inner_lib, "finalizePythonInterpreter") : NULL;
    if (finalize) finalize();
}

void *open_pythonfmu(const char *self_dir, const char *resources, Buffer *err) {
    if (inner_lib) return inner_lib;
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s.pythonfmu.so", self_dir, MODEL);
    if (!is_file(path)) /* a host that copied only <model>.so elsewhere: the unpacked FMU has it */
        snprintf(path, sizeof path, "%s/../binaries/" ROCKISO_PLATFORM_DIR "/%s.pythonfmu.so", resources, MODEL);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) append(err, "cannot load " ROCKISO_DEPLOY_TOOL "'s binary: %s", dlerror());
    return lib;
}

int adopt_pythonfmu(void *lib, const char *missing, Buffer *err) {
    if (missing) {
        append(err, "%s.pythonfmu.so lacks %s", MODEL, missing);
        dlclose(lib);
        return -1;
    }
    if (lib != inner_lib) {
        inner_lib = lib;
        atexit(release_pythonfmu); /* registered after pythonfmu's static constructors: runs first */
    }
    return 0;
}

__attribute__((destructor)) static void unload(void) {
    /* never unload pythonfmu's code while an instance of it lives, or is kept */
    if (inner_lib && live_instances == 0 && kept_instances == 0) {
        dlclose(inner_lib);
        inner_lib = NULL;
    }
}

/* ---------------------------------------------------------------------------- instantiation */
int prepare_instance(Instance *in, const char *call, const char *resources, int (*load)(const char *, const char *, Buffer *),
                 char *given, size_t given_size) {
    char not_own[PATH_MAX + 512], dir[PATH_MAX];
    if (own_resources(resources, not_own, sizeof not_own) != 0) {
        say(in, fmi2Error, "%s: %s", call, not_own);
        return -1;
    }
    Buffer err = {0};
    self_dir(dir, sizeof dir);
    pthread_mutex_t *start = start_lock(dir, resources); /* lock order: start, then global_lock */
    if (start) pthread_mutex_lock(start);
    pthread_mutex_lock(&global_lock);
    int ready = ensure_python(dir, &err) == 0 && load(dir, resources, &err) == 0 &&
                pythonfmu_path(resources, given, given_size, &in->root_fd, &err) == 0;
    pthread_mutex_unlock(&global_lock);
    if (start) pthread_mutex_unlock(start);
    if (!ready) say(in, fmi2Error, "%s: %s", call, text_of(&err));
    buffer_free(&err);
    return ready ? 0 : -1;
}

/* -------------------------------------------------------------------------------- FMU state */
/* The host holds a StateBox of ours, never pythonfmu's state: a foreign or freed pointer is found
 * out in the registry of native_instances.c. */
static void free_box(Instance *in, const StateCalls *calls, StateBox *box) {
    void *s = box->inner;
    if (!in->lost) calls->free(in->inner, &s);
    box->magic = 0;
    free(box);
}

void free_states(Instance *in, const StateCalls *calls) {
    while (in->states) {
        StateBox *next = in->states->next;
        free_box(in, calls, in->states);
        in->states = next;
    }
}

/* A new state of pythonfmu's, boxed for the host (Get, Deserialize). */
static fmi2Status hand_out(Instance *in, const StateCalls *calls, void *got, void **state, fmi2Status s) {
    void *box = add_box(in, got);
    if (!box) {
        calls->free(in->inner, &got);
        say(in, fmi2Error, "out of memory for an FMU state");
        return fmi2Error;
    }
    *state = box;
    return s;
}

static StateBox *live_box(Instance *in, const char *call, void *state) {
    StateBox *box = find_box(in, state);
    if (!box) say(in, fmi2Error, "%s: %p is not a live FMU state of this instance", call, state);
    return box;
}

fmi2Status state_get(Instance *in, const StateCalls *calls, void **state) {
    if (!state) {
        say(in, fmi2Error, "%s: NULL state pointer", calls->get_call);
        return fmi2Error;
    }
    StateBox *box = *state ? find_box(in, *state) : NULL;
    if (*state && !box) {
        say(in, fmi2Error, "%s: *%s = %p is neither NULL nor a state of this instance", calls->get_call,
            calls->word, *state);
        return fmi2Error;
    }
    void *got = NULL;
    fmi2Status s = leave(in, calls->get(in->inner, &got));
    if (s > fmi2Warning || !got) return s > fmi2Warning ? s : fmi2Error;
    if (box) { /* FMI: a given state is overwritten */
        void *old = box->inner;
        calls->free(in->inner, &old);
        box->inner = got;
        return s;
    }
    return hand_out(in, calls, got, state, s);
}

fmi2Status state_set(Instance *in, const StateCalls *calls, void *state) {
    StateBox *box = live_box(in, calls->set_call, state);
    if (!box) return fmi2Error;
    fmi2Status s = leave(in, calls->set(in->inner, box->inner));
    if (s <= fmi2Warning) in->stepped = 0;
    return s;
}

fmi2Status state_free(Instance *in, const StateCalls *calls, void **state) {
    if (!state || !*state) return fmi2OK; /* FMI: freeing NULL does nothing */
    StateBox *box = unlink_box(in, *state);
    if (!box) {
        say(in, fmi2Error, "%s: %p is not a live FMU state of this instance (freed twice?)", calls->free_call, *state);
        return fmi2Error;
    }
    free_box(in, calls, box);
    *state = NULL;
    return fmi2OK;
}

fmi2Status state_size(Instance *in, const StateCalls *calls, void *state, size_t *size) {
    StateBox *box = live_box(in, calls->size_call, state);
    if (!box) return fmi2Error;
    if (!size) {
        say(in, fmi2Error, "%s: NULL size pointer", calls->size_call);
        return fmi2Error;
    }
    return leave(in, calls->size(in->inner, box->inner, size));
}

fmi2Status state_serialize(Instance *in, const StateCalls *calls, void *state, void *bytes, size_t size) {
    StateBox *box = live_box(in, calls->serialize_call, state);
    if (!box) return fmi2Error;
    size_t need = 0;
    fmi2Status s = leave(in, calls->size(in->inner, box->inner, &need));
    if (s > fmi2Warning) return s;
    if (!bytes || size != need) { /* pythonfmu would copy `size` bytes out of a `need`-byte buffer */
        say(in, fmi2Error, "%s: a buffer of %zu bytes%s; this state needs exactly %zu (%s)", calls->serialize_call,
            size, bytes ? "" : " (NULL)", need, calls->size_call);
        return fmi2Error;
    }
    return leave(in, calls->serialize(in->inner, box->inner, bytes, size));
}

fmi2Status state_deserialize(Instance *in, const StateCalls *calls, const void *bytes, size_t size, void **state) {
    if (!state || (!bytes && size > 0)) {
        say(in, fmi2Error, "%s: NULL %s", calls->deserialize_call, state ? "bytes" : "state pointer");
        return fmi2Error;
    }
    char why[512];
    const char *bad = check_envelope((const unsigned char *)bytes, size, why, sizeof why);
    if (bad) {
        say(in, fmi2Error, "%s: %zu bytes refused: %s", calls->deserialize_call, size, bad);
        return fmi2Error;
    }
    void *got = NULL;
    fmi2Status s = leave(in, calls->deserialize(in->inner, bytes, size, &got));
    if (s > fmi2Warning || !got) return s > fmi2Warning ? s : fmi2Error;
    return hand_out(in, calls, got, state, s);
}
