/* The isolator's communication step, compiled: IsolatorStepper.step of models/qzs_stepper.py (the
 * sample history, the base-motion quintic, dopri5 with its controller, dense output and contact
 * events, rk4, the checks) over the accelerations of models/qzs_dynamics.py (FullMechanism,
 * ReducedModel, the end stop's modes), transcribed operation for operation so that a step gives
 * the Python step's numbers to the bit (tests/test_compiled_step.py compares them over randomised
 * parameters, inputs, steps, tolerances, friction, stops and restored states).
 *
 * The Python models stay the reference and the one definition of every parameter: this file
 * holds no parameter, only the derived numbers fmu_src/compiled_isolator.py copies from the
 * model objects into QzsKernel. Compiled with the FMU's native loader (rockiso.native_loader),
 * with -ffp-contract=off (no fused multiply-add: Python rounds every operation).
 *
 * Where the Python step raises (a math domain error, a division by zero, an overflow in ceil) or
 * fails (its `failure` messages), this one returns 0 and leaves the state as it was: the caller
 * runs the Python step from the same state, which fails the same way and says why in its words.
 */
#include <math.h>
#include <setjmp.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))
#define N_SAMPLES 6
#define DOPRI5 1
#define RK4 2

/* IsolatorStepper.get_state's numbers (the counters as whole numbers) */
typedef struct {
    int64_t n;
    double ht[N_SAMPLES], hth[N_SAMPLES], hthd[N_SAMPLES], hthdd[N_SAMPLES];
    double ts, phis, phids, h, phi, phi_dot, phi_ddot, theta;
    int64_t settled_mode, settled_contacts;
    double settled_time;
    int64_t mode, contacts;
    double time;
} QzsState;

/* Mirrored field for field by fmu_src/compiled_isolator.py (QzsKernel); rockiso_qzs_layout checks it. */
typedef struct {
    int32_t kind;         /* 1 FullMechanism, 2 ReducedModel */
    int32_t exact_torque; /* ReducedModel: the exact spring torque, else the polynomial */
    int32_t stop_law;     /* 0 none, 1 linear, 2 Hunt-Crossley */
    int32_t use_rate_inputs;
    int32_t integrator; /* DOP5 or RK4 */
    int32_t n_full;     /* samples for the polynomial's full degree: 2 with rate inputs, else 6 */
    /* the model's derived numbers (qzs_dynamics: the attributes of the same names) */
    double inv_I, Ca, Cb, gS, gSx, len2_const, len2_cos, arm, k_arm, l5, c, c_t, c_p, c_p_l4sq, T_f, inv_rate;
    double lambda1, lambda2, lambda3;
    double limit, k_s, c_s, lam; /* EndStop: psi_limit, k, c, 3/2 alpha k */
    /* StepperSettings and the stepper's constants */
    double rtol, atol, max_substep;
    double max_angle, max_rate, max_acceleration; /* validation's motion limits */
    double max_steps, max_internal_steps, graze_step;
    QzsState state;
    uint32_t vr_in[3];  /* theta, theta_dot, theta_ddot */
    uint32_t vr_out[6]; /* phi, phi_dot, phi_ddot, psi, stop_time, stop_contacts */
    int64_t nfev;       /* evaluations of the acceleration (a diagnostic, as IsolatorStepper.nfev) */
} QzsKernel;

typedef struct { /* one step's context: where the Python step would have raised */
    const QzsKernel *k;
    jmp_buf fail;
    int64_t nfev;
} Ctx;

static void fail(Ctx *x) { longjmp(x->fail, 1); }

/* Python's float operations that raise where C returns inf or NaN */
static double py_div(Ctx *x, double a, double b) {
    if (b == 0.0) fail(x); /* ZeroDivisionError */
    return a / b;
}
static double py_sin(Ctx *x, double a) {
    if (isinf(a)) fail(x); /* ValueError: math domain error */
    return sin(a);
}
static double py_cos(Ctx *x, double a) {
    if (isinf(a)) fail(x);
    return cos(a);
}
static double py_sqrt(Ctx *x, double a) {
    if (a < 0.0) fail(x);
    return sqrt(a);
}
static double py_ceil(Ctx *x, double a) {
    if (!isfinite(a)) fail(x); /* OverflowError, ValueError */
    return ceil(a);
}
/* min(a, b) and max(a, b) as Python evaluates them (NaN included) */
static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }

