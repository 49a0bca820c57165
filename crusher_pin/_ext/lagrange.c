/* The crusher's Lagrange model, compiled: the same algorithm as crusher_pin/machine/lagrange.py
 * (docs/lagrange.md), one state at a time, for the controllers' hot loop.
 * Outputs: M (6x6, row major), cw = C(X, Xd) w (or C(X, Xd) Xd), G (6), J (6x6).
 * No Pinocchio; tested against the NumPy implementation to ~1e-15.
 */
#include <math.h>
#include <string.h>

#include "lagrange.h"

void lagrange_unpack(const double *q, Params *p) {
    p->b = q; p->pts = q + 18;
    p->mass = q[39]; p->I[0] = q[40]; p->I[1] = q[41]; p->I[2] = q[42];
    p->m1 = q[43]; p->s1 = q[44]; p->m2 = q[45]; p->s2 = q[46]; p->g = q[47];
    p->k1 = p->m1 * p->s1 * p->s1 + p->m2 * p->s2 * p->s2;
}

static inline double dot3(const double *a, const double *b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static inline void cross3(const double *a, const double *b, double *o) {
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

void lagrange_pose(const Params *p, const double *X, Pose *st) {
    double ca = cos(X[3]), sa = sin(X[3]), cb = cos(X[4]), sb = sin(X[4]);
    double cg = cos(X[5]), sg = sin(X[5]);
    double R[3][3] = {
        {cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa},
        {sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa},
        {-sb, cb * sa, cb * ca}};
    st->cb = cb; st->sb = sb; st->cg = cg; st->sg = sg;
    double E[3][3] = {{cg * cb, -sg, 0.0}, {sg * cb, cg, 0.0}, {-sb, 0.0, 1.0}};
    memcpy(st->E, E, sizeof E);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double s = 0.0;
            for (int k = 0; k < 3; k++) s += R[i][k] * p->I[k] * R[j][k];
            st->Iw[i][j] = s;
        }
    for (int k = 0; k < 7; k++)
        for (int i = 0; i < 3; i++)
            st->P[k][i] = R[i][0] * p->pts[3 * k] + R[i][1] * p->pts[3 * k + 1]
                        + R[i][2] * p->pts[3 * k + 2];
    for (int k = 0; k < 6; k++) {
        double d[3];
        for (int i = 0; i < 3; i++) d[i] = X[i] + st->P[k][i] - p->b[3 * k + i];
        double l = sqrt(dot3(d, d));
        st->l[k] = l;
        for (int i = 0; i < 3; i++) st->u[k][i] = d[i] / l;
    }
}

/* S = [v]x */
static inline void skew(const double *v, double S[3][3]) {
    S[0][0] = 0.0;   S[0][1] = -v[2]; S[0][2] = v[1];
    S[1][0] = v[2];  S[1][1] = 0.0;   S[1][2] = -v[0];
    S[2][0] = -v[1]; S[2][1] = v[0];  S[2][2] = 0.0;
}

void lagrange_mass(const Params *p, const Pose *st, double *M) {
    double L11[3][3] = {{0}}, L12[3][3] = {{0}}, L22[3][3];
    memcpy(L22, st->Iw, sizeof L22);
    for (int k = 0; k < 7; k++) {
        double A[3][3], S[3][3], AS[3][3];
        if (k < 6) {
            double l = st->l[k];
            double kappa = p->k1 / (l * l) - 2.0 * p->m2 * p->s2 / l;
            const double *u = st->u[k];
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++)
                    A[i][j] = (i == j ? p->m2 + kappa : 0.0) - kappa * u[i] * u[j];
        } else {
            for (int i = 0; i < 3; i++)
                for (int j = 0; j < 3; j++) A[i][j] = (i == j ? p->mass : 0.0);
        }
        skew(st->P[k], S);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                AS[i][j] = A[i][0] * S[0][j] + A[i][1] * S[1][j] + A[i][2] * S[2][j];
                L11[i][j] += A[i][j];
                L12[i][j] -= AS[i][j];
            }
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++)
                L22[i][j] -= S[i][0] * AS[0][j] + S[i][1] * AS[1][j] + S[i][2] * AS[2][j];
    }
    /* M = T^T L T, T = diag(I, E) */
    const double (*E)[3] = st->E;
    double L12E[3][3], L22E[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            L12E[i][j] = L12[i][0] * E[0][j] + L12[i][1] * E[1][j] + L12[i][2] * E[2][j];
            L22E[i][j] = L22[i][0] * E[0][j] + L22[i][1] * E[1][j] + L22[i][2] * E[2][j];
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            M[6 * i + j] = L11[i][j];
            M[6 * i + 3 + j] = L12E[i][j];
            M[6 * (3 + j) + i] = L12E[i][j];
            M[6 * (3 + i) + 3 + j] = E[0][i] * L22E[0][j] + E[1][i] * L22E[1][j]
                                   + E[2][i] * L22E[2][j];
        }
}

/* generalized force (f, E^T n) */
static inline void to_X(const Pose *st, const double *f, const double *n, double *out) {
    for (int i = 0; i < 3; i++) {
        out[i] = f[i];
        out[3 + i] = st->E[0][i] * n[0] + st->E[1][i] * n[1] + st->E[2][i] * n[2];
    }
}

