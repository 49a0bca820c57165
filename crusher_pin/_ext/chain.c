/* The digital controller's step (crusher_chain.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bed.h"
#include "crusher_chain.h"
#include "css.h"
#include "lagrange.h"
#include "laws.h"
#include "stage.h"
#include "supervise.h"

#define CHAIN_PI 3.14159265358979323846

typedef struct {
    int used;
    double rate, T;
    int law;
    double lawv[LAW_NPARAM_CTC];
    double kp, kd, limit;               /* ADRC */
    double model[LAGRANGE_NPARAM];
    Params p;
    double smin, smax;
    double traj[STAGE_NTRAJ];
    double offsets[6];
    int pose_input;
    int delay;
    double queue[CHAIN_MAX_DELAY][6];   /* commands in the delay line, oldest at head */
    double wqueue[CHAIN_MAX_DELAY][6];  /* the bed wrenches of those commands */
    int head, count;
    int n;                              /* observer states per coordinate */
    double Phi[CHAIN_MAX_STATES * CHAIN_MAX_STATES], Gamma[CHAIN_MAX_STATES];
    double L[CHAIN_MAX_STATES], fvec[CHAIN_MAX_STATES];
    double z[CHAIN_MAX_STATES][6];
    double u[6];                        /* the known acceleration of the applied command */
    double *bed;                        /* allocated with the controller, or NULL */
    int has_bed;
    double ramp, lead;
    double X[6], Xd[6], f[6], applied[6], w[6];
    long samples;
    double screened[6];                 /* the readings the last step's estimator used */
    int has_est;                        /* the bed estimator: lambda, bounds, weights, state */
    double lam, lower, upper, W[6], theta, S, est_limit, est_start;
    int nrep;                           /* the harmonic compensator: harmonics (0: none) */
    double rep_omega, rep_lead, rep_limit, rep_start, rep_g[CHAIN_REP_HARMONICS][2];
    double rep_re[CHAIN_REP_HARMONICS][6], rep_im[CHAIN_REP_HARMONICS][6];
    int has_css;                        /* the CSS loop: settings, chamber, state */
    double css0, kz, cssgain, cssstart, csst[CHAIN_CSS_POINTS], cssv[CHAIN_CSS_POINTS];
    int ncss;
    double *chamber;                    /* allocated after the bed */
    double cssint, cssmeas, t_last;
    Sup *sup;                           /* the supervisor (allocated with it), or NULL */
} Chain;

static Chain *table[CHAIN_MAX_HANDLES];

static Chain *lookup(int handle) {
    if (handle < 1 || handle > CHAIN_MAX_HANDLES) return NULL;
    return table[handle - 1];
}