/* ------------------------------------------------------------------------------ the models */
static double acc_full(Ctx *x, double phi, double phi_dot, double theta, double theta_dot, double theta_ddot) {
    const QzsKernel *k = x->k;
    double psi = phi - theta;
    double psi_dot = phi_dot - theta_dot;
    double s = py_sin(x, psi);
    double co = py_cos(x, psi);
    double ls = py_sqrt(x, k->len2_const + k->len2_cos * co);
    double dl = py_div(x, -k->arm * s, ls);
    double Q = py_div(x, k->k_arm * s * (k->l5 - ls), ls) + k->gS * py_sin(x, phi);
    if (k->gSx != 0.0) Q += k->gSx * py_cos(x, phi);
    Q += (k->c * dl * dl + k->c_t) * psi_dot;
    if (k->c_p != 0.0) Q += k->c_p_l4sq * phi_dot + k->c_p * k->arm * co * theta_dot;
    if (k->T_f != 0.0) Q += k->T_f * tanh(psi_dot * k->inv_rate);
    double C = k->Ca * co + k->Cb * s;
    double dC = -k->Ca * s + k->Cb * co;
    return (dC * theta_dot * theta_dot - C * theta_ddot - Q) * k->inv_I;
}

static double acc_reduced(Ctx *x, double phi, double phi_dot, double theta, double theta_dot, double theta_ddot) {
    const QzsKernel *k = x->k;
    (void)theta_ddot;
    double psi = phi - theta;
    double psi_dot = phi_dot - theta_dot;
    double M;
    if (k->exact_torque) {
        double ls = py_sqrt(x, k->len2_const + k->len2_cos * py_cos(x, psi));
        M = py_div(x, k->k_arm * py_sin(x, psi) * (k->l5 - ls), ls);
    } else {
        double p2 = psi * psi;
        M = psi * p2 * (k->lambda1 + p2 * (k->lambda2 + p2 * k->lambda3));
    }
    double Q = M + k->c_t * psi_dot;
    if (k->c != 0.0) {
        double s = py_sin(x, psi);
        double ls = py_sqrt(x, k->len2_const + k->len2_cos * py_cos(x, psi));
        double dl = py_div(x, k->arm * s, ls);
        Q += k->c * dl * dl * psi_dot;
    }
    if (k->T_f != 0.0) Q += k->T_f * tanh(psi_dot * k->inv_rate);
    return -Q * k->inv_I;
}

/* EndStop.torque */
static double stop_torque(const QzsKernel *k, int64_t mode, double psi, double psi_dot) {
    double d = psi - (double)mode * k->limit;
    if (k->stop_law == 2) {
        double T = k->k_s * d + k->lam * d * ((double)mode * psi_dot);
        return T * (double)mode > 0.0 ? T : 0.0;
    }
    return k->k_s * d + k->c_s * psi_dot;
}

/* The acceleration of contact mode `mode` (acceleration_in), counted as an evaluation. */
static double acc_in(Ctx *x, int64_t mode, double phi, double phi_dot, double theta, double theta_dot,
                     double theta_ddot) {
    x->nfev++;
    double free = x->k->kind == 1 ? acc_full(x, phi, phi_dot, theta, theta_dot, theta_ddot)
                                  : acc_reduced(x, phi, phi_dot, theta, theta_dot, theta_ddot);
    if (!mode) return free;
    return free - stop_torque(x->k, mode, phi - theta, phi_dot - theta_dot) * x->k->inv_I;
}

static int64_t mode_of(const QzsKernel *k, double psi) { /* EndStop.mode */
    return psi > k->limit ? 1 : (psi < -k->limit ? -1 : 0);
}

/* model.acceleration: with an end stop, the mode decided by the state */
static double acc_state(Ctx *x, double phi, double phi_dot, double theta, double theta_dot, double theta_ddot) {
    int64_t mode = x->k->stop_law ? mode_of(x->k, phi - theta) : 0;
    return acc_in(x, mode, phi, phi_dot, theta, theta_dot, theta_ddot);
}

/* ------------------------------------------------------------------------------ base motion */
typedef struct {
    double c[N_SAMPLES];
} Poly;

static void base_at(const Poly *p, double s, double out[3]) { /* polynomial(c)(s) */
    const double *c = p->c;
    out[0] = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
    out[1] = c[1] + s * (2.0 * c[2] + s * (3.0 * c[3] + s * (4.0 * c[4] + s * 5.0 * c[5])));
    out[2] = 2.0 * c[2] + s * (6.0 * c[3] + s * (12.0 * c[4] + s * 20.0 * c[5]));
}