void lagrange_gravity(const Params *p, const Pose *st, double *G) {
    double f[3] = {0.0, 0.0, p->g * p->mass}, n[3], F[3], t[3];
    double gn = p->g * (p->m1 * p->s1 - p->m2 * p->s2);
    cross3(st->P[6], f, n);
    for (int k = 0; k < 6; k++) {
        const double *u = st->u[k];
        double l = st->l[k];
        for (int i = 0; i < 3; i++) F[i] = gn * ((i == 2 ? 1.0 : 0.0) - u[2] * u[i]) / l;
        F[2] += p->g * p->m2;
        for (int i = 0; i < 3; i++) f[i] += F[i];
        cross3(st->P[k], F, t);
        for (int i = 0; i < 3; i++) n[i] += t[i];
    }
    to_X(st, f, n, G);
}

void lagrange_jacobian(const Pose *st, double *J) {
    for (int k = 0; k < 6; k++) {
        double c[3];
        cross3(st->P[k], st->u[k], c);
        for (int j = 0; j < 3; j++) {
            J[6 * k + j] = st->u[k][j];
            J[6 * k + 3 + j] = c[0] * st->E[0][j] + c[1] * st->E[1][j] + c[2] * st->E[2][j];
        }
    }
}

/* c(X, U) = C(X, U) U */
void lagrange_quadratic(const Params *p, const Pose *st, const double *U, double *c) {
    const double *pd = U, *thd = U + 3;
    double om[3], wd[3];
    for (int i = 0; i < 3; i++)
        om[i] = st->E[i][0] * thd[0] + st->E[i][1] * thd[1] + st->E[i][2] * thd[2];
    double ad = thd[0], bd = thd[1], gd = thd[2];
    double cb = st->cb, sb = st->sb, cg = st->cg, sg = st->sg;
    wd[0] = -(sg * gd * cb + cg * bd * sb) * ad - cg * gd * bd;
    wd[1] = (cg * gd * cb - sg * bd * sb) * ad - sg * gd * bd;
    wd[2] = -cb * bd * ad;
    double w2 = dot3(om, om), f[3] = {0, 0, 0}, n[3], t[3];
    /* the mantle's rotation: I w' + w x (I w) */
    double Iwd[3], Iom[3];
    for (int i = 0; i < 3; i++) {
        Iwd[i] = dot3(st->Iw[i], wd);
        Iom[i] = dot3(st->Iw[i], om);
    }
    cross3(om, Iom, t);
    for (int i = 0; i < 3; i++) n[i] = Iwd[i] + t[i];
    for (int k = 0; k < 7; k++) {
        const double *P = st->P[k];
        double Pdd[3], F[3], wP[3], wdP[3];
        double op = dot3(om, P);
        cross3(wd, P, wdP);
        for (int i = 0; i < 3; i++) Pdd[i] = wdP[i] + om[i] * op - P[i] * w2;
        if (k < 6) {
            const double *u = st->u[k];
            double l = st->l[k], Pd[3], ud[3], udd[3], z[3];
            cross3(om, P, wP);
            for (int i = 0; i < 3; i++) Pd[i] = pd[i] + wP[i];
            double ld = dot3(u, Pd);
            for (int i = 0; i < 3; i++) ud[i] = (Pd[i] - ld * u[i]) / l;
            double ldd = dot3(ud, Pd) + dot3(u, Pdd);
            for (int i = 0; i < 3; i++) udd[i] = (Pdd[i] - ldd * u[i] - 2.0 * ld * ud[i]) / l;
            for (int i = 0; i < 3; i++) z[i] = p->k1 * udd[i] - p->m2 * p->s2 * Pdd[i];
            double uz = dot3(u, z);
            for (int i = 0; i < 3; i++)
                F[i] = p->m2 * (Pdd[i] - p->s2 * udd[i]) + (z[i] - uz * u[i]) / l;
        } else {
            for (int i = 0; i < 3; i++) F[i] = p->mass * Pdd[i];
        }
        cross3(P, F, t);
        for (int i = 0; i < 3; i++) {
            f[i] += F[i];
            n[i] += t[i];
        }
    }
    to_X(st, f, n, c);
}

/* one state: M, C(X, Xd) w (w = Xd when w is NULL), G, J */
void lagrange_coriolis_product(const Params *p, const Pose *st, const double *Xd,
                               const double *w, double *cw) {
    double up[6], um[6], cp[6], cm[6];
    for (int i = 0; i < 6; i++) {
        up[i] = Xd[i] + w[i];
        um[i] = Xd[i] - w[i];
    }
    lagrange_quadratic(p, st, up, cp);
    lagrange_quadratic(p, st, um, cm);
    for (int i = 0; i < 6; i++) cw[i] = 0.25 * (cp[i] - cm[i]);
}

/* one state: M, C(X, Xd) w (w = Xd when w is NULL), G, J */
void lagrange_terms(const Params *p, const double *X, const double *Xd, const double *w,
                    double *M, double *cw, double *G, double *J) {
    Pose st;
    lagrange_pose(p, X, &st);
    lagrange_mass(p, &st, M);
    lagrange_gravity(p, &st, G);
    lagrange_jacobian(&st, J);
    if (w == NULL)
        lagrange_quadratic(p, &st, Xd, cw);
    else
        lagrange_coriolis_product(p, &st, Xd, w, cw);
}
