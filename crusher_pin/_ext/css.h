/* The closed-side setting of the chamber, compiled: the same algorithm as
 * crusher_pin.machine.chamber.Chamber.closed_side (the smallest gap, along the mantle's outward
 * normal to the concave cones, of the discharge ring over its circumference: a first search
 * on `azimuths` azimuths, then `refinements` parabola steps, each 8x narrower).
 *
 * A chamber is one vector of doubles:
 *   {azimuths, refinements, r, slope, discharge, nseg, seg[4 nseg] = {a, b, z0, z1}}
 * with r and slope the mantle profile's radius and slope at the discharge height (mantle
 * frame) and the concave's pieces as cones rho = a + b z over [z0, z1] (base frame).
 */
#ifndef CRUSHER_CSS_H
#define CRUSHER_CSS_H

#define CSS_HEADER 6
#define CSS_MAX_AZIMUTHS 1024

/* 1 when c (len doubles) is a well-formed chamber vector, else 0 */
int css_check(const double *c, long len);

/* out[k]: the closed-side setting [m] at pose X[6 k .. 6 k + 5] [m, rad], k < n */
void css_closed_side(const double *c, long n, const double *X, double *out);

#endif
