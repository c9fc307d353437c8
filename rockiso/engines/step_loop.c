/* rockiso's fixed-step Jacobi loop in C (rockiso.engines.step_loop).
 *
 * The same calls, in the same order, as rockiso.engines.fmpy_master.run_jacobi makes from Python
 * through ctypes: for each macro step i in [first, first + k), every FMU's fmi2DoStep(t_i, h_i),
 * then every FMU's fmi2GetReal of its outputs straight into row i + 1 of the result array, then
 * every FMU's fmi2SetReal of its inputs from that row (their sources being adjacent columns). The
 * Python loop makes 8 ctypes calls per macro step for three FMUs; this makes one per chunk.
 *
 * Returns -1 when the k steps completed; else the step index i that failed, with *which the port
 * (its index) and *what the call (0 fmi2DoStep, 1 fmi2GetReal, 2 fmi2SetReal) that failed.
 * The function pointers are the FMUs' own fmi2 entry points, taken from the libraries fmpy loaded.
 */
#include <stddef.h>

typedef int (*rk_do_step)(void *, double, double, int);
typedef int (*rk_transfer)(void *, const unsigned int *, size_t, double *);

typedef struct {
    rk_do_step do_step;
    void *component;
    rk_transfer get;            /* NULL: no Real outputs */
    const unsigned int *out_vrs;
    size_t n_out;
    size_t out_column;
    rk_transfer set;            /* NULL: no connected inputs */
    const unsigned int *in_vrs;
    size_t n_in;
    size_t in_column;
} rk_port;

long rockiso_jacobi(const rk_port *ports, int n_ports, double *data, size_t width,
                    const double *times, long first, long k, int *which, int *what)
{
    for (long i = first; i < first + k; i++) {
        const double t = times[i];
        const double h = times[i + 1] - t;  /* so that t + h lands on t_{i+1} exactly */
        double *row = data + (size_t)(i + 1) * width;
        for (int p = 0; p < n_ports; p++)
            if (ports[p].do_step(ports[p].component, t, h, 1) != 0) {
                *which = p; *what = 0; return i;
            }
        for (int p = 0; p < n_ports; p++)
            if (ports[p].get && ports[p].get(ports[p].component, ports[p].out_vrs, ports[p].n_out,
                                             row + ports[p].out_column) > 1) {
                *which = p; *what = 1; return i;
            }
        for (int p = 0; p < n_ports; p++)
            if (ports[p].set && ports[p].set(ports[p].component, ports[p].in_vrs, ports[p].n_in,
                                             row + ports[p].in_column) > 1) {
                *which = p; *what = 2; return i;
            }
    }
    return -1;
}