static double base_theta(const Poly *p, double s) {
    const double *c = p->c;
    return c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
}

static void hermite_quintic(Ctx *x, double u, double y0, double v0, double a0, double y1, double v1, double a1,
                            double *c) {
    double R0 = y1 - (y0 + u * (v0 + 0.5 * a0 * u));
    double R1 = (v1 - (v0 + a0 * u)) * u;
    double R2 = (a1 - a0) * u * u;
    double u3 = u * u * u;
    c[0] = y0;
    c[1] = v0;
    c[2] = 0.5 * a0;
    c[3] = py_div(x, 10.0 * R0 - 4.0 * R1 + 0.5 * R2, u3);
    c[4] = py_div(x, -15.0 * R0 + 7.0 * R1 - R2, u3 * u);
    c[5] = py_div(x, 6.0 * R0 - 3.0 * R1 + 0.5 * R2, u3 * u * u);
}

static void newton_quintic(Ctx *x, const double *xs, const double *y, int n, double *c) {
    double d[N_SAMPLES];
    for (int j = 0; j < n; j++) d[j] = y[j];
    for (int level = 1; level < n; level++)
        for (int j = n - 1; j > level - 1; j--) d[j] = py_div(x, d[j] - d[j - 1], xs[j] - xs[j - level]);
    for (int j = 0; j < N_SAMPLES; j++) c[j] = 0.0;
    c[0] = d[n - 1];
    double t0 = xs[0];
    for (int kk = n - 2; kk >= 0; kk--) {
        double xk = xs[kk] - t0;
        for (int j = n - 1 - kk; j > 0; j--) c[j] = c[j - 1] - xk * c[j];
        c[0] = d[kk] - xk * c[0];
    }
}

/* ---------------------------------------------------------------------------- the end stop */
typedef struct { /* ContactTracker */
    int64_t mode, contacts;
    double time;
    int has_dense;
    int64_t dense_mode, dense_contacts;
    double dense_time;
} Tracker;

static double gap_of(const QzsKernel *k, int64_t mode, double psi) {
    if (!mode) return k->limit - fabs(psi);
    return (double)mode * psi - k->limit;
}

static void tracker_switch(Tracker *t, double psi) {
    if (t->mode) {
        t->mode = 0;
    } else {
        t->mode = psi > 0.0 ? 1 : -1;
        t->contacts += 1;
    }
}

static void tracker_substep(const QzsKernel *k, Tracker *t, double h, double psi) {
    int64_t m = mode_of(k, psi);
    t->time += 0.5 * h * (double)((t->mode != 0) + (m != 0));
    if (m && !t->mode) t->contacts += 1;
    t->mode = m;
}

static void tracker_dense_here(Tracker *t) {
    t->has_dense = 1;
    t->dense_mode = t->mode;
    t->dense_contacts = t->contacts;
    t->dense_time = t->time;
}

/* ---------------------------------------------------------------------------- Dormand-Prince */
#define C2 (1.0 / 5.0)
#define C3 (3.0 / 10.0)
#define C4 (4.0 / 5.0)
#define C5 (8.0 / 9.0)
#define A21 (1.0 / 5.0)
#define A31 (3.0 / 40.0)
#define A32 (9.0 / 40.0)
#define A41 (44.0 / 45.0)
#define A42 (-56.0 / 15.0)
#define A43 (32.0 / 9.0)
#define A51 (19372.0 / 6561.0)
#define A52 (-25360.0 / 2187.0)
#define A53 (64448.0 / 6561.0)
#define A54 (-212.0 / 729.0)
#define A61 (9017.0 / 3168.0)
#define A62 (-355.0 / 33.0)
#define A63 (46732.0 / 5247.0)
#define A64 (49.0 / 176.0)
#define A65 (-5103.0 / 18656.0)
#define B1 (35.0 / 384.0)
#define B3 (500.0 / 1113.0)
#define B4 (125.0 / 192.0)
#define B5 (-2187.0 / 6784.0)
#define B6 (11.0 / 84.0)
#define E1 (-71.0 / 57600.0)
#define E3 (71.0 / 16695.0)
#define E4 (-71.0 / 1920.0)
#define E5 (17253.0 / 339200.0)
#define E6 (-22.0 / 525.0)
#define E7 (1.0 / 40.0)
#define SAFETY 0.9
#define MIN_FACTOR 0.2
#define MAX_FACTOR 10.0

