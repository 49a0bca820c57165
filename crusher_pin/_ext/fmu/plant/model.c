/* The crusher as a co-simulation FMU (crusher_plant.fmu): the paper's Lagrange model of the
 * machine (lagrange.c, its forward dynamics agree with Pinocchio's constrained dynamics to
 * 4e-11 over 2000 random states: validation/cross_validate.py), its legs closed on the mantle by construction (l_i = |p + R a_i - b_i|), the
 * paper's disturbance and the material bed (bed.c) as loads, integrated between communication
 * points by an error-controlled Dormand-Prince 5(4) pair with the six leg forces held.
 *
 *     M(X) Xdd + C(X, Xd) Xd + G(X) = J(X)^T tau + d(t) + s_b f(t) Q_bed(X, Xd)
 *
 * X = (x, y, z, alpha, beta, gamma): the mantle frame's origin [m] and its Z-Y-X Euler angles
 * [rad] in the base frame (docs/lagrange.md); tau the leg forces [N] (positive: extending);
 * d(t) = s_d (a1 sin wt, a2 cos wt, a3 sin wt, a4 cos wt, a5 sin wt, a6 sin wt) the paper's
 * disturbance; f(t) the bed's feed ramp, 1/2 (1 - cos(pi t / T_r)) until T_r. The outputs e1 ... e6
 * are the encoders' readings round((l_i + offset_i) / q) q (ties to even, as NumPy's rint): wire
 * them to the controller FMU's l1 ... l6.
 *
 * The error estimate is on the pose only (as the package's integrators: the local error of X
 * per substep below "tolerance" [m, rad]); substeps are chosen by the usual rule (safety 0.9,
 * factor in [0.2, 5]) and the next doStep starts from the last one's.
 *
 * Refused with a logged message (fmi2Error in FMI 2.0, fmi3Error in 3.0): a parameter that is not a machine (a mass or an
 * inertia not > 0, a stroke that is not an interval, a tolerance outside [1e-14, 1e-3]), a
 * start pose outside the stroke, a bed asked of an FMU exported without one, a step the
 * integrator cannot finish (substep below 1e-14 s, or over FMU_MAX_SUBSTEPS of them), a mass
 * matrix that is not positive definite (an Euler-angle singularity), a leg beyond its stroke.
 */
#include <math.h>
#include <string.h>

#include "bed.h"
#include "lagrange.h"
#include "model.h"

#define FMU_MAX_SUBSTEPS 200000
#define FMU_MIN_SUBSTEP 1e-14 /* [s] */

extern const double fmu_bed[];
extern const long fmu_bed_length;

/* Cholesky solve of the symmetric positive definite M (6x6 row major) for b: x; -1 when M is
 * not positive definite */
static int spd_solve(const double *M, const double *b, double *x) {
    double L[36];
    for (int i = 0; i < 6; i++) {
        for (int j = 0; j <= i; j++) {
            double s = M[6 * i + j];
            for (int k = 0; k < j; k++) s -= L[6 * i + k] * L[6 * j + k];
            if (i == j) {
                if (!(s > 0.0)) return -1;
                L[6 * i + i] = sqrt(s);
            } else {
                L[6 * i + j] = s / L[6 * j + j];
            }
        }
    }
    double z[6];
    for (int i = 0; i < 6; i++) {
        double s = b[i];
        for (int k = 0; k < i; k++) s -= L[6 * i + k] * z[k];
        z[i] = s / L[6 * i + i];
    }
    for (int i = 5; i >= 0; i--) {
        double s = z[i];
        for (int k = i + 1; k < 6; k++) s -= L[6 * k + i] * x[k];
        x[i] = s / L[6 * i + i];
    }
    return 0;
}

/* the load on X at (t, X, Xd) [N, N m]; the bed's part into bed (may be NULL) */
static void load(const Instance *c, double t, const double *X, const double *Xd, double *d,
                 double *bed) {
    const double *r = c->r;
    double sd = r[FMU_R_DIST_SCALE];
    for (int i = 0; i < 6; i++) d[i] = 0.0;
    if (sd != 0.0) {
        double w = r[FMU_R_DIST_FREQUENCY], sn = sin(w * t), cs = cos(w * t);
        double tr[6] = {sn, cs, sn, cs, sn, sn};
        for (int i = 0; i < 6; i++) d[i] = sd * r[FMU_R_DIST_AMPLITUDE + i] * tr[i];
    }
    double sb = r[FMU_R_BED_SCALE];
    if (sb != 0.0) {
        double Q[6], T = r[FMU_R_BED_RAMP];
        bed_load(fmu_bed, X, Xd, Q, NULL);
        double f = t >= T ? 1.0 : 0.5 * (1.0 - cos(M_PI * (t > 0.0 ? t : 0.0) / T));
        for (int i = 0; i < 6; i++) {
            Q[i] *= sb * f;
            d[i] += Q[i];
            if (bed) bed[i] = Q[i];
        }
    } else if (bed) {
        for (int i = 0; i < 6; i++) bed[i] = 0.0;
    }
}

