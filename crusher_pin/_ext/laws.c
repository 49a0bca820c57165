/* The controllers' laws and the implicit feedback solve (see laws.h). */
#include <math.h>
#include <string.h>

#include "laws.h"

/* LU factorization with partial pivoting of an n x n row-major A, in place */
static int lu_factor(int n, double *A, int *piv) {
    for (int k = 0; k < n; k++) {
        int p = k;
        double best = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; i++)
            if (fabs(A[i * n + k]) > best) {
                best = fabs(A[i * n + k]);
                p = i;
            }
        if (!(best > 0.0)) return -1;
        piv[k] = p;
        if (p != k)
            for (int j = 0; j < n; j++) {
                double t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t;
            }
        for (int i = k + 1; i < n; i++) {
            double f = A[i * n + k] /= A[k * n + k];
            for (int j = k + 1; j < n; j++) A[i * n + j] -= f * A[k * n + j];
        }
    }
    return 0;
}

/* solve with the factors for m right-hand sides y (n x m, overwritten) */
static void lu_solve(int n, int m, const double *LU, const int *piv, double *y) {
    for (int k = 0; k < n; k++) /* the row interchanges first (the factors hold swapped rows) */
        if (piv[k] != k)
            for (int j = 0; j < m; j++) {
                double t = y[k * m + j]; y[k * m + j] = y[piv[k] * m + j]; y[piv[k] * m + j] = t;
            }
    for (int k = 0; k < n; k++)
        for (int i = k + 1; i < n; i++)
            for (int j = 0; j < m; j++) y[i * m + j] -= LU[i * n + k] * y[k * m + j];
    for (int k = n - 1; k >= 0; k--)
        for (int j = 0; j < m; j++) {
            double s = y[k * m + j];
            for (int i = k + 1; i < n; i++) s -= LU[k * n + i] * y[i * m + j];
            y[k * m + j] = s / LU[k * n + k];
        }
}

int solve_small(int n, int m, double *A, double *y) {
    int piv[16];
    if (n > 16 || lu_factor(n, A, piv) < 0) return -1;
    lu_solve(n, m, A, piv, y);
    return 0;
}

/* What a law needs that depends on the pose only: the model terms and J^T's factors. */
typedef struct {
    const Params *p;
    const double *law, *X, *ref;
    double limit;  /* saturation of the forces [N], 0: none */
    Pose st;
    double M[36], G[6], JT[36];
    int piv[6];
    const double *cxd;  /* C(X, Xd) Xd already evaluated at the Xd asked for, or NULL */
} LawContext;

static int law_prepare(LawContext *ctx, const Params *p, const double *law, const double *X,
                       const double *ref) {
    double J[36];
    ctx->p = p; ctx->law = law; ctx->X = X; ctx->ref = ref; ctx->cxd = NULL;
    ctx->limit = law[(int)law[0] == LAW_CTC ? LAW_NPARAM_CTC - 1 : LAW_NPARAM_ROBUST - 1];
    lagrange_pose(p, X, &ctx->st);
    lagrange_mass(p, &ctx->st, ctx->M);
    lagrange_gravity(p, &ctx->st, ctx->G);
    lagrange_jacobian(&ctx->st, J);
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) ctx->JT[6 * i + j] = J[6 * j + i];
    return lu_factor(6, ctx->JT, ctx->piv);
}

