/* See bed.h. */
#include "bed.h"

#include <math.h>

long bed_size(long n, long nseg) { return BED_HEADER + 8 * n + 4 * nseg; }

/* The smooth steps ½(1 + tanh x) = 1/(1 + e^{−2x}) of the pressure, in plain IEEE arithmetic
 * (no library call, no branch: the loop over a ring's elements vectorizes, and every x86-64
 * CPU gives the same bits). e^{−2x} = 2^k·e^r, |r| <= ln2/2 (ln2 in two parts), with
 * e^r = (Q + P)/(Q − P) from Cephes' rational form (P = r·P(r²), Q = Q(r²)), so
 * 1/(1 + e^{−2x}) = (Q − P)/((Q − P) + 2^k·(Q + P)): a numerator and a denominator, and the
 * three steps of an element share one division. x is clipped to ±20, where the step is 1 to
 * the last bit; below −20 it is exactly 0 (as material.py's tanh form rounds). Within a few
 * ulp of 1/(1 + exp(−2x)) (tests/test_compiled_bed.py). */
static inline void step_parts(double x, double *num, double *den) {
    double c = x > 20.0 ? 20.0 : x < -20.0 ? -20.0 : x;
    double y = -2.0 * c;
    const double shifter = 6755399441055744.0; /* 1.5·2^52: adding it rounds to an integer */
    double kd = y * 1.4426950408889634 + shifter;
    union { double d; long long i; } kb = {kd};
    kd -= shifter;
    double r = (y - kd * 0.693147180559890330187) - kd * 5.4979230187083711552e-14;
    double xx = r * r;
    double px = r * ((1.26177193074810590878e-4 * xx + 3.02994407707441961300e-2) * xx
                     + 9.99999999999999999910e-1);
    double qx = ((3.00198505138664455042e-6 * xx + 2.52448340349684104192e-3) * xx
                 + 2.27265548208155028766e-1) * xx + 2.00000000000000000009e0;
    union { long long i; double d; } two = {(kb.i - 0x4338000000000000LL + 1023) << 52};
    *num = qx - px;
    *den = (qx - px) + two.d * (qx + px);
}

static void rpy(const double *th, double *R) {
    double ca = cos(th[0]), sa = sin(th[0]), cb = cos(th[1]), sb = sin(th[1]);
    double cg = cos(th[2]), sg = sin(th[2]);
    R[0] = cg * cb; R[1] = cg * sb * sa - sg * ca; R[2] = cg * sb * ca + sg * sa;
    R[3] = sg * cb; R[4] = sg * sb * sa + cg * ca; R[5] = sg * sb * ca - cg * sa;
    R[6] = -sb;     R[7] = cb * sa;                R[8] = cb * ca;
}

/* The elements of one ring, stored by component (structure of arrays) so that each pass
 * below is a loop over independent elements: the compiler can vectorize the arithmetic and
 * the processor overlaps the square roots, divisions and exponentials of different
 * elements, instead of waiting on one element's chain. Every element's arithmetic is the
 * same sequence as before, and the sums run in the same order, so the results are the same
 * to the last bit. */
typedef struct {
    double ax[BED_MAX_SECTORS], ay[BED_MAX_SECTORS], az[BED_MAX_SECTORS];
    double nx[BED_MAX_SECTORS], ny[BED_MAX_SECTORS], nz[BED_MAX_SECTORS];
    double gap[BED_MAX_SECTORS], den[BED_MAX_SECTORS], pr[BED_MAX_SECTORS];
    double dF[3][BED_MAX_SECTORS];
} Ring;

/* the ray p + t n from each element against the concave's cones rho = a + b z (first piece
 * hit; NAN: none) */
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
static inline void ring_gaps(Ring *g, long m, const double *S, long nseg, const double *X) {
    for (long j = 0; j < m; j++) g->gap[j] = NAN;
    for (long k = nseg - 1; k >= 0; k--) {  /* the last assignment is the first piece hit */
        double a = S[4 * k], b = S[4 * k + 1];
        double lo = k == 0 ? -INFINITY : S[4 * k + 2], hi = k == nseg - 1 ? INFINITY : S[4 * k + 3];
        for (long j = 0; j < m; j++) {
            double p0 = X[0] + g->ax[j], p1 = X[1] + g->ay[j], p2 = X[2] + g->az[j];
            double n0 = g->nx[j], n1 = g->ny[j], n2 = g->nz[j];
            double ez = a + b * p2;
            double qa = n0 * n0 + n1 * n1 - b * b * n2 * n2;
            double qb = 2.0 * (p0 * n0 + p1 * n1 - b * n2 * ez);
            double qc = p0 * p0 + p1 * p1 - ez * ez;
            double disc = qb * qb - 4.0 * qa * qc;
            double tk = (-qb + sqrt(disc > 0.0 ? disc : 0.0)) / (2.0 * qa);
            double zk = p2 + tk * n2;
            g->gap[j] = (zk >= lo && zk <= hi) ? tk : g->gap[j];
        }
    }
}

#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__) && !defined(__clang__)
/* an AVX2 build of the whole call beside the baseline one, chosen at load time; the same
 * operations in the same order (no FMA, sums in element order), so the same bits */