/* dy/dt at (t, y) under tau, the bed's part of the load into bed (may be NULL); -1 when M is
 * not positive definite */
static int rhs(Instance *c, double t, const double *y, const double *tau, double *dy,
               double *bed) {
    PlantState *s = &c->model;
    double M[36], cw[6], G[6], J[36], d[6], b[6];
    lagrange_terms(&s->p, y, y + 6, NULL, M, cw, G, J);
    load(c, t, y, y + 6, d, bed);
    for (int j = 0; j < 6; j++) {
        double jt = 0.0;
        for (int i = 0; i < 6; i++) jt += J[6 * i + j] * tau[i];
        b[j] = jt + d[j] - cw[j] - G[j];
    }
    memcpy(dy, y + 6, 6 * sizeof(double));
    return spd_solve(M, b, dy + 6);
}

/* the outputs at the state now; bed: the bed's load there, from the step's last evaluation
 * (NULL: evaluated here) */
static void outputs(Instance *c, double t, const double *bed) {
    PlantState *s = &c->model;
    double *r = c->r;
    Pose st;
    double J[36], d[6];
    lagrange_pose(&s->p, s->y, &st);
    lagrange_jacobian(&st, J);
    for (int i = 0; i < 6; i++) {
        r[FMU_R_POSE + i] = s->y[i];
        r[FMU_R_RATE + i] = s->y[6 + i];
        r[FMU_R_LEG + i] = st.l[i];
        double ld = 0.0;
        for (int j = 0; j < 6; j++) ld += J[6 * i + j] * s->y[6 + j];
        r[FMU_R_LEG_RATE + i] = ld;
    }
    double q = r[FMU_R_ENCODER_RESOLUTION];
    for (int i = 0; i < 6; i++) {  /* as crusher_pin.control.chain.sensors.EncoderSensor */
        double e = r[FMU_R_LEG + i] + r[FMU_R_ENCODER_OFFSET + i];
        r[FMU_R_READING + i] = q > 0.0 ? nearbyint(e / q) * q : e;
    }
    if (bed != NULL)
        memcpy(r + FMU_R_BED, bed, 6 * sizeof(double));
    else
        load(c, t, s->y, s->y + 6, d, r + FMU_R_BED);
    c->i[FMU_I_SUBSTEPS] = (int)(s->substeps > 2147483647L ? 2147483647L : s->substeps);
}

/* 0 when every leg is within its stroke; else logs the first that is not */
static int check_stroke(Instance *c, double t) {
    const double *r = c->r;
    for (int i = 0; i < 6; i++) {
        double l = r[FMU_R_LEG + i];
        if (!(l >= r[FMU_R_STROKE_MIN] && l <= r[FMU_R_STROKE_MAX])) {
            fmu_log(c, FMU_ERROR, "leg %d length %.6f m at t = %.6g s is beyond its stroke "
                    "[%.6f, %.6f] m", i + 1, l, t, r[FMU_R_STROKE_MIN], r[FMU_R_STROKE_MAX]);
            return -1;
        }
    }
    return 0;
}

int model_reset(Instance *c) {
    memset(&c->model, 0, sizeof c->model);
    return 0;
}

int model_initialize(Instance *c) {
    PlantState *s = &c->model;
    const double *r = c->r;
    lagrange_unpack(r + FMU_R_MODEL, &s->p);
    const char *bad = NULL;
    if (!(s->p.mass > 0.0)) bad = "mass";
    else if (!(s->p.I[0] > 0.0 && s->p.I[1] > 0.0 && s->p.I[2] > 0.0)) bad = "Ixx, Iyy, Izz";
    else if (!(s->p.m1 >= 0.0 && s->p.m2 >= 0.0)) bad = "m1, m2";
    else if (!(r[FMU_R_STROKE_MIN] > 0.0 && r[FMU_R_STROKE_MAX] > r[FMU_R_STROKE_MIN]))
        bad = "stroke_min, stroke_max";
    else if (!(r[FMU_R_TOLERANCE] >= 1e-14 && r[FMU_R_TOLERANCE] <= 1e-3)) bad = "tolerance";
    else if (!(r[FMU_R_MAX_SUBSTEP] > 0.0)) bad = "max_substep";
    else if (!(r[FMU_R_ENCODER_RESOLUTION] >= 0.0)) bad = "encoder_resolution";
    else if (r[FMU_R_BED_SCALE] != 0.0 && !(r[FMU_R_BED_RAMP] > 0.0)) bad = "bed_ramp";
    if (bad != NULL) {
        fmu_log(c, FMU_ERROR, "the parameters are not a machine: %s out of range (masses and "
                "inertias > 0, stroke_min < stroke_max, 1e-14 <= tolerance <= 1e-3 m, "
                "max_substep > 0 s, bed_ramp > 0 s, encoder_resolution >= 0 m)", bad);
        return -1;
    }
    if (r[FMU_R_BED_SCALE] != 0.0 && fmu_bed_length == 0) {
        fmu_log(c, FMU_ERROR, "bed_scale = %g, but this FMU was exported without a bed "
                "(crusher-pin export --format fmu --scenario crushing)", r[FMU_R_BED_SCALE]);
        return -1;
    }
    memcpy(s->y, r + FMU_R_X0, 6 * sizeof(double));
    memcpy(s->y + 6, r + FMU_R_XD0, 6 * sizeof(double));
    s->f_valid = 0;
    s->h = r[FMU_R_MAX_SUBSTEP] < 1e-4 ? r[FMU_R_MAX_SUBSTEP] : 1e-4;
    s->substeps = 0;
    outputs(c, c->time, NULL);
    return check_stroke(c, c->time);
}

