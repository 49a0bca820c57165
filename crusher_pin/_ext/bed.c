/* See bed.h. */
#include "bed.h"

#include <math.h>

long bed_size(long n, long nseg) { return BED_HEADER + 8 * n + 4 * nseg; }

/* ½(1 + tanh(x)) = 1 / (1 + e^{-2x}): one exp instead of a tanh (a third of its cost);
 * exactly 0 and 1 in the saturated ends, as the tanh form rounds there */
static inline double half_up(double x) {
    return x > 20.0 ? 1.0 : x < -20.0 ? 0.0 : 1.0 / (1.0 + exp(-2.0 * x));
}

static void rpy(const double *th, double *R) {
    double ca = cos(th[0]), sa = sin(th[0]), cb = cos(th[1]), sb = sin(th[1]);
    double cg = cos(th[2]), sg = sin(th[2]);
    R[0] = cg * cb; R[1] = cg * sb * sa - sg * ca; R[2] = cg * sb * ca + sg * sa;
    R[3] = sg * cb; R[4] = sg * sb * sa + cg * ca; R[5] = sg * sb * ca - cg * sa;
    R[6] = -sb;     R[7] = cb * sa;                R[8] = cb * ca;
}

/* the ray p + t nn against the concave's cones rho = a + b z: the gap t (NAN: no hit) */
static double ray(const double *S, long nseg, const double *p, const double *nn) {
    for (long k = 0; k < nseg; k++) {
        double a = S[4 * k], b = S[4 * k + 1], z0 = S[4 * k + 2], z1 = S[4 * k + 3];
        double ez = a + b * p[2];
        double qa = nn[0] * nn[0] + nn[1] * nn[1] - b * b * nn[2] * nn[2];
        double qb = 2.0 * (p[0] * nn[0] + p[1] * nn[1] - b * nn[2] * ez);
        double qc = p[0] * p[0] + p[1] * p[1] - ez * ez;
        double disc = qb * qb - 4.0 * qa * qc;
        double tk = (-qb + sqrt(disc > 0.0 ? disc : 0.0)) / (2.0 * qa);
        double zk = p[2] + tk * nn[2];
        double lo = k == 0 ? -INFINITY : z0, hi = k == nseg - 1 ? INFINITY : z1;
        if (zk >= lo && zk <= hi) return tk;
    }
    return NAN;
}

/* element e's arm (base axes, from O1), outward normal and point at the pose R, X */
static void place(const double *R, const double *X, const double *P, const double *N, long e,
                  double *arm, double *nn, double *p) {
    for (int i = 0; i < 3; i++) {
        arm[i] = R[3 * i] * P[3 * e] + R[3 * i + 1] * P[3 * e + 1] + R[3 * i + 2] * P[3 * e + 2];
        nn[i] = R[3 * i] * N[3 * e] + R[3 * i + 1] * N[3 * e + 1] + R[3 * i + 2] * N[3 * e + 2];
        p[i] = X[i] + arm[i];
    }
}