/* _PT: the dense output's coefficients by power of x (rows), of k1, k3..k7 (columns) */
static const double PT[4][6] = {
    {1.0, 0.0, 0.0, 0.0, 0.0, 0.0},
    {-8048581381.0 / 2820520608.0, 131558114200.0 / 32700410799.0, -1754552775.0 / 470086768.0,
     127303824393.0 / 49829197408.0, -282668133.0 / 205662961.0, 40617522.0 / 29380423.0},
    {8663915743.0 / 2820520608.0, -68118460800.0 / 10900136933.0, 14199869525.0 / 1410260304.0,
     -318862633887.0 / 49829197408.0, 2019193451.0 / 616988883.0, -110615467.0 / 29380423.0},
    {-12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0, -10690763975.0 / 1880347072.0,
     701980252875.0 / 199316789632.0, -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0},
};

static double rms2(double a, double b) { return sqrt(0.5 * (a * a + b * b)); }

/* the dense output's polynomial in x of one component, from the stages K = (k1, k3..k7) */
static double dense_of(double y, double hs, double xx, const double K[6]) {
    double q[4];
    for (int j = 0; j < 4; j++)
        q[j] = PT[j][0] * K[0] + PT[j][1] * K[1] + PT[j][2] * K[2] + PT[j][3] * K[3] + PT[j][4] * K[4] +
               PT[j][5] * K[5];
    return y + hs * xx * (q[0] + xx * (q[1] + xx * (q[2] + xx * q[3])));
}

typedef struct { /* what _contact_event reads */
    const Poly *base;
    double s, hs, phi, phi_dot, x_new;
    const double *V, *A;
    int64_t mode;
} Event;

static double event_gap(const QzsKernel *k, const Event *e, double xx) {
    if (xx == 1.0) return gap_of(k, e->mode, e->x_new - base_theta(e->base, e->s + e->hs));
    return gap_of(k, e->mode, dense_of(e->phi, e->hs, xx, e->V) - base_theta(e->base, e->s + xx * e->hs));
}

/* _contact_event: 0 (None), 1 with *at = inf or the event's time */
static int contact_event(Ctx *x, const Event *e, double *at) {
    const QzsKernel *k = x->k;
    double b, gb;
    double g1 = event_gap(k, e, 1.0);
    if (g1 >= 0.0) {
        double gm = event_gap(k, e, 0.5);
        if (gm >= 0.0) return 0;
        b = 0.5, gb = gm;
    } else {
        b = 1.0, gb = g1;
    }
    double a = 0.0, ga = gap_of(k, e->mode, e->phi - base_theta(e->base, e->s));
    if (ga <= 0.0) {
        *at = INFINITY;
        return 1;
    }
    int side = 0;
    for (int i = 0; i < 200; i++) {
        if (b - a <= 1e-13) break;
        double xx = py_div(x, a * gb - b * ga, gb - ga);
        if (!(a < xx && xx < b)) xx = 0.5 * (a + b);
        double gx = event_gap(k, e, xx);
        if (gx < 0.0) {
            b = xx, gb = gx;
            if (side == -1) ga *= 0.5;
            side = -1;
        } else {
            a = xx, ga = gx;
            if (side == 1) gb *= 0.5;
            side = 1;
        }
    }
    *at = e->s + b * e->hs;
    return 1;
}

static double initial_step(Ctx *x, int64_t mode, const Poly *base, double s0, double length, double phi,
                           double phi_dot, double a0, double rtol, double atol, double max_step) {
    double sx = atol + fabs(phi) * rtol;
    double sv = atol + fabs(phi_dot) * rtol;
    double d0 = rms2(phi / sx, phi_dot / sv);
    double d1 = rms2(phi_dot / sx, a0 / sv);
    double h0 = d0 < 1e-5 || d1 < 1e-5 ? 1e-6 : 0.01 * d0 / d1;
    h0 = py_min(h0, length);
    double v1 = phi_dot + h0 * a0;
    double b[3];
    base_at(base, s0 + h0, b);
    double a1 = acc_in(x, mode, phi + h0 * phi_dot, v1, b[0], b[1], b[2]);
    double d2 = py_div(x, rms2((v1 - phi_dot) / sx, (a1 - a0) / sv), h0);
    double h1;
    if (d1 <= 1e-15 && d2 <= 1e-15)
        h1 = py_max(1e-6, h0 * 1e-3);
    else
        h1 = pow(py_div(x, 0.01, py_max(d1, d2)), 0.2);
    return py_min(py_min(py_min(100.0 * h0, h1), length), max_step);
}

