/* rockiso's process-wide start lock: binaries/linux64/<model>.startlock.so of every rockiso FMU on
 * Linux, a library that holds nothing but one exported mutex.
 *
 * Every FMU carries its own copy of the native loader (native_loader.c), which the host loads with
 * RTLD_LOCAL, so each copy has its own statics; but starting Python must happen once per process.
 * Each loader copy therefore loads this library with RTLD_GLOBAL | RTLD_NODELETE and looks the
 * mutex up by name in the global scope (dlsym(RTLD_DEFAULT)): the dynamic linker answers with the
 * first such library of the global scope, which only ever grows at its end, so every copy in the
 * process gets the same mutex, for good. The name is versioned: a loader of another layout would
 * use another name.
 */
#include <pthread.h>

__attribute__((visibility("default"))) pthread_mutex_t rockiso_python_start_lock_v1 = PTHREAD_MUTEX_INITIALIZER;