void bed_load(const double *bed, const double *X, const double *Xd, double *Q,
              double *pressure) {
    long n = (long)bed[0], nseg = (long)bed[1];
    double k1 = bed[2], k2 = bed[3], bottom = bed[4], fill = bed[5], fill_k = bed[6];
    double vcl = bed[7], scale = bed[8];
    int refill = bed[9] != 0.0;
    long sectors = (long)bed[10];
    const double *P = bed + BED_HEADER, *N = P + 3 * n, *A = N + 3 * n, *G = A + n;
    const double *S = G + n;
    double R[9], E[9], w[3], F[3] = {0, 0, 0}, M[3] = {0, 0, 0};
    /* one ring at a time: its elements' arms, normals and gaps first (the refilling bed
     * needs the ring's open side before any pressure), then their pressures */
    double arm[BED_MAX_SECTORS][3], nn[BED_MAX_SECTORS][3], gap[BED_MAX_SECTORS];
    double cs[BED_MAX_SECTORS], sn[BED_MAX_SECTORS];
    if (refill) {  /* the sector azimuths' cosines and sines by rotation: two trig calls */
        double h = 2.0 * M_PI / sectors, ch = cos(h), sh = sin(h);
        cs[0] = cos(0.5 * h); sn[0] = sin(0.5 * h);
        for (long j = 1; j < sectors; j++) {
            cs[j] = cs[j - 1] * ch - sn[j - 1] * sh;
            sn[j] = sn[j - 1] * ch + cs[j - 1] * sh;
        }
    }
    rpy(X + 3, R);
    double cb = cos(X[4]), sb = sin(X[4]), cg = cos(X[5]), sg = sin(X[5]);
    E[0] = cg * cb; E[1] = -sg; E[2] = 0.0;
    E[3] = sg * cb; E[4] = cg;  E[5] = 0.0;
    E[6] = -sb;     E[7] = 0.0; E[8] = 1.0;
    for (int i = 0; i < 3; i++) w[i] = E[3 * i] * Xd[3] + E[3 * i + 1] * Xd[4] + E[3 * i + 2] * Xd[5];
    for (long r0 = 0; r0 < n; r0 += sectors) {
        double g_open = 0.0, p[3];
        for (long j = 0; j < sectors; j++) {
            place(R, X, P, N, r0 + j, arm[j], nn[j], p);
            gap[j] = ray(S, nseg, p, nn[j]);
        }
        if (refill) {  /* the ring's largest gap now: two Fourier harmonics (material.py) */
            double a0 = 0, c1r = 0, c1i = 0, c2r = 0, c2i = 0;
            for (long j = 0; j < sectors; j++) {
                double c = cs[j], s = sn[j];
                a0 += gap[j];
                c1r += gap[j] * c; c1i += gap[j] * s;
                c2r += gap[j] * (c * c - s * s); c2i += gap[j] * 2.0 * c * s;
            }
            a0 /= sectors; c1r *= 2.0 / sectors; c1i *= 2.0 / sectors;
            c2r *= 2.0 / sectors; c2i *= 2.0 / sectors;
            double m2 = c1r * c1r + c1i * c1i;
            /* Re(C2 conj(C1)^2), conj(C1)^2 = (c1r^2 - c1i^2) - 2 i c1r c1i */
            double re = c2r * (c1r * c1r - c1i * c1i) + c2i * 2.0 * c1r * c1i;
            g_open = a0 + sqrt(m2) + re / (m2 + BED_OPEN_SIDE_GUARD * BED_OPEN_SIDE_GUARD);
        }
        for (long j = 0; j < sectors; j++) {
            long e = r0 + j;
            const double *a = arm[j], *u = nn[j];
            double t = gap[j];
            double pz = X[2] + a[2];
            double zh = pz + t * u[2];
            double vel[3] = {Xd[0] + w[1] * a[2] - w[2] * a[1],
                             Xd[1] + w[2] * a[0] - w[0] * a[2],
                             Xd[2] + w[0] * a[1] - w[1] * a[0]};
            double rate = -(vel[0] * u[0] + vel[1] * u[1] + vel[2] * u[2]);
            double s0 = 1.0 - t / (refill ? g_open : G[e]);
            double s = 0.5 * (s0 + sqrt(s0 * s0 + BED_RATIO_SMOOTHING * BED_RATIO_SMOOTHING));
            double wf = half_up(fill_k * (zh - bottom)) * half_up(fill_k * (fill - pz));
            double wc = half_up(-rate / vcl);
            double pr = scale * s * (k1 + k2 * s) * wc * wf;
            if (pressure) pressure[e] = pr;
            double f = -pr * A[e];
            double dF[3] = {f * u[0], f * u[1], f * u[2]};
            for (int i = 0; i < 3; i++) F[i] += dF[i];
            M[0] += a[1] * dF[2] - a[2] * dF[1];
            M[1] += a[2] * dF[0] - a[0] * dF[2];
            M[2] += a[0] * dF[1] - a[1] * dF[0];
        }
    }
    for (int i = 0; i < 3; i++) {
        Q[i] = F[i];
        Q[3 + i] = E[i] * M[0] + E[3 + i] * M[1] + E[6 + i] * M[2]; /* E^T M */
    }
}