/* the acceleration of the integration: the contact mode's with a stop, else the model's */
#define ACC(phi_, v_, b_) acc_in(x, stop ? stop->mode : 0, phi_, v_, (b_)[0], (b_)[1], (b_)[2])

typedef struct {
    double phi, phi_dot, a, h;
    int has_dense;
    double dense_phi, dense_phi_dot;
} Dopri;

/* dopri5 from s0 to s1 with s_dense = 0 (IsolatorStepper.step's call); 0 where it raises
 * IntegrationError. */
static int dopri5(Ctx *x, const Poly *base, double s0, double s1, double phi, double phi_dot, double h,
                  Tracker *stop, Dopri *out) {
    const QzsKernel *k = x->k;
    double rtol = k->rtol, atol = k->atol, max_step = k->max_substep;
    double bb[3], bm[3];
    base_at(base, s0, bb);
    double a0 = ACC(phi, phi_dot, bb);
    if (!(h > 0.0)) h = initial_step(x, stop ? stop->mode : 0, base, s0, s1 - s0, phi, phi_dot, a0, rtol, atol, max_step);
    out->has_dense = 0;
    int want_dense = 1;
    double s_dense = 0.0;
    if (s_dense <= s0) {
        out->has_dense = 1, out->dense_phi = phi, out->dense_phi_dot = phi_dot;
        want_dense = 0;
        if (stop) tracker_dense_here(stop);
    }
    double s = s0;
    double steps = 0;
    double switched_at = NAN;
    double factor = 1.0, hs = 0.0, s_new = s0, x_new = phi, v_new = phi_dot, A7 = a0;
    int clipped = 0, landing = 0, sw = 0;
    double V[6], A[6];
    while (s < s1) {
        steps += 1;
        if (steps > k->max_internal_steps) return 0;
        double h_try = h < max_step ? h : max_step;
        double min_step = 10.0 * fabs(nextafter(s, INFINITY) - s);
        int rejected = 0;
        landing = sw = 0;
        for (;;) {
            if (h_try < min_step || !(h_try > 0.0)) return 0;
            s_new = s + h_try;
            clipped = s_new >= s1;
            if (clipped) {
                s_new = s1;
            } else if (want_dense && s < s_dense && s_dense < s_new) {
                s_new = s_dense;
                clipped = 1;
                landing = sw = 0;
            }
            hs = s_new - s;
            double V1 = phi_dot, A1 = a0;
            double V2 = phi_dot + hs * (A21 * A1);
            base_at(base, s + C2 * hs, bm);
            double A2 = ACC(phi + hs * (A21 * V1), V2, bm);
            double V3 = phi_dot + hs * (A31 * A1 + A32 * A2);
            base_at(base, s + C3 * hs, bm);
            double A3 = ACC(phi + hs * (A31 * V1 + A32 * V2), V3, bm);
            double V4 = phi_dot + hs * (A41 * A1 + A42 * A2 + A43 * A3);
            base_at(base, s + C4 * hs, bm);
            double A4 = ACC(phi + hs * (A41 * V1 + A42 * V2 + A43 * V3), V4, bm);
            double V5 = phi_dot + hs * (A51 * A1 + A52 * A2 + A53 * A3 + A54 * A4);
            base_at(base, s + C5 * hs, bm);
            double A5 = ACC(phi + hs * (A51 * V1 + A52 * V2 + A53 * V3 + A54 * V4), V5, bm);
            double V6 = phi_dot + hs * (A61 * A1 + A62 * A2 + A63 * A3 + A64 * A4 + A65 * A5);
            base_at(base, s_new, bm);
            double A6 = ACC(phi + hs * (A61 * V1 + A62 * V2 + A63 * V3 + A64 * V4 + A65 * V5), V6, bm);
            x_new = phi + hs * (B1 * V1 + B3 * V3 + B4 * V4 + B5 * V5 + B6 * V6);
            v_new = phi_dot + hs * (B1 * A1 + B3 * A3 + B4 * A4 + B5 * A5 + B6 * A6);
            double V7 = v_new;
            A7 = ACC(x_new, v_new, bm);
            double ex = hs * (E1 * V1 + E3 * V3 + E4 * V4 + E5 * V5 + E6 * V6 + E7 * V7);
            double ev = hs * (E1 * A1 + E3 * A3 + E4 * A4 + E5 * A5 + E6 * A6 + E7 * A7);
            double ax = fabs(phi), av = fabs(phi_dot), anx = fabs(x_new), anv = fabs(v_new);
            double err = rms2(ex / (atol + (ax > anx ? ax : anx) * rtol), ev / (atol + (av > anv ? av : anv) * rtol));
            V[0] = V1, V[1] = V3, V[2] = V4, V[3] = V5, V[4] = V6, V[5] = V7;
            A[0] = A1, A[1] = A3, A[2] = A4, A[3] = A5, A[4] = A6, A[5] = A7;
            if (err < 1.0) {
                if (stop && !landing) {
                    Event e = {base, s, hs, phi, phi_dot, x_new, V, A, stop->mode};
                    double event;
                    if (contact_event(x, &e, &event)) {
                        if (event == INFINITY || event - s <= min_step) {
                            if (switched_at != s) { /* the event is here: switch, then step */
                                switched_at = s;
                                tracker_switch(stop, phi - base_theta(base, s));
                                base_at(base, s, bb);
                                a0 = ACC(phi, phi_dot, bb);
                                continue;
                            }
                            if (hs > k->graze_step) { /* a graze at the limit itself */
                                h_try = 0.5 * hs;
                                continue;
                            }
                            sw = 1;
                        } else {
                            h_try = event - s;
                            landing = sw = 1;
                            continue;
                        }
                    }
                }
                factor = err == 0.0 ? MAX_FACTOR : py_min(MAX_FACTOR, SAFETY * pow(err, -0.2));
                if (rejected) factor = py_min(1.0, factor);
                break;
            }
            if (!isfinite(err)) return 0;
            h_try = hs * py_max(MIN_FACTOR, SAFETY * pow(err, -0.2));
            rejected = 1;
            landing = sw = 0;
        }
        if (stop) {
            int64_t bm_ = stop->mode, bc = stop->contacts;
            double bt = stop->time;
            if (stop->mode) stop->time += hs;
            if (sw) tracker_switch(stop, x_new - base_theta(base, s_new));
            if (want_dense && s_dense <= s_new) {
                if (s_dense == s_new) {
                    tracker_dense_here(stop);
                } else {
                    stop->has_dense = 1;
                    stop->dense_mode = bm_, stop->dense_contacts = bc;
                    stop->dense_time = bt + (bm_ ? s_dense - s : 0.0);
                }
            }
        }
        if (want_dense && s_dense <= s_new) {
            out->has_dense = 1;
            if (s_dense == s_new) {
                out->dense_phi = x_new, out->dense_phi_dot = v_new;
            } else {
                double xx = (s_dense - s) / hs;
                out->dense_phi = dense_of(phi, hs, xx, V);
                out->dense_phi_dot = dense_of(phi_dot, hs, xx, A);
            }
            want_dense = 0;
        }
        double h_new = hs * factor;
        h = !(clipped || landing) || h_new > h ? h_new : h;
        phi = x_new, phi_dot = v_new, a0 = A7;
        s = s_new;
        if (sw) {
            base_at(base, s, bb);
            a0 = ACC(phi, phi_dot, bb);
        }
    }
    out->phi = phi, out->phi_dot = phi_dot, out->a = a0;
    out->h = h < max_step ? h : max_step;
    return 1;
}

