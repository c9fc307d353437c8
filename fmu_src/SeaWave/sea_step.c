/* SeaWave's signal compiled: the harmonic and the chirp of models/excitation.py transcribed
 * operation for operation (the same numbers to the bit), and the irregular sea of
 * models/sea_wave.py (IrregularSea, roll filter or RAO table alike) as a sum of phasors on the
 * communication grid.
 *
 * The irregular sea is theta = offset + ramp(t) sum_i a_i cos(w_i t + e_i) and its two rates. Its
 * components (a_i, w_i, e_i) are the model's, whatever its synthesis: fmu_src/compiled_sea.py hands
 * this file the model's own arrays. Where the Python model evaluates n cosines and sines at every
 * step, this file keeps z_i = exp(j (w_i t + e_i)) at the last point and multiplies it by
 * r_i = exp(j w_i H) for a step of H (four multiplications and two additions a component). The
 * recurrence is seeded exactly (cos and sin of w_i t + e_i, computed as the model computes them)
 * at the first step, whenever the step size changes or the time does not follow on, and every
 * RESEED_EVERY steps, so that its error stays bounded over any duration: fmu_src/compiled_sea.py,
 * bound, states the bound and tests/test_compiled_sea.py measures it against the model.
 *
 * The recurrence's place (seed time, steps since the seed, step size) is part of the FMU's state:
 * a restored state rebuilds z from its seed with the same operations, so a restored run continues
 * bit-identically.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))
#define HARMONIC 1
#define CHIRP 2
#define IRREGULAR 3

/* Mirrored field for field by fmu_src/compiled_sea.py (SeaKernel); rockiso_sea_layout checks it. */
typedef struct {
    int32_t mode;
    int32_t seeded; /* the phasors hold the signal at last_time */
    int64_t n;      /* components */
    int64_t reseed_every;
    double amplitude, period, phase;             /* Harmonic (and the chirp's amplitude) */
    double f_start, f_end, sweep_time;           /* Chirp */
    double offset, ramp_time;
    const double *w, *e, *a;                     /* [n] the model's omega, phase, amplitude */
    double *aw, *aww, *awww;                     /* [n] a w, a w^2, a w^3 */
    double *zr, *zi, *zr_next, *zi_next, *rr, *ri; /* [n] phasors, the next ones, the rotation */
    double seed_time, step, last_time;           /* where the recurrence is */
    int64_t steps;                               /* steps since the seed */
    double max_angle, max_rate, max_acceleration; /* the outputs' limits */
    uint32_t vr_out[3];                          /* theta, theta_dot, theta_ddot */
    uint32_t reserved;
} SeaKernel;

/* smooth_ramp and ramped of models/excitation.py */
static void ramped(double t, double ramp_time, double f, double df, double ddf, double out[3]) {
    double w, dw, ddw;
    if (ramp_time <= 0.0 || t >= ramp_time) {
        w = 1.0, dw = 0.0, ddw = 0.0;
    } else if (t <= 0.0) {
        w = 0.0, dw = 0.0, ddw = 0.0;
    } else {
        double s = t / ramp_time;
        w = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
        dw = 30.0 * s * s * (1.0 - s) * (1.0 - s) / ramp_time;
        ddw = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (ramp_time * ramp_time);
    }
    out[0] = w * f;
    out[1] = dw * f + w * df;
    out[2] = ddw * f + 2.0 * dw * df + w * ddf;
}

static void harmonic(const SeaKernel *k, double t, double out[3]) { /* Harmonic.__call__ */
    double w = 2.0 * M_PI / k->period;
    double arg = w * t + k->phase;
    double s = sin(arg), c = cos(arg);
    double A = k->amplitude;
    ramped(t, k->ramp_time, A * s, A * w * c, -A * w * w * s, out);
    out[0] = k->offset + out[0];
}

