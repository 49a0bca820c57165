/* See bed.h. */
#include "bed.h"

#include <math.h>
#include <stddef.h>

long bed_size(long n, long nseg, long sectors) {
    return BED_HEADER + 6 * (n / sectors) + 4 * sectors + 4 * nseg;
}

int bed_check(const double *b, long len) {
    if (b == NULL || len < BED_HEADER) return 0;
    for (int i = 0; i < BED_HEADER; i++)
        if (!isfinite(b[i])) return 0;
    if (!(b[0] >= 1 && b[0] <= 1e7 && b[0] == (long)b[0] && b[1] >= 1 && b[1] <= 1e4
          && b[1] == (long)b[1]))
        return 0;
    if (!(b[9] == 0.0 || b[9] == 1.0)) return 0;
    if (!(b[10] >= 1 && b[10] <= BED_MAX_SECTORS && b[10] == (long)b[10])) return 0;
    if ((long)b[0] % (long)b[10] != 0) return 0;
    return len == bed_size((long)b[0], (long)b[1], (long)b[10]);
}

/* The smooth steps ½(1 + tanh x) = 1/(1 + e^y), y = −2x, of the pressure, in plain IEEE arithmetic
 * (no library call, no branch: the loop over a ring's elements vectorizes, and every x86-64
 * CPU gives the same bits). e^y = 2^k·e^r, |r| <= ln2/2 (ln2 in two parts), with
 * e^r = (Q + P)/(Q − P) from Cephes' rational form (P = r·P(r²), Q = Q(r²)), so
 * 1/(1 + e^{−2x}) = (Q − P)/((Q − P) + 2^k·(Q + P)): a numerator and a denominator, and the
 * three steps of an element share one division. y is clipped to ±40, where the step is 1 to
 * the last bit; above 40 it is exactly 0 (as material.py's tanh form rounds). Within a few
 * ulp of 1/(1 + exp(−2x)) (tests/test_compiled_bed.py). */
