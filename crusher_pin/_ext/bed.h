/* The material bed's load on the mantle, compiled: the same algorithm as
 * crusher_pin.loads.material.MaterialLoad (gap along the mantle normal to the concave cones,
 * the closing rate -v.n, compression ratio against the ring's open-side gap (refilling: the
 * ring's largest gap now, from its first two Fourier harmonics over the sectors; or fixed
 * settings), closing and fill weights, the
 * pressure integrated to a force at O1 and a moment about O1, returned as the generalized
 * force on X).
 *
 * A bed is one vector of doubles:
 *   {n, nseg, k1, k2, bottom, fill, fill_k, closing_speed, scale, refill (0/1), sectors,
 *    points[3n], normals[3n] (mantle frame, by component: x[n], y[n], z[n]), areas[n], open[n],
 *    seg[4 nseg] = {a, b, z0, z1}}
 * Elements are ring-major: element e is ring e / sectors, sector e % sectors at azimuth
 * (k + 1/2) 2 pi / sectors; open[] is used when refill is 0.
 */
#ifndef CRUSHER_BED_H
#define CRUSHER_BED_H

#define BED_HEADER 11
#define BED_MAX_SECTORS 512 /* as crusher_pin.machine.chamber.MAX_SECTORS */
#define BED_OPEN_SIDE_GUARD 1e-9 /* as crusher_pin.loads.material.OPEN_SIDE_GUARD */
#define BED_RATIO_SMOOTHING 0.01 /* as crusher_pin.loads.material.RATIO_SMOOTHING */

/* Number of doubles a bed of n elements and nseg concave pieces takes. */
long bed_size(long n, long nseg);

/* Q (6) at (X, Xd); when pressure is not NULL it receives each element's pressure [Pa]. */
void bed_load(const double *bed, const double *X, const double *Xd, double *Q,
              double *pressure);

#endif