__attribute__((target_clones("avx2", "default")))
#endif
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
    static _Thread_local Ring g;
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
    /* one ring at a time: its elements' arms, normals and gaps first (the refilling bed
     * needs the ring's open side before any pressure), then their pressures */
    for (long r0 = 0; r0 < n; r0 += sectors) {
        long m = sectors < n - r0 ? sectors : n - r0;
        const double *Px = P + r0, *Py = Px + n, *Pz = Py + n;
        const double *Nx = N + r0, *Ny = Nx + n, *Nz = Ny + n;
        for (long j = 0; j < m; j++) {  /* arm R·P and normal R·N, base axes */
            g.ax[j] = R[0] * Px[j] + R[1] * Py[j] + R[2] * Pz[j];
            g.ay[j] = R[3] * Px[j] + R[4] * Py[j] + R[5] * Pz[j];
            g.az[j] = R[6] * Px[j] + R[7] * Py[j] + R[8] * Pz[j];
            g.nx[j] = R[0] * Nx[j] + R[1] * Ny[j] + R[2] * Nz[j];
            g.ny[j] = R[3] * Nx[j] + R[4] * Ny[j] + R[5] * Nz[j];
            g.nz[j] = R[6] * Nx[j] + R[7] * Ny[j] + R[8] * Nz[j];
        }
        ring_gaps(&g, m, S, nseg, X);
        double g_open = 0.0;
        if (refill) {  /* the ring's largest gap now: two Fourier harmonics (material.py) */
            double a0 = 0, c1r = 0, c1i = 0, c2r = 0, c2i = 0;
            for (long j = 0; j < m; j++) {
                double c = cs[j], s = sn[j], gj = g.gap[j];
                a0 += gj;
                c1r += gj * c; c1i += gj * s;
                c2r += gj * (c * c - s * s); c2i += gj * 2.0 * c * s;
            }
            a0 /= sectors; c1r *= 2.0 / sectors; c1i *= 2.0 / sectors;
            c2r *= 2.0 / sectors; c2i *= 2.0 / sectors;
            double m2 = c1r * c1r + c1i * c1i;
            /* Re(C2 conj(C1)^2), conj(C1)^2 = (c1r^2 - c1i^2) - 2 i c1r c1i */
            double re = c2r * (c1r * c1r - c1i * c1i) + c2i * 2.0 * c1r * c1i;
            g_open = a0 + sqrt(m2) + re / (m2 + BED_OPEN_SIDE_GUARD * BED_OPEN_SIDE_GUARD);
        }
        /* each element's pressure: compression ratio, fill and closing steps */
        double inv_vcl = 1.0 / vcl;
        for (long j = 0; j < m; j++) g.den[j] = refill ? g_open : G[r0 + j];
        for (long j = 0; j < m; j++) {
            double t = g.gap[j];
            double pz = X[2] + g.az[j];
            double zh = pz + t * g.nz[j];
            double v0 = Xd[0] + w[1] * g.az[j] - w[2] * g.ay[j];
            double v1 = Xd[1] + w[2] * g.ax[j] - w[0] * g.az[j];
            double v2 = Xd[2] + w[0] * g.ay[j] - w[1] * g.ax[j];
            double rate = -(v0 * g.nx[j] + v1 * g.ny[j] + v2 * g.nz[j]);
            double s0 = 1.0 - t / g.den[j];
            double s = 0.5 * (s0 + sqrt(s0 * s0 + BED_RATIO_SMOOTHING * BED_RATIO_SMOOTHING));
            double xa = fill_k * (zh - bottom), xb = fill_k * (fill - pz), xc = -rate * inv_vcl;
            double na, da, nb, db, nc, dc;
            step_parts(xa, &na, &da);
            step_parts(xb, &nb, &db);
            step_parts(xc, &nc, &dc);
            double pr = scale * s * (k1 + k2 * s) * ((na * nb * nc) / (da * db * dc));
            pr = (xa < -20.0 || xb < -20.0 || xc < -20.0) ? 0.0 : pr;
            g.pr[j] = pr;
            double f = -pr * A[r0 + j];
            g.dF[0][j] = f * g.nx[j]; g.dF[1][j] = f * g.ny[j]; g.dF[2][j] = f * g.nz[j];
        }
        if (pressure)
            for (long j = 0; j < m; j++) pressure[r0 + j] = g.pr[j];
        for (long j = 0; j < m; j++) {  /* the sums, in the elements' order */
            double d0 = g.dF[0][j], d1 = g.dF[1][j], d2 = g.dF[2][j];
            double a0 = g.ax[j], a1 = g.ay[j], a2 = g.az[j];
            F[0] += d0; F[1] += d1; F[2] += d2;
            M[0] += a1 * d2 - a2 * d1;
            M[1] += a2 * d0 - a0 * d2;
            M[2] += a0 * d1 - a1 * d0;
        }
    }
    for (int i = 0; i < 3; i++) {
        Q[i] = F[i];
        Q[3 + i] = E[i] * M[0] + E[3 + i] * M[1] + E[6 + i] * M[2]; /* E^T M */
    }
}