static inline void step_parts(double y, double *num, double *den) {
    y = y > 40.0 ? 40.0 : y < -40.0 ? -40.0 : y;
    const double shifter = 6755399441055744.0; /* 1.5·2^52: adding it rounds to an integer */
    double kd = y * 1.4426950408889634 + shifter;
    union { double d; unsigned long long i; } kb = {kd};
    kd -= shifter;
    double r = (y - kd * 0.693147180559890330187) - kd * 5.4979230187083711552e-14;
    double xx = r * r;
    double px = r * ((1.26177193074810590878e-4 * xx + 3.02994407707441961300e-2) * xx
                     + 9.99999999999999999910e-1);
    double qx = ((3.00198505138664455042e-6 * xx + 2.52448340349684104192e-3) * xx
                 + 2.27265548208155028766e-1) * xx + 2.00000000000000000009e0;
    /* 2^k: k sits in kd's low mantissa bits (the shifter's own bits shift out) */
    union { unsigned long long i; double d; } two = {(kb.i << 52) + 0x3FF0000000000000ULL};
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

/* What one call keeps per sector and per element of the current ring (structure of arrays),
 * so that each pass below is a loop over independent elements: the compiler vectorizes the
 * arithmetic and the processor overlaps the square roots, divisions and exponentials of
 * different elements. Points and normals are not stored: each pass forms the components it
 * needs from u (below), which costs less than the loads and stores. */
typedef struct {
    double ux[BED_MAX_SECTORS], uy[BED_MAX_SECTORS], uz[BED_MAX_SECTORS]; /* per sector */
    double gap[BED_MAX_SECTORS], pr[BED_MAX_SECTORS];                     /* per element */
} Work;

/* Four interleaved partial sums of a[j] b[j] (b NULL: of a[j]) over j < m, combined in a
 * fixed order: the same bits with and without vector instructions. */
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
static inline double sum4(const double *a, const double *b, long m) {
    double acc[4] = {0, 0, 0, 0};
    long j = 0;
    for (; j + 4 <= m; j += 4)
        for (int l = 0; l < 4; l++) acc[l] += b ? a[j + l] * b[j + l] : a[j + l];
    for (; j < m; j++) acc[0] += b ? a[j] * b[j] : a[j];
    return (acc[0] + acc[1]) + (acc[2] + acc[3]);
}

/* The grid is a surface of revolution: element (i, j) of ring i (radius r, height zeta,
 * outward normal (k cos phi_j, k sin phi_j, kz) in the mantle frame) sits at
 * (r cos phi_j, r sin phi_j, zeta). So in the base frame its arm is r u_j + zeta R e3 and its
 * normal k u_j + kz R e3, with u_j = R (cos phi_j, sin phi_j, 0) once per sector; its normal
 * velocity v.n is cos phi_j A_i + sin phi_j B_i + C_i with three numbers per ring (the
 * mantle-frame twist against N and P x N = kappa (sin phi, -cos phi, 0), kappa = r kz - zeta
 * k); and the ring's force and moment need only the sums of p, p cos phi and p sin phi over
 * its elements. */
#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__) && !defined(__clang__)
/* an AVX2 build of the whole call beside the baseline one, chosen at load time; the same
 * operations in the same order (no FMA, sums in a fixed order), so the same bits */
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void bed_load(const double *bed, const double *X, const double *Xd, double *Q,
              double *pressure) {
    long n = (long)bed[0], nseg = (long)bed[1];
    double k1 = bed[2], k2 = bed[3], bottom = bed[4], fill = bed[5], fill_k = bed[6];
    double vcl = bed[7], scale = bed[8];
    int refill = bed[9] != 0.0;
    long sectors = (long)bed[10], rings = n / sectors;
    const double *rad = bed + BED_HEADER, *zeta = rad + rings, *kr = zeta + rings;
    const double *kz = kr + rings, *area = kz + rings, *open = area + rings;
    const double *cs = open + rings, *sn = cs + sectors, *c2 = sn + sectors, *s2 = c2 + sectors;
    const double *S = s2 + sectors;
    double R[9], E[9], w[3], V[3], W[3], Fm[3] = {0, 0, 0}, Mm[2] = {0, 0};
    Work g; /* on the stack (20 kB): reentrant, and no thread-local lookups in a shared library */
    rpy(X + 3, R);
    double cb = cos(X[4]), sb = sin(X[4]), cg = cos(X[5]), sg = sin(X[5]);
    E[0] = cg * cb; E[1] = -sg; E[2] = 0.0;
    E[3] = sg * cb; E[4] = cg;  E[5] = 0.0;
    E[6] = -sb;     E[7] = 0.0; E[8] = 1.0;
    for (int i = 0; i < 3; i++) w[i] = E[3 * i] * Xd[3] + E[3 * i + 1] * Xd[4] + E[3 * i + 2] * Xd[5];
    for (int i = 0; i < 3; i++) { /* the twist in the mantle frame, R^T (v, w) */
        V[i] = R[i] * Xd[0] + R[3 + i] * Xd[1] + R[6 + i] * Xd[2];
        W[i] = R[i] * w[0] + R[3 + i] * w[1] + R[6 + i] * w[2];
    }
    for (long j = 0; j < sectors; j++) { /* u_j = R (cos phi_j, sin phi_j, 0) */
        g.ux[j] = R[0] * cs[j] + R[1] * sn[j];
        g.uy[j] = R[3] * cs[j] + R[4] * sn[j];
        g.uz[j] = R[6] * cs[j] + R[7] * sn[j];
    }
    double inv_vcl = 1.0 / vcl;
    for (long i = 0; i < rings; i++) {
        const long m = sectors;
        double r = rad[i], k = kr[i], z = kz[i], ze = zeta[i];
        double o0 = X[0] + ze * R[2], o1 = X[1] + ze * R[5], o2 = X[2] + ze * R[8];
        double m0 = z * R[2], m1 = z * R[5], m2 = z * R[8];
        /* the ray p + t n from each element against the concave's cones rho = a + b z, p and
         * n the element's point and outward normal in the base frame (first piece hit; NAN:
         * none; the last assignment is the first piece hit) */
        for (long j = 0; j < m; j++) g.gap[j] = NAN;
        for (long q = nseg - 1; q >= 0; q--) {
            double a = S[4 * q], b = S[4 * q + 1];
            double lo = q == 0 ? -INFINITY : S[4 * q + 2];
            double hi = q == nseg - 1 ? INFINITY : S[4 * q + 3];
            for (long j = 0; j < m; j++) {
                double p0 = r * g.ux[j] + o0, p1 = r * g.uy[j] + o1, p2 = r * g.uz[j] + o2;
                double n0 = k * g.ux[j] + m0, n1 = k * g.uy[j] + m1, n2 = k * g.uz[j] + m2;
                double ez = a + b * p2;
                double qa = n0 * n0 + n1 * n1 - b * b * n2 * n2;
                double qb = 2.0 * (p0 * n0 + p1 * n1 - b * n2 * ez);
                double qc = p0 * p0 + p1 * p1 - ez * ez;
                double disc = qb * qb - 4.0 * qa * qc;
                double tk = (-qb + sqrt(disc > 0.0 ? disc : 0.0)) / (2.0 * qa);
                double zk = p2 + tk * n2;
                g.gap[j] = (zk >= lo && zk <= hi) ? tk : g.gap[j];
            }
        }
        double den = open[i];
        if (refill) {  /* the ring's largest gap now: two Fourier harmonics (material.py) */
            double a0 = sum4(g.gap, NULL, m), c1r = sum4(g.gap, cs, m);
            double c1i = sum4(g.gap, sn, m), c2r = sum4(g.gap, c2, m), c2i = sum4(g.gap, s2, m);
            a0 /= sectors; c1r *= 2.0 / sectors; c1i *= 2.0 / sectors;
            c2r *= 2.0 / sectors; c2i *= 2.0 / sectors;
            double mm = c1r * c1r + c1i * c1i;
            /* Re(C2 conj(C1)^2), conj(C1)^2 = (c1r^2 - c1i^2) - 2 i c1r c1i */
            double re = c2r * (c1r * c1r - c1i * c1i) + c2i * 2.0 * c1r * c1i;
            den = a0 + sqrt(mm) + re / (mm + BED_OPEN_SIDE_GUARD * BED_OPEN_SIDE_GUARD);
        }
        double inv_den = 1.0 / den, kappa = r * z - ze * k;
        /* -2 v.n / v_closing = cos phi A + sin phi B + C; the steps' exponents -2x */
        double A = -2.0 * ((k * V[0] - kappa * W[1]) * inv_vcl);
        double B = -2.0 * ((k * V[1] + kappa * W[0]) * inv_vcl), C = -2.0 * (z * V[2] * inv_vcl);
        double nk = -2.0 * fill_k;
        for (long j = 0; j < m; j++) { /* each element's pressure: compression, fill, closing */
            double t = g.gap[j], pz = r * g.uz[j] + o2, nz = k * g.uz[j] + m2;
            double zh = pz + t * nz;
            double s0 = 1.0 - t * inv_den;
            double s = 0.5 * (s0 + sqrt(s0 * s0 + BED_RATIO_SMOOTHING * BED_RATIO_SMOOTHING));
            double ya = nk * (zh - bottom), yb = nk * (fill - pz), yc = cs[j] * A + sn[j] * B + C;
            double na, da, nb, db, nc, dc;
            step_parts(ya, &na, &da);
            step_parts(yb, &nb, &db);
            step_parts(yc, &nc, &dc);
            double pr = scale * s * (k1 + k2 * s) * ((na * nb * nc) / (da * db * dc));
            g.pr[j] = (ya > 40.0 || yb > 40.0 || yc > 40.0) ? 0.0 : pr;
        }
        if (pressure)
            for (long j = 0; j < m; j++) pressure[i * sectors + j] = g.pr[j];
        /* the ring's force -area sum p N and moment -area sum p P x N, mantle frame */
        double P0 = sum4(g.pr, NULL, m), Pc = sum4(g.pr, cs, m), Ps = sum4(g.pr, sn, m);
        double fa = -area[i];
        Fm[0] += fa * (k * Pc); Fm[1] += fa * (k * Ps); Fm[2] += fa * (z * P0);
        Mm[0] += fa * (kappa * Ps); Mm[1] -= fa * (kappa * Pc);
    }
    double M[3];
    for (int i = 0; i < 3; i++) { /* to the base frame */
        Q[i] = R[3 * i] * Fm[0] + R[3 * i + 1] * Fm[1] + R[3 * i + 2] * Fm[2];
        M[i] = R[3 * i] * Mm[0] + R[3 * i + 1] * Mm[1];
    }
    for (int i = 0; i < 3; i++) Q[3 + i] = E[i] * M[0] + E[3 + i] * M[1] + E[6 + i] * M[2];
}