/* F, dF/dX and dF/dXd of the law at Xd (model terms held, as in the Python laws) */
static void task_linearization(const LawContext *ctx, const double *Xd, double *F, double *dX,
                               double *dXd) {
    const double *law = ctx->law, *X = ctx->X, *M = ctx->M, *G = ctx->G;
    const double *Xr = ctx->ref, *Xdr = ctx->ref + 6, *Xddr = ctx->ref + 12;
    double cw[6];
    if ((int)law[0] == LAW_CTC) {
        const double *Kp = law + 1, *Kd = law + 7;
        double a[6];
        if (ctx->cxd != NULL)
            memcpy(cw, ctx->cxd, sizeof cw);
        else
            lagrange_quadratic(ctx->p, &ctx->st, Xd, cw);
        for (int i = 0; i < 6; i++)
            a[i] = Xddr[i] + Kd[i] * (Xdr[i] - Xd[i]) + Kp[i] * (Xr[i] - X[i]);
        for (int i = 0; i < 6; i++) {
            double s = 0.0;
            for (int j = 0; j < 6; j++) {
                s += M[6 * i + j] * a[j];
                dX[6 * i + j] = -M[6 * i + j] * Kp[j];
                dXd[6 * i + j] = -M[6 * i + j] * Kd[j];
            }
            F[i] = s + cw[i] + G[i];
        }
        return;
    }
    double alpha = law[1], K = law[2], rho = law[3], eps = law[4];
    double e[6], s[6], Xd_r[6], Xdd_r[6], ns = 0.0;
    for (int i = 0; i < 6; i++) {
        double ed = Xd[i] - Xdr[i];
        e[i] = X[i] - Xr[i];
        s[i] = ed + alpha * e[i];
        Xd_r[i] = Xdr[i] - alpha * e[i];
        Xdd_r[i] = Xddr[i] - alpha * ed;
        ns += s[i] * s[i];
    }
    ns = sqrt(ns);
    lagrange_coriolis_product(ctx->p, &ctx->st, Xd, Xd_r, cw);
    double gain = rho / (ns + eps);
    double w = ns > 0.0 ? gain / (ns * (ns + eps)) : 0.0;
    for (int i = 0; i < 6; i++) {
        double acc = 0.0;
        for (int j = 0; j < 6; j++) {
            acc += M[6 * i + j] * Xdd_r[j];
            double D = (i == j ? gain + K : 0.0) - w * s[i] * s[j];
            dX[6 * i + j] = -alpha * D;
            dXd[6 * i + j] = -alpha * M[6 * i + j] - D;
        }
        F[i] = acc + cw[i] + G[i] - (K + gain) * s[i];
    }
}

/* tau = J^-T F and the derivatives at Xd (only those asked for are solved for) */
static void law_eval(const LawContext *ctx, const double *Xd, double *tau, double *dtau_dX,
                     double *dtau_dXd) {
    double F[6], dX[36], dXd[36], rhs[6 * 13];
    task_linearization(ctx, Xd, F, dX, dXd);
    /* columns: F, then dF/dX (6) if asked, then dF/dXd (6) if asked */
    int ox = 1, oxd = dtau_dX ? 7 : 1, m = oxd + (dtau_dXd ? 6 : 0);
    for (int i = 0; i < 6; i++) {
        rhs[m * i] = F[i];
        for (int j = 0; j < 6; j++) {
            if (dtau_dX) rhs[m * i + ox + j] = dX[6 * i + j];
            if (dtau_dXd) rhs[m * i + oxd + j] = dXd[6 * i + j];
        }
    }
    lu_solve(6, m, ctx->JT, ctx->piv, rhs);
    for (int i = 0; i < 6; i++) {
        tau[i] = rhs[m * i];
        int held = 0;  /* saturated: the force is the limit and does not move with the state */
        if (ctx->limit > 0.0 && fabs(tau[i]) > ctx->limit) {
            tau[i] = tau[i] > 0.0 ? ctx->limit : -ctx->limit;
            held = 1;
        }
        for (int j = 0; j < 6; j++) {
            if (dtau_dX) dtau_dX[6 * i + j] = held ? 0.0 : rhs[m * i + ox + j];
            if (dtau_dXd) dtau_dXd[6 * i + j] = held ? 0.0 : rhs[m * i + oxd + j];
        }
    }
}

