/* One stage of the closed loop (see stage.h). */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "closure.h"
#include "laws.h"
#include "stage.h"

#define MQ 18 /* mantle position in q */
#define NQ STAGE_NQ

/* unit quaternion of q, rotation matrix, angles (alpha, beta, gamma) and E^-1 R */
static void pose(const double *q, double *R, double *theta, double *EiR) {
    double x = q[MQ + 3], y = q[MQ + 4], z = q[MQ + 5], w = q[MQ + 6];
    double n = sqrt(x * x + y * y + z * z + w * w);
    x /= n; y /= n; z /= n; w /= n;
    R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - z * w); R[2] = 2 * (x * z + y * w);
    R[3] = 2 * (x * y + z * w); R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - x * w);
    R[6] = 2 * (x * z - y * w); R[7] = 2 * (y * z + x * w); R[8] = 1 - 2 * (x * x + y * y);
    theta[0] = atan2(R[7], R[8]);
    theta[1] = atan2(-R[6], hypot(R[7], R[8]));
    theta[2] = atan2(R[3], R[0]);
    double cb = cos(theta[1]), sb = sin(theta[1]), cg = cos(theta[2]), sg = sin(theta[2]);
    double Ei[9] = {cg / cb, sg / cb, 0.0, -sg, cg, 0.0, cg * sb / cb, sg * sb / cb, 1.0};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            EiR[3 * i + j] = Ei[3 * i] * R[j] + Ei[3 * i + 1] * R[3 + j] + Ei[3 * i + 2] * R[6 + j];
}

/* Xd = (R v_lin, E^-1 R omega) */
static void rates(const double *R, const double *EiR, const double *vm, double *Xd) {
    for (int i = 0; i < 3; i++) {
        Xd[i] = R[3 * i] * vm[0] + R[3 * i + 1] * vm[1] + R[3 * i + 2] * vm[2];
        Xd[3 + i] = EiR[3 * i] * vm[3] + EiR[3 * i + 1] * vm[4] + EiR[3 * i + 2] * vm[5];
    }
}

/* tree velocity (legs from the closure) and dq/dt */
static void kinematics(const Stage *s, const double *q, const double *vm, const double *R,
                       double *v, double *qdot) {
    double pd[3], om[3], legs[18];
    for (int i = 0; i < 3; i++) {
        pd[i] = R[3 * i] * vm[0] + R[3 * i + 1] * vm[1] + R[3 * i + 2] * vm[2];
        om[i] = R[3 * i] * vm[3] + R[3 * i + 1] * vm[4] + R[3 * i + 2] * vm[5];
    }
    closure_legs(s->geometry, q + MQ, R, pd, om, legs, v);
    memcpy(v + 18, vm, 6 * sizeof(double));
    memcpy(qdot, v, 18 * sizeof(double));
    double x = q[MQ + 3], y = q[MQ + 4], z = q[MQ + 5], w = q[MQ + 6];
    double n = sqrt(x * x + y * y + z * z + w * w);
    x /= n; y /= n; z /= n; w /= n;
    double wx = vm[3], wy = vm[4], wz = vm[5];
    memcpy(qdot + MQ, pd, 3 * sizeof(double));
    qdot[MQ + 3] = 0.5 * (w * wx + y * wz - z * wy);
    qdot[MQ + 4] = 0.5 * (w * wy + z * wx - x * wz);
    qdot[MQ + 5] = 0.5 * (w * wz + x * wy - y * wx);
    qdot[MQ + 6] = -0.5 * (x * wx + y * wy + z * wz);
}

void stage_twist_rates(const Stage *s, const double *q, const double *R, const double *w,
                       double *qdot) {
    double v[STAGE_NV];
    kinematics(s, q, w, R, v, qdot);
}

void stage_readout(const double *y, double *X, double *R, double *Xd) {
    double EiR[9];
    pose(y, R, X + 3, EiR);
    memcpy(X, y + MQ, 3 * sizeof(double));
    rates(R, EiR, y + NQ, Xd);
}

int stage_evaluate(const Stage *s, const double *ref, const double *y, double *tau, double *v,
                   double *qdot, double *X, double *Xd, double *R) {
    stage_readout(y, X, R, Xd);
    if (s->law != NULL && law_linearize(&s->model, s->law, X, Xd, ref, tau, NULL, NULL) < 0)
        return -1;
    if (s->law == NULL && s->call != NULL) {
        int rc = s->call(s->ctx, s->t, X, Xd, ref, tau, NULL);
        if (rc < 0) return rc;
    }
    kinematics(s, y, y + NQ, R, v, qdot);
    return 0;
}

/* the rate law of a called law at the stage's pose and reference */
typedef struct {
    const Stage *s;
    const double *X, *ref;
} Called;

static int called_rate_law(void *ctx, const double *Xd, double *tau, double *dtau) {
    const Called *k = ctx;
    return k->s->call(k->s->ctx, k->s->t, k->X, Xd, k->ref, tau, dtau);
}