/* ---------------------------------------------------------------------------------- RK4 */
static int rk4(Ctx *x, const Poly *base, double s0, double s1, double *phi_io, double *phi_dot_io, Tracker *stop) {
    const QzsKernel *k = x->k;
    double n_sub = py_max(1.0, py_ceil(x, (s1 - s0) / k->max_substep - 1e-9));
    if (n_sub > k->max_internal_steps) return 0;
    double h = (s1 - s0) / n_sub;
    double hh = 0.5 * h;
    double h6 = h / 6.0;
    double phi = *phi_io, phi_dot = *phi_dot_io;
    double b[3], m[3], e[3];
    base_at(base, s0, b);
    for (double i = 0; i < n_sub; i++) {
        base_at(base, s0 + (i + 0.5) * h, m);
        base_at(base, s0 + (i + 1) * h, e);
        double k1 = acc_state(x, phi, phi_dot, b[0], b[1], b[2]);
        double v2 = phi_dot + hh * k1;
        double k2 = acc_state(x, phi + hh * phi_dot, v2, m[0], m[1], m[2]);
        double v3 = phi_dot + hh * k2;
        double k3 = acc_state(x, phi + hh * v2, v3, m[0], m[1], m[2]);
        double v4 = phi_dot + h * k3;
        double k4 = acc_state(x, phi + h * v3, v4, e[0], e[1], e[2]);
        double phi_next = phi + h6 * (phi_dot + 2.0 * (v2 + v3) + v4);
        phi_dot = phi_dot + h6 * (k1 + 2.0 * (k2 + k3) + k4);
        phi = phi_next;
        memcpy(b, e, sizeof b);
        if (stop) tracker_substep(k, stop, h, phi - e[0]);
    }
    *phi_io = phi, *phi_dot_io = phi_dot;
    return 1;
}