static int finite6(const double *v) {
    for (int i = 0; i < 6; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static int finite_n(const double *v, long n) {
    for (long i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

/* x = A^-1 b for a 6x6 row-major A (copied) */
static int solve6(const double *A, const double *b, double *x) {
    double LU[36];
    memcpy(LU, A, sizeof LU);
    memcpy(x, b, 6 * sizeof(double));
    return solve_small(6, 1, LU, x);
}

/* y = J^T x and the solve J^T x = y, J row-major 6x6 */
static void transpose6(const double *J, double *JT) {
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) JT[6 * i + j] = J[6 * j + i];
}

static double feed(const Chain *c, double t) {
    if (t >= c->ramp) return 1.0;
    return 0.5 * (1.0 - cos(CHAIN_PI * (t > 0.0 ? t : 0.0) / c->ramp));
}

/* the CSS setpoint at t and its rate (css_loop.py CSSSetpoint: numpy.interp's formula) */
static void setpoint(const Chain *c, double t, double *s, double *ds) {
    int n = c->ncss;
    *ds = 0.0;
    if (t <= c->csst[0]) { *s = c->cssv[0]; if (n > 1 && t == c->csst[0]) goto rate; return; }
    if (t >= c->csst[n - 1]) { *s = c->cssv[n - 1]; return; }
rate:;
    int lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (c->csst[mid] <= t) lo = mid; else hi = mid;
    }
    double slope = (c->cssv[hi] - c->cssv[lo]) / (c->csst[hi] - c->csst[lo]);
    *s = slope * (t - c->csst[lo]) + c->cssv[lo];
    *ds = slope;
}

/* the CSS loop's height offset and its rate at t (CSSLoop.offset) */
static void css_offset(const Chain *c, double t, double *dz, double *dzd) {
    double s, ds;
    if (t < c->cssstart) { /* blended in with the soft start */
        setpoint(c, c->cssstart, &s, &ds);
        double a = CHAIN_PI * (t > 0.0 ? t : 0.0) / c->cssstart, ff = (s - c->css0) / c->kz;
        *dz = ff * (0.5 * (1.0 - cos(a))) + c->cssint;
        *dzd = ff * 0.5 * CHAIN_PI * sin(a) / c->cssstart;
        return;
    }
    setpoint(c, t, &s, &ds);
    *dz = (s - c->css0) / c->kz + c->cssint;
    *dzd = ds / c->kz;
}

/* the reference at t: the trajectory's, raised by the CSS loop, reshaped by the
 * supervisor's actions */
static void reference(const Chain *c, double t, double *ref) {
    stage_precession(c->traj, t, ref);
    if (c->has_css) {
        double dz, dzd;
        css_offset(c, t, &dz, &dzd);
        ref[2] += dz;
        ref[8] += dzd;
    }
    if (c->sup != NULL) sup_reference(c->sup, t, ref);
}

static void bed_wrench(const Chain *c, double t, double *w) {
    double ref[18];
    reference(c, t, ref);
    bed_load(c->bed, ref, ref + 6, w, NULL);
    double k = feed(c, t);
    if (k != 1.0)
        for (int i = 0; i < 6; i++) w[i] *= k;
}

/* the delay line: push the newest command (and its bed wrench), the one acting now out */
static void push(Chain *c, const double *cmd, const double *w, double *applied, double *w_now) {
    if (c->delay == 0) {
        memcpy(applied, cmd, 6 * sizeof(double));
        memcpy(w_now, w, 6 * sizeof(double));
        return;
    }
    if (c->count == 0) { /* the first command fills the line (no holding force) */
        for (int k = 0; k < c->delay; k++) memcpy(c->queue[k], cmd, 6 * sizeof(double));
        c->head = 0;
        c->count = c->delay;
    }
    memcpy(applied, c->queue[c->head], 6 * sizeof(double));
    memcpy(w_now, c->wqueue[c->head], 6 * sizeof(double));
    memcpy(c->queue[c->head], cmd, 6 * sizeof(double)); /* the newest takes the oldest's slot */
    memcpy(c->wqueue[c->head], w, 6 * sizeof(double));
    c->head = (c->head + 1) % c->delay;
}

/* u = M^-1 (J^T tau + w - cXd - G) */
static int known(const double *M, const double *cw, const double *G, const double *J,
                 const double *tau, const double *w, double *u) {
    double r[6];
    for (int i = 0; i < 6; i++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++) s += J[6 * j + i] * tau[j];
        r[i] = s + w[i] - cw[i] - G[i];
    }
    return solve6(M, r, u);
}

int crusher_chain_new(const crusher_chain_config *cfg) {
    if (cfg == NULL || cfg->law_vector == NULL || cfg->model == NULL || cfg->trajectory == NULL
        || cfg->offsets == NULL || cfg->Phi == NULL || cfg->Gamma == NULL || cfg->L == NULL
        || cfg->fvec == NULL || cfg->X0 == NULL || cfg->Xd0 == NULL)
        return CHAIN_E_ARGUMENT;
    int n = cfg->states;
    if (!(isfinite(cfg->rate) && cfg->rate > 0.0) || cfg->delay < 0
        || cfg->delay > CHAIN_MAX_DELAY || n < 3 || n > CHAIN_MAX_STATES
        || !(cfg->stroke_min < cfg->stroke_max) || cfg->law < CHAIN_LAW_CTC
        || cfg->law > CHAIN_LAW_ADRC
        || cfg->law_length != (cfg->law == CHAIN_LAW_CTC ? LAW_NPARAM_CTC
                               : cfg->law == CHAIN_LAW_ROBUST ? LAW_NPARAM_ROBUST : 3)
        || (cfg->bed != NULL && (cfg->bed_length < BED_HEADER || cfg->bed_length > CHAIN_MAX_BED
                                 || !(cfg->bed_ramp >= 0.0) || !isfinite(cfg->lead))))
        return CHAIN_E_ARGUMENT;
    if (!finite_n(cfg->law_vector, cfg->law_length) || !finite_n(cfg->model, LAGRANGE_NPARAM)
        || !finite_n(cfg->trajectory, STAGE_NTRAJ) || !finite6(cfg->offsets)
        || !finite_n(cfg->Phi, (long)n * n) || !finite_n(cfg->Gamma, n) || !finite_n(cfg->L, n)
        || !finite_n(cfg->fvec, n) || !finite6(cfg->X0) || !finite6(cfg->Xd0))
        return CHAIN_E_NONFINITE;
    if (cfg->bed != NULL && !finite_n(cfg->bed, cfg->bed_length)) return CHAIN_E_NONFINITE;
    if (cfg->bed != NULL && !bed_check(cfg->bed, cfg->bed_length)) return CHAIN_E_ARGUMENT;
    if (cfg->estimator != NULL) {
        const double *e = cfg->estimator;
        if (!finite_n(e, CHAIN_EST_LENGTH)) return CHAIN_E_NONFINITE;
        if (cfg->bed == NULL || !(e[0] > 0.0 && e[0] <= 1.0) || !(0.0 < e[1] && e[1] < 1.0
                                                                 && 1.0 < e[2]))
            return CHAIN_E_ARGUMENT;
        for (int i = 0; i < 6; i++)
            if (!(e[3 + i] >= 0.0)) return CHAIN_E_ARGUMENT;
        if (!(e[9] >= 0.0) || !(e[10] >= 0.0)) return CHAIN_E_ARGUMENT;
    }
    if (cfg->repetitive != NULL) {
        const double *q = cfg->repetitive;
        if (cfg->repetitive_length < 5 || cfg->bed == NULL) return CHAIN_E_ARGUMENT;
        if (!finite_n(q, cfg->repetitive_length)) return CHAIN_E_NONFINITE;
        double n = q[0];
        if (!(n >= 1 && n <= CHAIN_REP_HARMONICS && n == floor(n))
            || cfg->repetitive_length != 5 + 2 * (long)n || !(q[3] >= 0.0) || !(q[4] >= 0.0))
            return CHAIN_E_ARGUMENT;
    }
    if (cfg->css_loop != NULL) {
        const double *q = cfg->css_loop;
        if (cfg->css_loop_length < 5 || cfg->chamber == NULL
            || !css_check(cfg->chamber, cfg->chamber_length))
            return CHAIN_E_ARGUMENT;
        if (!finite_n(q, cfg->css_loop_length)) return CHAIN_E_NONFINITE;
        double n = q[4];
        if (!(n >= 1 && n <= CHAIN_CSS_POINTS && n == floor(n))
            || cfg->css_loop_length != 5 + 2 * (long)n || q[1] == 0.0
            || !(q[2] > 0.0 && q[2] < 2.0) || !(q[3] > 0.0))
            return CHAIN_E_ARGUMENT;
        for (long k = 1; k < (long)n; k++)
            if (!(q[5 + k] > q[4 + k])) return CHAIN_E_ARGUMENT;
    }
    if (cfg->supervisor != NULL && (cfg->supervisor_length < CHAIN_SUP_LENGTH(0)
                                    || cfg->supervisor_length > CHAIN_SUP_LENGTH(CHAIN_SUP_FACING)))
        return CHAIN_E_ARGUMENT;
    int slot = -1;
    for (int k = 0; k < CHAIN_MAX_HANDLES; k++)
        if (table[k] == NULL) { slot = k; break; }
    if (slot < 0) return CHAIN_E_FULL;
    long extra = (cfg->bed != NULL ? cfg->bed_length : 0)
                 + (cfg->css_loop != NULL ? cfg->chamber_length : 0);
    Chain *c = calloc(1, sizeof(Chain) + (size_t)extra * sizeof(double));
    if (c == NULL) return CHAIN_E_FULL;
    if (cfg->supervisor != NULL) {
        c->sup = calloc(1, sizeof(Sup));
        int st = c->sup == NULL ? CHAIN_E_FULL
                 : sup_init(c->sup, cfg->supervisor, cfg->supervisor_length, cfg->rate);
        if (st < 0) {
            if (c->sup != NULL) sup_release(c->sup);
            free(c->sup);
            free(c);
            return st;
        }
    }
    c->rate = cfg->rate;
    c->T = 1.0 / cfg->rate;
    c->law = cfg->law;
    if (c->law == CHAIN_LAW_ADRC) {
        c->kp = cfg->law_vector[0];
        c->kd = cfg->law_vector[1];
        c->limit = cfg->law_vector[2];
    } else {
        memcpy(c->lawv, cfg->law_vector, cfg->law_length * sizeof(double));
    }
    memcpy(c->model, cfg->model, sizeof c->model);
    lagrange_unpack(c->model, &c->p);
    c->smin = cfg->stroke_min;
    c->smax = cfg->stroke_max;
    memcpy(c->traj, cfg->trajectory, sizeof c->traj);
    memcpy(c->offsets, cfg->offsets, sizeof c->offsets);
    c->pose_input = cfg->pose_input != 0;
    c->delay = cfg->delay;
    c->n = n;
    memcpy(c->Phi, cfg->Phi, (size_t)n * n * sizeof(double));
    memcpy(c->Gamma, cfg->Gamma, n * sizeof(double));
    memcpy(c->L, cfg->L, n * sizeof(double));
    memcpy(c->fvec, cfg->fvec, n * sizeof(double));
    if (cfg->bed != NULL) {
        c->bed = (double *)(c + 1);
        memcpy(c->bed, cfg->bed, cfg->bed_length * sizeof(double));
        c->has_bed = 1;
        c->ramp = cfg->bed_ramp;
        c->lead = cfg->lead;
    }
    if (cfg->estimator != NULL) {
        c->has_est = 1;
        c->lam = cfg->estimator[0];
        c->lower = cfg->estimator[1];
        c->upper = cfg->estimator[2];
        memcpy(c->W, cfg->estimator + 3, sizeof c->W);
        c->est_limit = cfg->estimator[9];
        c->est_start = cfg->estimator[10];
    }
    c->theta = 1.0;
    c->cssmeas = NAN;
    if (cfg->repetitive != NULL) {
        const double *q = cfg->repetitive;
        c->nrep = (int)q[0];
        c->rep_omega = q[1];
        c->rep_lead = q[2];
        c->rep_limit = q[3];
        c->rep_start = q[4];
        for (int h = 0; h < c->nrep; h++) {
            c->rep_g[h][0] = q[5 + 2 * h];
            c->rep_g[h][1] = q[6 + 2 * h];
        }
    }
    if (cfg->css_loop != NULL) {
        const double *q = cfg->css_loop;
        c->has_css = 1;
        c->css0 = q[0];
        c->kz = q[1];
        c->cssgain = q[2];
        c->cssstart = q[3];
        c->ncss = (int)q[4];
        memcpy(c->csst, q + 5, (size_t)c->ncss * sizeof(double));
        memcpy(c->cssv, q + 5 + c->ncss, (size_t)c->ncss * sizeof(double));
        c->chamber = (double *)(c + 1) + (cfg->bed != NULL ? cfg->bed_length : 0);
        memcpy(c->chamber, cfg->chamber, (size_t)cfg->chamber_length * sizeof(double));
    }
    memcpy(c->X, cfg->X0, sizeof c->X);
    memcpy(c->Xd, cfg->Xd0, sizeof c->Xd);
    for (int i = 0; i < 6; i++) { /* the observer starts at the start state */
        c->z[0][i] = cfg->X0[i];
        c->z[1][i] = cfg->Xd0[i];
    }
    if (cfg->hold) { /* the holding force of the model at the start state fills the line */
        double M[36], cw[6], G[6], J[36], JT[36], tau[6], r[6], zero[6] = {0};
        lagrange_terms(&c->p, c->X, c->Xd, NULL, M, cw, G, J);
        transpose6(J, JT);
        for (int i = 0; i < 6; i++) r[i] = cw[i] + G[i];
        if (solve6(JT, r, tau) < 0 || known(M, cw, G, J, tau, zero, c->u) < 0) {
            if (c->sup != NULL) sup_release(c->sup);
            free(c->sup);
            free(c);
            return CHAIN_E_SINGULAR;
        }
        memcpy(c->applied, tau, sizeof tau);
        for (int k = 0; k < c->delay; k++) memcpy(c->queue[k], tau, sizeof tau);
        c->count = c->delay;
    }
    c->used = 1;
    table[slot] = c;
    return slot + 1;
}

/* Newton on l(X) = lm from the guess in X (overwritten); iterations or a negative status */
static int forward_kinematics(const Chain *c, const double *lm, double *X) {
    Pose st;
    double J[36], r[6], dx[6];
    for (int it = 0; it <= CHAIN_FK_MAX_ITER; it++) {
        lagrange_pose(&c->p, X, &st);
        double err = 0.0;
        for (int i = 0; i < 6; i++) {
            r[i] = st.l[i] - lm[i];
            if (fabs(r[i]) > err) err = fabs(r[i]);
        }
        if (err <= CHAIN_FK_TOLERANCE) return it;
        lagrange_jacobian(&st, J);
        if (solve6(J, r, dx) < 0) return CHAIN_E_SINGULAR;
        for (int i = 0; i < 6; i++) X[i] -= dx[i];
        if (!finite6(X)) return CHAIN_E_KINEMATICS;
    }
    return CHAIN_E_KINEMATICS;
}

int crusher_chain_step(int handle, double t, const double *readings, double *command) {
    Chain *c = lookup(handle);
    if (c == NULL) return CHAIN_E_HANDLE;
    if (readings == NULL || command == NULL) return CHAIN_E_ARGUMENT;
    /* with a supervisor a reading may be missing (NaN): it screens them */
    if (!isfinite(t) || ((c->sup == NULL || c->pose_input) && !finite6(readings)))
        return CHAIN_E_NONFINITE;
    double y[6], ref[18], screened[6];
    int iterations = 0;
    if (c->sup != NULL && !c->pose_input) {
        /* each reading against the leg readings of the one-sample prediction; the
         * reference's leg lengths for a frozen one */
        double ahead[6], now[18];
        Pose st;
        for (int i = 0; i < 6; i++) ahead[i] = c->X[i] + c->Xd[i] / c->rate;
        lagrange_pose(&c->p, ahead, &st);
        double predicted[6], legs[6], ref_legs[6];
        memcpy(legs, st.l, sizeof legs);
        for (int i = 0; i < 6; i++) predicted[i] = st.l[i] + c->offsets[i];
        reference(c, t, now);
        lagrange_pose(&c->p, now, &st);
        memcpy(ref_legs, st.l, sizeof ref_legs);
        sup_screen(c->sup, t, readings, predicted, legs, ref_legs, screened);
        if (!finite6(screened)) return CHAIN_E_NONFINITE; /* before it is armed */
        readings = screened;
    }
    memcpy(c->screened, readings, sizeof c->screened); /* (the record: a refused sample's too) */
    if (c->pose_input) {
        memcpy(y, readings, sizeof y);
    } else {
        double lm[6];
        for (int i = 0; i < 6; i++) {
            lm[i] = readings[i] - c->offsets[i];
            if (!(c->smin <= lm[i] && lm[i] <= c->smax)) return CHAIN_E_STROKE;
        }
        memcpy(y, c->X, sizeof y); /* warm start: the last estimate */
        iterations = forward_kinematics(c, lm, y);
        if (iterations < 0) return iterations;
    }
    /* the observer: predict with the last known input, correct with the measurement */
    int n = c->n;
    double z[CHAIN_MAX_STATES][6], X[6], Xd[6], f[6];
    for (int a = 0; a < n; a++)
        for (int i = 0; i < 6; i++) {
            double s = 0.0;
            for (int b = 0; b < n; b++) s += c->Phi[n * a + b] * c->z[b][i];
            z[a][i] = s + c->Gamma[a] * c->u[i];
        }
    for (int i = 0; i < 6; i++) {
        double e = y[i] - z[0][i];
        for (int a = 0; a < n; a++) z[a][i] += c->L[a] * e;
    }
    for (int i = 0; i < 6; i++) {
        double s = 0.0;
        for (int a = 0; a < n; a++) s += c->fvec[a] * z[a][i];
        X[i] = z[0][i];
        Xd[i] = z[1][i];
        f[i] = s;
    }
    /* the law, and the model terms at the estimate (one evaluation for everything: the law
     * and the observer's known input share the pose, M, G, J and C(X, Xd) Xd) */
    double M[36], cw[6], G[6], J[36], JT[36], tau[6], w[6] = {0}, w_now[6], u[6], fl[6];
    Pose pose;
    lagrange_pose(&c->p, X, &pose);
    lagrange_mass(&c->p, &pose, M);
    lagrange_gravity(&c->p, &pose, G);
    lagrange_jacobian(&pose, J);
    lagrange_quadratic(&c->p, &pose, Xd, cw);
    transpose6(J, JT);
    memcpy(fl, f, sizeof fl);
    double cssint = c->cssint, cssmeas = c->cssmeas; /* restored if the step fails */
    if (c->has_css) { /* the CSS loop's integrator on the CSS at the estimate */
        css_closed_side(c->chamber, 1, X, &c->cssmeas);
        if (t >= c->cssstart) {
            double s, ds;
            setpoint(c, t, &s, &ds);
            c->cssint += c->cssgain * (s - c->cssmeas) / c->kz;
        }
    }
    double Mf[6]; /* f as a generalized force: the supervisor's and the estimators' residual */
    for (int i = 0; i < 6; i++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++) s += M[6 * i + j] * f[j];
        Mf[i] = s;
    }
    if (c->sup != NULL) { /* f as leg forces, r = J^-T M f: a leg's fault, an overload */
        double res[6];
        if (solve6(JT, Mf, res) < 0) goto singular;
        sup_check(c->sup, t, res, Mf);
        sup_disturbance(c->sup, t, f, fl);
    }
    reference(c, t, ref); /* after the CSS loop's and the supervisor's actions */
    double theta = c->theta, S = c->S; /* the bed estimator: committed with the step */
    /* the harmonic compensator: C_h += g_h e^{-jh omega t} y, y = M f (committed with the
     * step; bed_estimator.py HarmonicCompensator) */
    double rep_re[CHAIN_REP_HARMONICS][6], rep_im[CHAIN_REP_HARMONICS][6];
    if (c->nrep > 0) {
        memcpy(rep_re, c->rep_re, sizeof rep_re);
        memcpy(rep_im, c->rep_im, sizeof rep_im);
        int held = t < c->rep_start;
        for (int i = 0; c->rep_limit > 0.0 && i < 6; i++)
            held |= fabs(c->applied[i]) >= c->rep_limit;
        if (!held) {
            for (int h = 0; h < c->nrep; h++) {
                double a = (h + 1.0) * c->rep_omega * t, co = cos(a), si = sin(a);
                double gr = c->rep_g[h][0], gi = c->rep_g[h][1];
                double re = gr * co - gi * (-si), im = gr * (-si) + gi * co;
                for (int i = 0; i < 6; i++) {
                    rep_re[h][i] += re * Mf[i];
                    rep_im[h][i] += im * Mf[i];
                }
            }
        }
    }
    int saturated = 0; /* a command acting at the actuators' limit: f holds its clipping */
    for (int i = 0; c->has_est && c->est_limit > 0.0 && i < 6; i++)
        saturated |= fabs(c->applied[i]) >= c->est_limit;
    if (c->has_est && !saturated && t >= c->est_start) { /* y = M f + w_a on ŵ0(X, Xd) */
        double y[6], phi[6], sw = 0.0, se = 0.0, k = feed(c, t);
        bed_load(c->bed, X, Xd, phi, NULL);
        for (int i = 0; i < 6; i++) {
            y[i] = Mf[i] + c->w[i];
            phi[i] = k == 1.0 ? phi[i] : k * phi[i];
        }
        for (int i = 0; i < 6; i++) sw += (c->W[i] * phi[i]) * phi[i];
        S = c->lam * S + sw;
        if (S > 0.0) {
            for (int i = 0; i < 6; i++) se += (c->W[i] * phi[i]) * (y[i] - theta * phi[i]);
            theta = theta + se / S;
            theta = theta < c->lower ? c->lower : theta > c->upper ? c->upper : theta;
        }
    }
    if (c->law == CHAIN_LAW_ADRC) {
        double a[6], F[6];
        for (int i = 0; i < 6; i++)
            a[i] = ref[12 + i] + c->kd * (ref[6 + i] - Xd[i]) + c->kp * (ref[i] - X[i]) - fl[i];
        for (int i = 0; i < 6; i++) {
            double s = 0.0;
            for (int j = 0; j < 6; j++) s += M[6 * i + j] * a[j];
            F[i] = s + cw[i] + G[i];
        }
        if (solve6(JT, F, tau) < 0) goto singular;
        if (c->limit > 0.0)
            for (int i = 0; i < 6; i++)
                if (fabs(tau[i]) > c->limit) tau[i] = tau[i] > 0.0 ? c->limit : -c->limit;
    } else if (law_forces(&c->p, c->lawv, &pose, M, G, J, cw, X, Xd, ref, tau) < 0) {
        goto singular;
    }
    if (c->has_bed) { /* the bed model's wrench at the hold the command will act in */
        double ff[6];
        bed_wrench(c, t + c->lead, w);
        if (c->has_est) /* times the learnt factor */
            for (int i = 0; i < 6; i++) w[i] = theta * w[i];
        if (c->nrep > 0) { /* and the learnt harmonics at the hold the command acts in */
            double tl = t + c->rep_lead;
            for (int i = 0; i < 6; i++) {
                double s = 0.0;
                for (int h = 0; h < c->nrep; h++) {
                    double a = (h + 1.0) * c->rep_omega * tl;
                    s += cos(a) * rep_re[h][i] - sin(a) * rep_im[h][i];
                }
                w[i] += s;
            }
        }
        if (solve6(JT, w, ff) < 0) goto singular;
        for (int i = 0; i < 6; i++) tau[i] -= ff[i];
    }
    double applied[6];
    int head = c->head, count = c->count; /* the line moves only once the step succeeds */
    double oldest[6], oldest_w[6];
    if (c->delay > 0 && count > 0) {
        memcpy(oldest, c->queue[head], sizeof oldest);
        memcpy(oldest_w, c->wqueue[head], sizeof oldest_w);
    }
    push(c, tau, w, applied, w_now);
    if (known(M, cw, G, J, applied, w_now, u) < 0) { /* undo the push */
        if (c->delay > 0) {
            c->head = head;
            c->count = count;
            if (count > 0) {
                memcpy(c->queue[head], oldest, sizeof oldest);
                memcpy(c->wqueue[head], oldest_w, sizeof oldest_w);
            }
        }
        goto singular;
    }
    memcpy(c->z, z, sizeof z);
    memcpy(c->X, X, sizeof X);
    memcpy(c->Xd, Xd, sizeof Xd);
    memcpy(c->f, f, sizeof f);
    memcpy(c->applied, applied, sizeof applied);
    memcpy(c->w, w_now, sizeof w_now);
    c->theta = theta;
    c->S = S;
    c->t_last = t;
    if (c->nrep > 0) {
        memcpy(c->rep_re, rep_re, sizeof rep_re);
        memcpy(c->rep_im, rep_im, sizeof rep_im);
    }
    memcpy(c->u, u, sizeof u);
    memcpy(command, tau, sizeof tau);
    c->samples++;
    return iterations;
singular: /* the step refused: the CSS loop's state as it was */
    c->cssint = cssint;
    c->cssmeas = cssmeas;
    return CHAIN_E_SINGULAR;
}

