/* The table `inner` of pythonfmu's (pythonfmu3's) functions, and load_inner(), which resolves them
 * in its binary: included once by native_fmi2.c and native_fmi3.c, after each defines
 * INNER_FUNCTIONS(X) (the functions it forwards to) and FMI_TYPE(name) / FMI_NAME (its version's
 * type names and prefix). */
#ifndef ROCKISO_NATIVE_INNER_H
#define ROCKISO_NATIVE_INNER_H

#include <dlfcn.h>

static struct {
#define DECLARE(name) FMI_TYPE(name) *name;
    INNER_FUNCTIONS(DECLARE)
#undef DECLARE
} inner;

/* Under global_lock: the functions resolved in open_pythonfmu's library, once per process. */
static int load_inner(const char *self_dir, const char *resources, Buffer *err) {
    if (inner.DoStep) return 0;
    void *lib = open_pythonfmu(self_dir, resources, err);
    if (!lib) return -1;
    const char *missing = NULL;
#define RESOLVE(name)                                                                             \
    if (!missing && !(inner.name = (FMI_TYPE(name) *)dlsym(lib, FMI_NAME #name))) missing = FMI_NAME #name;
    INNER_FUNCTIONS(RESOLVE)
#undef RESOLVE
    return adopt_pythonfmu(lib, missing, err);
}

#endif
