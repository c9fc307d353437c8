/* The thin path: the calls of a communication step (setting the Real inputs, the step, reading
 * the Real variables) served here, without entering Python, while the slave allows it.
 *
 * The Python base slave keeps its Real variables in memory this layer can read (a C array by
 * value reference: fmu_src/thin_path.py), and hands this layer a FastBlock describing it
 * (rockiso_attach, during a call this layer forwarded, so that the block goes to the instance of
 * that call). While the slave marks the block active (in stepComplete, where fmi2DoStep is
 * allowed), this layer
 *
 * - answers fmi2GetReal / fmi3GetFloat64 of Real variables from the array, and stores
 *   fmi2SetReal / fmi3SetFloat64 of Real inputs into it, as the slave's own fast paths do;
 * - runs fmi2DoStep / fmi3DoStep itself when the slave's step is compiled (block->step, from the C
 *   files of the FMU's folder) and everything the slave checks before a step holds: every Real
 *   input finite and within its limit, the communication point finite and where the last step
 *   ended, the step size finite and positive. The compiled step checks its outputs against their
 *   limits and changes nothing when it fails.
 *
 * Anything else (another variable, another type, an input or time the slave would refuse, a step
 * the compiled step cannot take) is forwarded to Python as before, which answers it with its
 * checks and messages: the thin path never says anything itself, so every message stays the
 * slave's. The block is dropped before fmi2Reset (pythonfmu then makes a new slave) and after an
 * fmi2Fatal (pythonfmu releases the slave).
 */
#include "native_loader.h"

#include <math.h>

static __thread Instance *calling; /* the instance whose call is being forwarded, or NULL */

void forwarding(Instance *in) { calling = in; }

/* Called by the base slave (ctypes) during a forwarded call: the block goes to that call's
 * instance. 1 when taken, 0 outside a forwarded call or for a block of another layout. */
EXPORT int rockiso_attach(FastBlock *block) {
    Instance *in = calling;
    if (!in || !block || block->magic != FAST_MAGIC || block->version != FAST_VERSION) return 0;
    in->fast = block;
    return 1;
}

static const FastBlock *serving(const Instance *in, const fmi2ValueReference vr[], size_t nvr, uint8_t least) {
    const FastBlock *b = in->fast;
    if (!b || !b->active) return NULL;
    for (size_t i = 0; i < nvr; i++)
        if (vr[i] >= b->n || b->kinds[vr[i]] < least) return NULL;
    return b;
}

int fast_get(Instance *in, const fmi2ValueReference vr[], size_t nvr, double value[]) {
    const FastBlock *b = serving(in, vr, nvr, FAST_READ);
    if (!b) return 0;
    for (size_t i = 0; i < nvr; i++) value[i] = b->values[vr[i]];
    return 1;
}

int fast_set(Instance *in, const fmi2ValueReference vr[], size_t nvr, const double value[]) {
    const FastBlock *b = serving(in, vr, nvr, FAST_INPUT);
    if (!b) return 0;
    for (size_t i = 0; i < nvr; i++) b->values[vr[i]] = value[i];
    return 1;
}

int fast_step(Instance *in, double t, double h) {
    FastBlock *b = in->fast;
    if (!b || !b->active || !b->step) return 0;
    for (uint32_t i = 0; i < b->n_inputs; i++) {
        double v = b->values[b->inputs[i]], limit = b->limits[b->inputs[i]];
        if (!(-limit <= v && v <= limit)) return 0; /* NaN too */
    }
    if (!isfinite(t) || !(isfinite(h) && h > 0.0 && isfinite(t + h))) return 0;
    double expected = b->next_time, scale = fabs(expected) > 1.0 ? fabs(expected) : 1.0;
    if (!(fabs(t - expected) <= b->time_tolerance * scale)) return 0;
    if (!b->step(b->kernel, b->values, b->limits, t, h)) {
        b->forwarded++;
        return 0;
    }
    b->next_time = t + h;
    b->steps++;
    in->stepped = 1;
    in->last_time = t + h;
    return 1;
}