/* Dormand-Prince 5(4) */
static const double A2 = 1.0 / 5, A3[2] = {3.0 / 40, 9.0 / 40},
    A4[3] = {44.0 / 45, -56.0 / 15, 32.0 / 9},
    A5[4] = {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729},
    A6[5] = {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
    B[6] = {35.0 / 384, 0.0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84},
    /* B - B* (the 4th-order weights), the last for the FSAL stage */
    E[7] = {71.0 / 57600, 0.0, -71.0 / 16695, 71.0 / 1920, -17253.0 / 339200, 22.0 / 525,
            -1.0 / 40},
    C[6] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0};

int model_step(Instance *c, double t, double H) {
    PlantState *s = &c->model;
    const double *tau = c->r + FMU_R_TAU, tol = c->r[FMU_R_TOLERANCE];
    double hmax = c->r[FMU_R_MAX_SUBSTEP];
    if (s->f_valid && memcmp(s->tau, tau, sizeof s->tau) != 0) s->f_valid = 0;
    memcpy(s->tau, tau, sizeof s->tau);
    double t_end = t + H, k[7][12], yt[12], y5[12], bed5[6], bed[6];
    if (!s->f_valid && rhs(c, t, s->y, tau, s->f, NULL) != 0) goto singular;
    s->f_valid = 1;
    long n = 0;
    while (t < t_end) {
        double h = s->h < hmax ? s->h : hmax;
        int last = 0;
        if (t + h >= t_end - 1e-12 * (t_end > 1.0 ? t_end : 1.0)) {
            h = t_end - t;
            last = 1;
        }
        if (h < FMU_MIN_SUBSTEP || ++n > FMU_MAX_SUBSTEPS) {
            fmu_log(c, FMU_ERROR, "the integrator cannot finish the step at t = %.9g s (substep "
                    "%.3g s, %ld substeps): the forces or the loads are too violent for the "
                    "tolerance %g", t, h, n, tol);
            return -1;
        }
        memcpy(k[0], s->f, sizeof k[0]);
        const double *rows[5] = {&A2, A3, A4, A5, A6};
        for (int st = 1; st < 6; st++) {
            for (int i = 0; i < 12; i++) {
                double acc = 0.0;
                for (int j = 0; j < st; j++) acc += rows[st - 1][j] * k[j][i];
                yt[i] = s->y[i] + h * acc;
            }
            if (rhs(c, t + C[st] * h, yt, tau, k[st], NULL) != 0) goto singular;
        }
        for (int i = 0; i < 12; i++) {
            double acc = 0.0;
            for (int j = 0; j < 6; j++) acc += B[j] * k[j][i];
            y5[i] = s->y[i] + h * acc;
        }
        if (rhs(c, t + h, y5, tau, k[6], bed5) != 0) goto singular;  /* also the next k[0] */
        double err = 0.0;
        for (int i = 0; i < 6; i++) {
            double e = 0.0;
            for (int j = 0; j < 7; j++) e += E[j] * k[j][i];
            e = fabs(h * e) / tol;
            if (e > err || isnan(e)) err = e;
        }
        if (!isfinite(err)) {
            fmu_log(c, FMU_ERROR, "the state is not finite at t = %.9g s", t);
            return -1;
        }
        double fac = err > 0.0 ? 0.9 * pow(err, -0.2) : 5.0;
        fac = fac < 0.2 ? 0.2 : (fac > 5.0 ? 5.0 : fac);
        if (err <= 1.0) {
            t = last ? t_end : t + h;
            memcpy(s->y, y5, sizeof y5);
            memcpy(s->f, k[6], sizeof s->f);
            memcpy(bed, bed5, sizeof bed);
            s->substeps++;
            if (!last || fac < 1.0) s->h = h * fac;  /* a short last substep does not shrink */
        } else {
            s->h = h * fac;
        }
    }
    outputs(c, t_end, bed);  /* the bed at the state reached: the last accepted evaluation's */
    return check_stroke(c, t_end);
singular:
    fmu_log(c, FMU_ERROR, "the mass matrix is not positive definite near t = %.9g s (pose "
            "%.6g %.6g %.6g m, %.6g %.6g %.6g rad): an Euler-angle singularity or a state "
            "that is not finite", t, s->y[0], s->y[1], s->y[2], s->y[3], s->y[4], s->y[5]);
    return -1;
}

int model_restore(Instance *c) {
    lagrange_unpack(c->r + FMU_R_MODEL, &c->model.p);  /* the copy pointed into another r */
    return 0;
}

void model_terminate(Instance *c) { (void)c; }