static void chirp(const SeaKernel *k, double t, double out[3]) { /* Chirp.__call__ */
    double two_pi = 2.0 * M_PI, T = k->sweep_time;
    double psi, dpsi, ddpsi;
    if (t < 0.0) {
        psi = two_pi * k->f_start * t, dpsi = two_pi * k->f_start, ddpsi = 0.0;
    } else {
        double c = (k->f_end - k->f_start) / k->sweep_time;
        if (t <= T) {
            psi = two_pi * (k->f_start * t + 0.5 * c * t * t), dpsi = two_pi * (k->f_start + c * t), ddpsi = two_pi * c;
        } else {
            double psi_T = two_pi * (k->f_start * T + 0.5 * c * T * T);
            psi = psi_T + two_pi * k->f_end * (t - T), dpsi = two_pi * k->f_end, ddpsi = 0.0;
        }
    }
    double s = sin(psi), c = cos(psi);
    double A = k->amplitude;
    ramped(t, k->ramp_time, A * s, A * dpsi * c, A * (ddpsi * c - dpsi * dpsi * s), out);
    out[0] = k->offset + out[0];
}

/* ------------------------------------------------------------------------- the irregular sea */
static void seed_at(SeaKernel *k, double t, double *zr, double *zi) {
    for (int64_t i = 0; i < k->n; i++) {
        double arg = k->w[i] * t + k->e[i]; /* as the model: omega t, then + phase */
        zr[i] = cos(arg);
        zi[i] = sin(arg);
    }
}

static void rotation(SeaKernel *k, double H) {
    for (int64_t i = 0; i < k->n; i++) {
        double arg = k->w[i] * H;
        k->rr[i] = cos(arg);
        k->ri[i] = sin(arg);
    }
    k->step = H;
}

static void rotate(const SeaKernel *k, const double *zr, const double *zi, double *zr_to, double *zi_to) {
    const double *rr = k->rr, *ri = k->ri;
    for (int64_t i = 0; i < k->n; i++) {
        double x = zr[i], y = zi[i];
        zr_to[i] = x * rr[i] - y * ri[i];
        zi_to[i] = x * ri[i] + y * rr[i];
    }
}

/* (f, f', f'') of the phasors at the time seed_time + steps step, carried to the time delta later
 * to first order (f(t + d) = f(t) + f'(t) d, ...: d is the host's rounding of its times, a few
 * ulp a step): sum a cos, -sum a w sin, -sum a w^2 cos, sum a w^3 sin (four partial sums each) */
static void sums(const SeaKernel *k, const double *zr, const double *zi, double delta, double out[3]) {
    double f[4] = {0}, g[4] = {0}, h[4] = {0}, q[4] = {0};
    int64_t i = 0, n = k->n;
    for (; i + 4 <= n; i += 4)
        for (int j = 0; j < 4; j++) {
            f[j] += k->a[i + j] * zr[i + j];
            g[j] += k->aw[i + j] * zi[i + j];
            h[j] += k->aww[i + j] * zr[i + j];
            q[j] += k->awww[i + j] * zi[i + j];
        }
    for (; i < n; i++) {
        f[0] += k->a[i] * zr[i];
        g[0] += k->aw[i] * zi[i];
        h[0] += k->aww[i] * zr[i];
        q[0] += k->awww[i] * zi[i];
    }
    double f0 = (f[0] + f[1]) + (f[2] + f[3]);
    double f1 = -((g[0] + g[1]) + (g[2] + g[3]));
    double f2 = -((h[0] + h[1]) + (h[2] + h[3]));
    double f3 = (q[0] + q[1]) + (q[2] + q[3]);
    out[0] = f0 + f1 * delta;
    out[1] = f1 + f2 * delta;
    out[2] = f2 + f3 * delta;
}

/* The times of a regular grid as the host computes them (t0 + i h, and t_{i+1} - t_i as the step)
 * differ from the grid by a few ulp of t: a step within 8 ulp of the recurrence's step size, from
 * within 8 ulp of where it was, continues the recurrence (and its value is carried the rest of the
 * way by sums' first-order term); anything else seeds it again. */
static double ulps8(double t) { return 8.0 * (nextafter(fabs(t), INFINITY) - fabs(t)); }
static int same_step(double H, double step, double t) { return fabs(H - step) <= ulps8(t); }

/* The irregular sea at t, the end of a step of H, into zr_next/zi_next (not committed); returns
 * whether it reseeded. */
