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
 * The function pointers are the FMUs' own entry points, taken from the libraries fmpy loaded: for a
 * port with fmi3 set, fmi3DoStep, fmi3GetFloat64 and fmi3SetFloat64 (scalar variables: nValues = nvr;
 * fmi3DoStep's out-arguments are read by nobody, as in the Python loop's adapters).
 */
#include <stdbool.h>
#include <stddef.h>

typedef int (*rk_do_step)(void *, double, double, int);
typedef int (*rk_transfer)(void *, const unsigned int *, size_t, double *);
typedef int (*rk_do_step3)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*rk_transfer3)(void *, const unsigned int *, size_t, double *, size_t);

typedef struct {
    void *do_step;              /* rk_do_step, or rk_do_step3 when fmi3 */
    void *component;
    void *get;                  /* rk_transfer(3); NULL: no Real outputs */
    const unsigned int *out_vrs;
    size_t n_out;
    size_t out_column;
    void *set;                  /* rk_transfer(3); NULL: no connected inputs */
    const unsigned int *in_vrs;
    size_t n_in;
    size_t in_column;
    int fmi3;
} rk_port;

static int do_step(const rk_port *p, double t, double h)
{
    if (p->fmi3) {
        bool event = false, terminate = false, early = false;
        double last = 0.0;
        return ((rk_do_step3)p->do_step)(p->component, t, h, true, &event, &terminate, &early, &last);
    }
    return ((rk_do_step)p->do_step)(p->component, t, h, 1);
}

static int transfer(const rk_port *p, void *fn, const unsigned int *vrs, size_t n, double *values)
{
    if (p->fmi3) return ((rk_transfer3)fn)(p->component, vrs, n, values, n);
    return ((rk_transfer)fn)(p->component, vrs, n, values);
}

long rockiso_jacobi(const rk_port *ports, int n_ports, double *data, size_t width,
                    const double *times, long first, long k, int *which, int *what)
{
    for (long i = first; i < first + k; i++) {
        const double t = times[i];
        const double h = times[i + 1] - t;  /* so that t + h lands on t_{i+1} exactly */
        double *row = data + (size_t)(i + 1) * width;
        for (int p = 0; p < n_ports; p++)
            if (do_step(&ports[p], t, h) != 0) {
                *which = p; *what = 0; return i;
            }
        for (int p = 0; p < n_ports; p++)
            if (ports[p].get && transfer(&ports[p], ports[p].get, ports[p].out_vrs, ports[p].n_out,
                                         row + ports[p].out_column) > 1) {
                *which = p; *what = 1; return i;
            }
        for (int p = 0; p < n_ports; p++)
            if (ports[p].set && transfer(&ports[p], ports[p].set, ports[p].in_vrs, ports[p].n_in,
                                         row + ports[p].in_column) > 1) {
                *which = p; *what = 2; return i;
            }
    }
    return -1;
}
