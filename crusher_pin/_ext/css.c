/* See css.h. */
#include "css.h"

#include <math.h>
#include <stddef.h>

int css_check(const double *c, long len) {
    if (c == NULL || len < CSS_HEADER) return 0;
    for (long i = 0; i < len; i++)
        if (!isfinite(c[i])) return 0;
    if (!(c[0] >= 3 && c[0] <= CSS_MAX_AZIMUTHS && c[0] == (long)c[0])) return 0;
    if (!(c[1] >= 0 && c[1] <= 30 && c[1] == (long)c[1])) return 0;
    if (!(c[2] > 0 && c[5] >= 1 && c[5] <= 1000 && c[5] == (long)c[5])) return 0;
    return len == CSS_HEADER + 4 * (long)c[5];
}

/* the gap of the discharge ring at the mantle azimuth whose cosine and sine are cs, sn
 * (Chamber._ray of discharge_gaps) */
static double gap_at(const double *c, const double *R, const double *X, double cs, double sn) {
    double r = c[2], slope = c[3], zd = c[4];
    long nseg = (long)c[5];
    const double *S = c + CSS_HEADER;
    double k = 1.0 / sqrt(1.0 + slope * slope);
    double pts[3] = {r * cs, r * sn, zd}, nrm[3] = {k * cs, k * sn, -slope * k};
    double p[3], n[3];
    for (int i = 0; i < 3; i++) {
        p[i] = (pts[0] * R[3 * i] + pts[1] * R[3 * i + 1] + pts[2] * R[3 * i + 2]) + X[i];
        n[i] = nrm[0] * R[3 * i] + nrm[1] * R[3 * i + 1] + nrm[2] * R[3 * i + 2];
    }
    double t = NAN;
    for (long q = 0; q < nseg; q++) { /* the first piece whose heights hold the hit wins */
        double a = S[4 * q], b = S[4 * q + 1];
        double lo = q == 0 ? -INFINITY : S[4 * q + 2];
        double hi = q == nseg - 1 ? INFINITY : S[4 * q + 3];
        double e = a + b * p[2];
        double A = n[0] * n[0] + n[1] * n[1] - b * b * n[2] * n[2];
        double B = 2.0 * (p[0] * n[0] + p[1] * n[1] - b * n[2] * e);
        double C = p[0] * p[0] + p[1] * p[1] - e * e;
        double disc = B * B - 4.0 * A * C;
        double tk = (-B + sqrt(disc > 0.0 ? disc : 0.0)) / (2.0 * A);
        double zk = p[2] + tk * n[2];
        if (isnan(t) && zk >= lo && zk <= hi) t = tk;
    }
    return t;
}

static double gap(const double *c, const double *R, const double *X, double phi) {
    return gap_at(c, R, X, cos(phi), sin(phi));
}

void css_closed_side(const double *c, long n, const double *X, double *out) {
    long m = (long)c[0], steps = (long)c[1];
    double cs[CSS_MAX_AZIMUTHS], sn[CSS_MAX_AZIMUTHS], h0 = 2.0 * M_PI / m;
    for (long j = 0; j < m; j++) { /* the first search's azimuths, once for every pose */
        cs[j] = cos(h0 * j);
        sn[j] = sin(h0 * j);
    }
    for (long k = 0; k < n; k++) {
        const double *x = X + 6 * k;
        double ca = cos(x[3]), sa = sin(x[3]), cb = cos(x[4]), sb = sin(x[4]);
        double cg = cos(x[5]), sg = sin(x[5]);
        double R[9] = {cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa,
                       sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa,
                       -sb, cb * sa, cb * ca};
        double h = 2.0 * M_PI / m, best = 0.0, low = INFINITY;
        for (long j = 0; j < m; j++) { /* the first smallest, as numpy.argmin */
            double g = gap_at(c, R, x, cs[j], sn[j]);
            if (g < low || (isnan(g) && !isnan(low))) {
                low = g;
                best = h * j;
                if (isnan(g)) break;
            }
        }
        for (long s = 0; s < steps; s++) {
            double g0 = gap(c, R, x, best + h * -1.0), g1 = gap(c, R, x, best + h * 0.0);
            double g2 = gap(c, R, x, best + h * 1.0);
            double curve = g0 - 2.0 * g1 + g2;
            double step = curve > 0 ? 0.5 * h * (g0 - g2) / curve : 0.0;
            best = best + (step < -h ? -h : step > h ? h : step);
            h /= 8.0;
        }
        out[k] = gap(c, R, x, best);
    }
}