int stage_implicit(const Stage *s, const double *ref, const double *r, double c,
                   const double *A, double *Xd, double *y, double *tau, double *v,
                   double *qdot, double *X, double *R) {
    double EiR[9];
    pose(r, R, X + 3, EiR);
    memcpy(X, r + MQ, 3 * sizeof(double));
    int it = 0, explicit = s->law == NULL && s->call != NULL && !s->implicit;
    if (explicit) { /* the called law at the stage's state r, which is y */
        double Xdr[6];
        rates(R, EiR, r + NQ, Xdr);
        int rc = s->call(s->ctx, s->t, X, Xdr, ref, tau, NULL);
        if (rc < 0) return rc;
        memcpy(Xd, Xdr, sizeof Xdr);
    } else if (s->law != NULL || s->call != NULL) {
        double B[36], b[6];
        for (int j = 0; j < 6; j++) {
            for (int i = 0; i < 3; i++) {
                B[6 * i + j] = R[3 * i] * A[j] + R[3 * i + 1] * A[6 + j] + R[3 * i + 2] * A[12 + j];
                B[6 * (3 + i) + j] = EiR[3 * i] * A[18 + j] + EiR[3 * i + 1] * A[24 + j]
                                   + EiR[3 * i + 2] * A[30 + j];
            }
        }
        rates(R, EiR, r + NQ, b);
        Called k = {s, X, ref};
        it = s->law != NULL ? feedback_solve(&s->model, s->law, X, ref, B, c, b, Xd, tau)
                            : newton_feedback(called_rate_law, &k, B, c, b, Xd, tau);
        if (it < 0) return it == -2 ? -2 : -1;
    }
    memcpy(y, r, STAGE_NY * sizeof(double));
    for (int i = 0; i < 6 && !explicit; i++) {
        double a = 0.0;
        for (int j = 0; j < 6; j++) a += A[6 * i + j] * tau[j];
        y[NQ + i] += c * a;
    }
    kinematics(s, y, y + NQ, R, v, qdot);
    return it;
}

void stage_wrench(const double *R, const double *theta, const double *d, double *w) {
    double cb = cos(theta[1]), sb = sin(theta[1]), cg = cos(theta[2]), sg = sin(theta[2]);
    double a = (d[3] + sb * d[5]) / cb;
    double m[3] = {cg * a - sg * d[4], sg * a + cg * d[4], d[5]};
    for (int i = 0; i < 3; i++) {
        w[i] = R[i] * d[0] + R[3 + i] * d[1] + R[6 + i] * d[2];
        w[3 + i] = R[i] * m[0] + R[3 + i] * m[1] + R[6 + i] * m[2];
    }
}

void stage_precession(const double *traj, double t, double *ref) {
    double d = traj[0], th = traj[1], w = traj[2], cz = traj[3];
    double c = cos(w * t), s = sin(w * t), ct = cos(th), st = sin(th);
    double n[3] = {st * s, -st * c, ct};
    double nd[3] = {w * st * c, w * st * s, 0.0};
    double ndd[3] = {-w * w * st * s, w * w * st * c, 0.0};
    double a = atan2(st * c, ct), b = asin(st * s);
    double g = atan2((1 - ct) * s * c, ct + (1 - ct) * c * c);
    double om[3] = {-w * n[0], -w * n[1], w * (1.0 - n[2])};
    double omd[3] = {-w * nd[0], -w * nd[1], 0.0};
    double cb = cos(b), sb = sin(b), cg = cos(g), sg = sin(g);
    double ad = (cg * om[0] + sg * om[1]) / cb, bd = cg * om[1] - sg * om[0], gd = om[2] + sb * ad;
    double ed[3] = {-(sg * gd * cb + cg * sb * bd) * ad - cg * gd * bd,
                    (cg * gd * cb - sg * sb * bd) * ad - sg * gd * bd, -cb * bd * ad};
    double v[3] = {omd[0] - ed[0], omd[1] - ed[1], omd[2] - ed[2]};
    double add = (cg * v[0] + sg * v[1]) / cb, bdd = cg * v[1] - sg * v[0], gdd = v[2] + sb * add;
    double X[6] = {-d * n[0], -d * n[1], cz - d * n[2], a, b, g};
    double Xd[6] = {-d * nd[0], -d * nd[1], 0.0, ad, bd, gd};
    double Xdd[6] = {-d * ndd[0], -d * ndd[1], 0.0, add, bdd, gdd};
    double ts = traj[4];
    if (ts > 0.0 && t < ts) { /* the soft start: the quintic blend from the start pose */
        double u = t > 0.0 ? t / ts : 0.0, u2 = u * u;
        double s0 = u2 * u * (10.0 + u * (-15.0 + 6.0 * u));
        double s1 = 30.0 * u2 * (1.0 - u) * (1.0 - u) / ts;
        double s2 = 60.0 * u * (1.0 + u * (-3.0 + 2.0 * u)) / (ts * ts);
        for (int i = 0; i < 6; i++) {
            double dx = X[i] - traj[5 + i];
            Xdd[i] = s0 * Xdd[i] + 2.0 * s1 * Xd[i] + s2 * dx;
            Xd[i] = s0 * Xd[i] + s1 * dx;
            X[i] = traj[5 + i] + s0 * dx;
        }
    }
    memcpy(ref, X, sizeof X);
    memcpy(ref + 6, Xd, sizeof Xd);
    memcpy(ref + 12, Xdd, sizeof Xdd);
}