/* ------------------------------------------------------------------------------ the stepper */
/* _history_with: the samples with (t, theta...) the newest, into `next` */
static void history_with(const QzsState *st, QzsState *next, double t, double th, double thd, double thdd) {
    double *lists[4] = {next->ht, next->hth, next->hthd, next->hthdd};
    const double *old[4] = {st->ht, st->hth, st->hthd, st->hthdd};
    double work[4][N_SAMPLES];
    int64_t n = st->n;
    double tol = 1e-12 * py_max(1.0, fabs(t));
    for (int i = 0; i < 4; i++) memcpy(work[i], old[i], sizeof work[i]);
    if (n && t <= st->ht[0] + tol) {
        if (t < st->ht[0] - tol) { /* the host went back in time without restoring a state */
            n = 0;
            memset(work, 0, sizeof work);
        } else { /* the same communication point again: replace its sample */
            n -= 1;
            for (int i = 0; i < 4; i++) {
                double first = work[i][0];
                memmove(work[i], work[i] + 1, (N_SAMPLES - 1) * sizeof(double));
                work[i][N_SAMPLES - 1] = first;
            }
        }
    }
    const double v[4] = {t, th, thd, thdd};
    for (int i = 0; i < 4; i++) {
        lists[i][0] = v[i];
        memcpy(lists[i] + 1, work[i], (N_SAMPLES - 1) * sizeof(double));
    }
    next->n = n + 1 < N_SAMPLES ? n + 1 : N_SAMPLES;
}

static void coefficients(Ctx *x, const QzsState *st, Poly *p) {
    const QzsKernel *k = x->k;
    if (k->use_rate_inputs) {
        if (st->n < 2) {
            p->c[0] = st->hth[0], p->c[1] = st->hthd[0], p->c[2] = 0.5 * st->hthdd[0];
            p->c[3] = p->c[4] = p->c[5] = 0.0;
            return;
        }
        hermite_quintic(x, st->ht[1] - st->ht[0], st->hth[0], st->hthd[0], st->hthdd[0], st->hth[1], st->hthd[1],
                        st->hthdd[1], p->c);
        return;
    }
    newton_quintic(x, st->ht, st->hth, (int)st->n, p->c);
}