int crusher_chain_state(int handle, double *X, double *Xd, double *f, double *applied) {
    Chain *c = lookup(handle);
    if (c == NULL) return CHAIN_E_HANDLE;
    if (X) memcpy(X, c->X, sizeof c->X);
    if (Xd) memcpy(Xd, c->Xd, sizeof c->Xd);
    if (f) memcpy(f, c->f, sizeof c->f);
    if (applied) memcpy(applied, c->applied, sizeof c->applied);
    return CHAIN_OK;
}

int crusher_chain_free(int handle) {
    Chain *c = lookup(handle);
    if (c == NULL) return CHAIN_E_HANDLE;
    table[handle - 1] = NULL;
    if (c->sup != NULL) sup_release(c->sup);
    free(c->sup);
    free(c);
    return CHAIN_OK;
}

int crusher_chain_css(int handle, double *offset, double *measured) {
    Chain *c = lookup(handle);
    if (c == NULL) return CHAIN_E_HANDLE;
    if (offset == NULL || measured == NULL) return CHAIN_E_ARGUMENT;
    double dzd;
    *offset = 0.0;
    *measured = c->cssmeas;
    if (c->has_css) css_offset(c, c->t_last, offset, &dzd);
    return CHAIN_OK;
}

int crusher_chain_bed_factor(int handle, double *theta) {
    Chain *c = lookup(handle);
    if (c == NULL) return CHAIN_E_HANDLE;
    if (theta == NULL) return CHAIN_E_ARGUMENT;
    *theta = c->theta;
    return CHAIN_OK;
}