static int irregular_next(SeaKernel *k, double t, double H, double out[3]) {
    int follows = k->seeded && same_step(H, k->step, t) && k->steps < k->reseed_every &&
                  fabs(t - (k->last_time + H)) <= ulps8(t);
    double delta = 0.0;
    if (follows) {
        rotate(k, k->zr, k->zi, k->zr_next, k->zi_next);
        delta = (t - k->seed_time) - (double)(k->steps + 1) * k->step;
    } else {
        seed_at(k, t, k->zr_next, k->zi_next);
    }
    double f[3];
    sums(k, k->zr_next, k->zi_next, delta, f);
    ramped(t, k->ramp_time, f[0], f[1], f[2], out);
    out[0] = k->offset + out[0];
    return !follows;
}

static void commit(SeaKernel *k, double t, double H, int reseeded) {
    double *r = k->zr, *i = k->zi;
    k->zr = k->zr_next, k->zi = k->zi_next;
    k->zr_next = r, k->zi_next = i;
    if (reseeded) {
        k->seed_time = t;
        k->steps = 0;
        if (!k->seeded || !same_step(H, k->step, t)) rotation(k, H);
    } else {
        k->steps += 1;
    }
    k->seeded = 1;
    k->last_time = t;
}

/* ---------------------------------------------------------------------------------- entries */
/* The signal at the end t + h of a step from t (SeaWave.step): 1 and the kernel advanced. */
EXPORT int rockiso_sea_step(SeaKernel *k, double t, double h, double out[3]) {
    double end = t + h;
    if (k->mode == HARMONIC) {
        harmonic(k, end, out);
    } else if (k->mode == CHIRP) {
        chirp(k, end, out);
    } else {
        commit(k, end, h, irregular_next(k, end, h, out));
    }
    return 1;
}

/* The thin path's step (native_fast.c): the outputs checked within their limits first, then
 * written as the slave writes them; 0 and nothing changed where one would leave its limit. */
EXPORT int rockiso_sea_fast_step(void *kernel, double *values, const double *limits, double t, double h) {
    SeaKernel *k = kernel;
    double out[3], end = t + h;
    int reseeded = 0;
    if (k->mode == HARMONIC) harmonic(k, end, out);
    else if (k->mode == CHIRP) chirp(k, end, out);
    else reseeded = irregular_next(k, end, h, out);
    for (int i = 0; i < 3; i++) {
        double lim = limits[k->vr_out[i]];
        if (!(-lim <= out[i] && out[i] <= lim)) return 0;
    }
    if (k->mode == IRREGULAR) commit(k, end, h, reseeded);
    for (int i = 0; i < 3; i++) values[k->vr_out[i]] = out[i];
    return 1;
}

/* The phasors rebuilt from a state's (seed time, steps, step size), as the steps since the seed
 * made them; the signal at the last point into out. */
EXPORT void rockiso_sea_rebuild(SeaKernel *k, double seed_time, int64_t steps, double step, double last_time,
                                double out[3]) {
    rotation(k, step);
    seed_at(k, seed_time, k->zr, k->zi);
    for (int64_t s = 0; s < steps; s++) {
        rotate(k, k->zr, k->zi, k->zr_next, k->zi_next);
        double *r = k->zr, *i = k->zi;
        k->zr = k->zr_next, k->zi = k->zi_next;
        k->zr_next = r, k->zi_next = i;
    }
    k->seed_time = seed_time, k->steps = steps, k->last_time = last_time;
    k->seeded = 1;
    double f[3];
    sums(k, k->zr, k->zi, steps ? (last_time - seed_time) - (double)steps * step : 0.0, f);
    ramped(last_time, k->ramp_time, f[0], f[1], f[2], out);
    out[0] = k->offset + out[0];
}

/* The harmonic's or the chirp's value at t (the irregular sea's is the model's). */
EXPORT void rockiso_sea_closed_form(const SeaKernel *k, double t, double out[3]) {
    if (k->mode == HARMONIC) harmonic(k, t, out);
    else chirp(k, t, out);
}

EXPORT void rockiso_sea_layout(int64_t out[4]) {
    out[0] = (int64_t)sizeof(SeaKernel);
    out[1] = (int64_t)offsetof(SeaKernel, w);
    out[2] = (int64_t)offsetof(SeaKernel, seed_time);
    out[3] = (int64_t)offsetof(SeaKernel, vr_out);
}