/* IsolatorStepper.step on `st` into `next`: 1, or 0 where the Python step returns False or raises. */
static int step_body(Ctx *x, const QzsState *st, QzsState *next, double t, double H, double theta,
                     double theta_dot, double theta_ddot) {
    const QzsKernel *k = x->k;
    double n_min = py_ceil(x, H / k->max_substep - 1e-9);
    if (n_min > k->max_steps) return 0;
    if (!k->use_rate_inputs) theta_dot = theta_ddot = 0.0;
    *next = *st;
    history_with(st, next, t, theta, theta_dot, theta_ddot);
    int64_t n = next->n;
    double ts, phis, phids;
    if (n == 1) {
        ts = t, phis = st->phi, phids = st->phi_dot;
    } else {
        ts = st->ts, phis = st->phis, phids = st->phids;
    }
    Poly base;
    coefficients(x, next, &base);
    double s_settled = ts - t;
    double h = st->h;
    Tracker tracker, *stop = NULL;
    if (k->stop_law) {
        memset(&tracker, 0, sizeof tracker);
        if (n > 1) {
            tracker.mode = st->settled_mode, tracker.contacts = st->settled_contacts, tracker.time = st->settled_time;
        } else {
            tracker.mode = st->mode, tracker.contacts = st->contacts, tracker.time = st->time;
        }
        stop = &tracker;
    }
    double phi, phi_dot, phi_ddot, phi_t, phi_dot_t;
    if (k->integrator == DOPRI5) {
        Dopri d;
        if (!dopri5(x, &base, s_settled, H, phis, phids, h, stop, &d)) return 0;
        phi = d.phi, phi_dot = d.phi_dot, phi_ddot = d.a, h = d.h;
        phi_t = d.has_dense ? d.dense_phi : NAN;
        phi_dot_t = d.has_dense ? d.dense_phi_dot : NAN;
    } else {
        phi = phis, phi_dot = phids;
        if (s_settled < 0.0 && !rk4(x, &base, s_settled, 0.0, &phi, &phi_dot, stop)) return 0;
        phi_t = phi, phi_dot_t = phi_dot;
        if (stop) tracker_dense_here(stop);
        if (!rk4(x, &base, 0.0, H, &phi, &phi_dot, stop)) return 0;
        double b[3];
        base_at(&base, H, b);
        phi_ddot = acc_state(x, phi, phi_dot, b[0], b[1], b[2]);
    }
    if (!(isfinite(phi) && isfinite(phi_dot) && isfinite(phi_ddot) && isfinite(phi_t) && isfinite(phi_dot_t)))
        return 0;
    double theta_end = base_theta(&base, H);
    if (!(fabs(phi) <= k->max_angle && fabs(phi_t) <= k->max_angle && fabs(theta_end) <= k->max_angle &&
          fabs(phi_dot) <= k->max_rate && fabs(phi_dot_t) <= k->max_rate && fabs(phi_ddot) <= k->max_acceleration))
        return 0;
    if (n >= k->n_full) { /* the polynomial had its full degree: the state at t is final */
        next->ts = t, next->phis = phi_t, next->phids = phi_dot_t;
        if (stop) {
            next->settled_mode = stop->dense_mode, next->settled_contacts = stop->dense_contacts;
            next->settled_time = stop->dense_time;
        }
    } else {
        next->ts = ts, next->phis = phis, next->phids = phids;
        if (stop && n == 1) {
            next->settled_mode = st->mode, next->settled_contacts = st->contacts, next->settled_time = st->time;
        }
    }
    if (stop) next->mode = stop->mode, next->contacts = stop->contacts, next->time = stop->time;
    next->h = h;
    next->phi = phi, next->phi_dot = phi_dot, next->phi_ddot = phi_ddot;
    next->theta = theta_end;
    return 1;
}

static int step(const QzsKernel *k, const QzsState *st, QzsState *next, double t, double H, double theta,
                double theta_dot, double theta_ddot, int64_t *nfev) {
    Ctx x;
    x.k = k;
    x.nfev = 0;
    if (setjmp(x.fail)) return 0;
    if (!step_body(&x, st, next, t, H, theta, theta_dot, theta_ddot)) return 0;
    *nfev += x.nfev;
    return 1;
}

/* ---------------------------------------------------------------------------------- entries */
/* One step of the kernel's state (IsolatorStepper.step): 1 and the state advanced, or 0 and the
 * state as it was. */
EXPORT int rockiso_qzs_step(QzsKernel *k, double t, double H, double theta, double theta_dot, double theta_ddot) {
    QzsState next;
    int64_t nfev = 0;
    if (!step(k, &k->state, &next, t, H, theta, theta_dot, theta_ddot, &nfev)) return 0;
    k->state = next;
    k->nfev += nfev;
    return 1;
}

/* The thin path's step (native_fast.c): the inputs read from `values` (by value reference), the
 * outputs written there as QzsIsolator._set_outputs writes them, each checked within its limit
 * first; 0 and nothing changed where the step fails or an output would leave its limit. */
EXPORT int rockiso_qzs_fast_step(void *kernel, double *values, const double *limits, double t, double H) {
    QzsKernel *k = kernel;
    QzsState next;
    int64_t nfev = 0;
    if (!step(k, &k->state, &next, t, H, values[k->vr_in[0]], values[k->vr_in[1]], values[k->vr_in[2]], &nfev))
        return 0;
    double out[6] = {next.phi, next.phi_dot, next.phi_ddot, next.phi - next.theta, next.time, (double)next.contacts};
    for (int i = 0; i < 6; i++) {
        double lim = limits[k->vr_out[i]];
        if (!(-lim <= out[i] && out[i] <= lim)) return 0;
    }
    k->state = next;
    k->nfev += nfev;
    for (int i = 0; i < 6; i++) values[k->vr_out[i]] = out[i];
    return 1;
}

/* sizeof QzsKernel and the offsets of its state and its last field, for the ctypes mirror's check */
EXPORT void rockiso_qzs_layout(int64_t out[4]) {
    out[0] = (int64_t)sizeof(QzsKernel);
    out[1] = (int64_t)offsetof(QzsKernel, state);
    out[2] = (int64_t)offsetof(QzsKernel, vr_in);
    out[3] = (int64_t)offsetof(QzsKernel, nfev);
}
