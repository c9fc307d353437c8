/* TiltSensor's sample loop compiled: TiltSensorStepper._advance_samples of models/tilt_sensor.py
 * (the samples inside a communication step: the inputs' Taylor extrapolation, the lever arm, the
 * low-pass filter, the two biases, the white noise, quantisation and saturation), transcribed
 * operation for operation, so that the samples are the Python loop's to the bit
 * (tests/test_compiled_sensor.py).
 *
 * The random numbers stay numpy's (numpy.random.default_rng, a counter-based stream of blocks of
 * BLOCK samples): fmu_src/compiled_sensor.py draws a block and the next into the two slots here;
 * a step that needs a block not in them stops at its first sample, and Python draws it (the thin
 * path forwards that step, about once per BLOCK samples).
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#define EXPORT __attribute__((visibility("default")))
#define BLOCK 1024
#define G 9.80665 /* models/tilt_sensor.py's G */

/* Mirrored field for field by fmu_src/compiled_sensor.py (SensorKernel); rockiso_sensor_layout checks it. */
typedef struct {
    /* _Coefficients */
    double odr, lp_a, lp_b0, lp_b1, sigma_w, gm_phi, gm_q, rw_q, bias, res, rng_max, h, quantum_limit;
    int32_t lp_on, reserved;
    /* TiltSensorState (started is true once initialized) */
    double time;
    int64_t k_next;
    double lp_y, lp_x, b_gm, b_rw, output;
    /* the noise: two blocks (index, BLOCK x 3 normals) */
    int64_t block_index[2];
    int32_t block_valid[2];
    double *blocks[2];
    int64_t max_samples; /* a step holding more samples is the slave's to refuse */
    uint32_t vr_in[3];   /* phi, phi_dot, phi_ddot */
    uint32_t vr_out;     /* phi_measured */
} SensorKernel;

static int64_t floor_div(int64_t a, int64_t b) { /* Python's // */
    int64_t q = a / b;
    return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}

/* _last_sample_index: largest k with k/odr <= t (to round-off); 0 where t*odr is not finite */
static int last_sample_index(double t, double odr, int64_t *k) {
    double x = t * odr;
    double f = floor(x + 1e-6 + 1e-9 * fabs(x));
    if (!isfinite(x) || !(fabs(f) < 9.0e18)) return 0;
    *k = (int64_t)f;
    return 1;
}

static double quantize_saturate(const SensorKernel *c, double v) { /* _quantize_saturate */
    if (c->res > 0.0) {
        double q = v / c->res;
        if (fabs(q) < c->quantum_limit) v = c->res * floor(q + 0.5);
    }
    if (v > c->rng_max) return c->rng_max;
    if (v < -c->rng_max) return -c->rng_max;
    return v;
}

static const double *block_of(const SensorKernel *c, int64_t b) {
    for (int s = 0; s < 2; s++)
        if (c->block_valid[s] && c->block_index[s] == b) return c->blocks[s];
    return NULL;
}

/* Samples k .. k_last of _advance_samples into *c, as far as the noise blocks go: the index of
 * the first sample not produced (k_last + 1 when all were). */
static int64_t advance(SensorKernel *c, int64_t k, int64_t k_last, double t_prev, double phi, double phi_dot,
                       double phi_ddot) {
    double odr = c->odr, h = c->h;
    double b0 = c->lp_b0, b1 = c->lp_b1, a = c->lp_a;
    double x_prev = c->lp_x, y = c->lp_y, b_gm = c->b_gm, b_rw = c->b_rw;
    double x = x_prev;
    const double *z = NULL;
    int64_t block = 0, i = 0;
    int produced = 0;
    while (k <= k_last) {
        int64_t b = floor_div(k, BLOCK), r = k - b * BLOCK;
        if (!z || b != block) {
            const double *found = block_of(c, b);
            if (!found) break;
            z = found, block = b;
        }
        i = 3 * r;
        double d = (double)k / odr - t_prev;
        double p = phi + phi_dot * d + 0.5 * phi_ddot * d * d;
        if (h != 0.0) {
            double pd = phi_dot + phi_ddot * d;
            x = atan2(G * sin(p) - h * phi_ddot, G * cos(p) - h * pd * pd);
        } else {
            x = p;
        }
        y = c->lp_on ? b0 * x + (b1 * x_prev + a * y) : x;
        b_gm = c->gm_q * z[i + 1] + c->gm_phi * b_gm;
        b_rw = b_rw + c->rw_q * z[i + 2];
        x_prev = x;
        k += 1;
        produced = 1;
    }
    if (produced) {
        c->lp_x = x, c->lp_y = y, c->b_gm = b_gm, c->b_rw = b_rw, c->k_next = k;
        c->output = quantize_saturate(c, y + c->bias + b_gm + b_rw + c->sigma_w * z[i]);
    }
    return k;
}

/* ---------------------------------------------------------------------------------- entries */
/* Samples up to t = t_in + h with the inputs at t_in, as far as the noise blocks go (each block
 * produced whole or not at all is not needed: the loop stops between samples). Returns the next
 * sample's index; the time is set to t_in + h when every sample was produced. */
EXPORT int64_t rockiso_sensor_advance(SensorKernel *c, double t_in, double h, double phi, double phi_dot,
                                      double phi_ddot) {
    double t = t_in + h;
    int64_t k_last;
    if (!last_sample_index(t, c->odr, &k_last)) return c->k_next;
    int64_t k = c->k_next;
    if (k <= k_last) k = advance(c, k, k_last, t_in, phi, phi_dot, phi_ddot);
    if (k > k_last) c->time = t;
    return k;
}

/* The thin path's step (native_fast.c): every sample of the step, or nothing (0: a block is
 * missing, the step holds more samples than a step may, or the output would leave its limit). */
EXPORT int rockiso_sensor_fast_step(void *kernel, double *values, const double *limits, double t_in, double h) {
    SensorKernel *c = kernel;
    double t = t_in + h;
    int64_t k_last;
    if (!last_sample_index(t, c->odr, &k_last)) return 0;
    int64_t k = c->k_next;
    if (k_last - k + 1 > c->max_samples) return 0;
    if (k <= k_last) {
        if (!block_of(c, floor_div(k, BLOCK)) || !block_of(c, floor_div(k_last, BLOCK))) return 0;
        if (floor_div(k_last, BLOCK) - floor_div(k, BLOCK) > 1) return 0;
    }
    double phi = values[c->vr_in[0]], phi_dot = values[c->vr_in[1]], phi_ddot = values[c->vr_in[2]];
    SensorKernel before = *c;
    if (k <= k_last) advance(c, k, k_last, t_in, phi, phi_dot, phi_ddot);
    double lim = limits[c->vr_out];
    if (!(-lim <= c->output && c->output <= lim)) {
        *c = before;
        return 0;
    }
    c->time = t;
    values[c->vr_out] = c->output;
    return 1;
}

EXPORT void rockiso_sensor_layout(int64_t out[4]) {
    out[0] = (int64_t)sizeof(SensorKernel);
    out[1] = (int64_t)offsetof(SensorKernel, time);
    out[2] = (int64_t)offsetof(SensorKernel, blocks);
    out[3] = (int64_t)offsetof(SensorKernel, vr_out);
}