int law_forces(const Params *p, const double *law, const Pose *st, const double *M,
               const double *G, const double *J, const double *cxd, const double *X,
               const double *Xd, const double *ref, double *tau) {
    LawContext ctx;
    ctx.p = p; ctx.law = law; ctx.X = X; ctx.ref = ref; ctx.cxd = cxd;
    ctx.limit = law[(int)law[0] == LAW_CTC ? LAW_NPARAM_CTC - 1 : LAW_NPARAM_ROBUST - 1];
    ctx.st = *st;
    memcpy(ctx.M, M, sizeof ctx.M);
    memcpy(ctx.G, G, sizeof ctx.G);
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) ctx.JT[6 * i + j] = J[6 * j + i];
    if (lu_factor(6, ctx.JT, ctx.piv) < 0) return -1;
    law_eval(&ctx, Xd, tau, NULL, NULL);
    return 0;
}

int law_linearize(const Params *p, const double *law, const double *X, const double *Xd,
                  const double *ref, double *tau, double *dtau_dX, double *dtau_dXd) {
    LawContext ctx;
    if (law_prepare(&ctx, p, law, X, ref) < 0) return -1;
    law_eval(&ctx, Xd, tau, dtau_dX, dtau_dXd);
    return 0;
}

/* r = Xd - c B tau - b; returns max |r| (inf when not a number) */
static double residual(const double *Xd, const double *B, double c, const double *tau,
                       const double *b, double *r) {
    double nr = 0.0;
    for (int i = 0; i < 6; i++) {
        double s = 0.0;
        for (int j = 0; j < 6; j++) s += B[6 * i + j] * tau[j];
        r[i] = Xd[i] - c * s - b[i];
        if (isnan(r[i])) return INFINITY;
        nr = fmax(nr, fabs(r[i]));
    }
    return nr;
}

int newton_feedback(RateLaw law, void *ctx, const double *B, double c, const double *b,
                    double *Xd, double *tau) {
    double dtau[36], r[6];
    int rc = law(ctx, Xd, tau, dtau);
    if (rc < 0) return rc;
    double nr = residual(Xd, B, c, tau, b, r);
    for (int it = 0; it < FEEDBACK_MAX_ITER; it++) {
        double scale = 0.0;
        for (int i = 0; i < 6; i++) scale = fmax(scale, fabs(Xd[i]));
        if (nr <= FEEDBACK_TOLERANCE * (1.0 + scale)) return it;
        double A[36], step[6];
        for (int i = 0; i < 6; i++) {
            for (int j = 0; j < 6; j++) {
                double s = 0.0;
                for (int k = 0; k < 6; k++) s += B[6 * i + k] * dtau[6 * k + j];
                A[6 * i + j] = (i == j ? 1.0 : 0.0) - c * s;
            }
            step[i] = r[i];
        }
        if (solve_small(6, 1, A, step) < 0) return -1;
        double lam = 1.0, Xn[6], tn[6], dn[36], rn[6], nn;
        for (;;) {
            for (int i = 0; i < 6; i++) Xn[i] = Xd[i] - lam * step[i];
            rc = law(ctx, Xn, tn, dn);
            if (rc < 0) return rc;
            nn = residual(Xn, B, c, tn, b, rn);
            if (nn < nr || lam < 1e-6) break;
            lam *= 0.5;
        }
        memcpy(Xd, Xn, sizeof Xn);
        memcpy(tau, tn, sizeof tn);
        memcpy(dtau, dn, sizeof dn);
        memcpy(r, rn, sizeof rn);
        nr = nn;
    }
    return -1;
}

/* the rate law of a compiled law at its pose and reference */
static int compiled_rate_law(void *ctx, const double *Xd, double *tau, double *dtau) {
    law_eval((const LawContext *)ctx, Xd, tau, NULL, dtau);
    return 0;
}

int feedback_solve(const Params *p, const double *law, const double *X, const double *ref,
                   const double *B, double c, const double *b, double *Xd, double *tau) {
    LawContext ctx;
    if (law_prepare(&ctx, p, law, X, ref) < 0) return -1;
    return newton_feedback(compiled_rate_law, &ctx, B, c, b, Xd, tau);
}