int crusher_chain_readings(int handle, double *readings) {
    Chain *c = lookup(handle);
    if (c == NULL) return CHAIN_E_HANDLE;
    if (readings == NULL) return CHAIN_E_ARGUMENT;
    memcpy(readings, c->screened, sizeof c->screened);
    return CHAIN_OK;
}

int crusher_chain_events(int handle, crusher_chain_event *events, int capacity, int *version,
                         double *envelope) {
    Chain *c = lookup(handle);
    if (c == NULL) return CHAIN_E_HANDLE;
    if (capacity < 0 || (capacity > 0 && events == NULL)) return CHAIN_E_ARGUMENT;
    const Sup *s = c->sup;
    if (version) *version = s == NULL ? 0 : s->version;
    if (envelope) {
        envelope[0] = s == NULL ? 0.0 : s->residual_max;
        envelope[1] = s == NULL ? 0.0 : s->innovation_max;
    }
    if (s == NULL) return 0;
    int kept = s->events < CHAIN_SUP_EVENTS ? s->events : CHAIN_SUP_EVENTS;
    for (int k = 0; k < kept && k < capacity; k++) events[k] = s->record[k];
    return s->events;
}

const char *crusher_chain_message(int status) {
    switch (status) {
    case CHAIN_OK: return "ok";
    case CHAIN_E_HANDLE: return "no such controller (never made, or freed)";
    case CHAIN_E_ARGUMENT: return "a missing argument or a setting out of range";
    case CHAIN_E_NONFINITE: return "a reading, the time or a setting is not finite";
    case CHAIN_E_STROKE: return "a leg reading (less its offset) is outside the stroke";
    case CHAIN_E_KINEMATICS: return "the forward kinematics of the readings did not converge";
    case CHAIN_E_SINGULAR: return "the leg Jacobian or the mass matrix is singular";
    case CHAIN_E_FULL: return "every controller handle is in use";
    default: return status >= 0 ? "ok" : "unknown status";
    }
}
