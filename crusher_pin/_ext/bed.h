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
 *    per ring (rings = n / sectors, each by component): radius[rings], height[rings],
 *    normal_radial[rings], normal_z[rings], area[rings] (of each of its elements),
 *    open[rings] (its fixed open-side setting, used when refill is 0),
 *    per sector: cos[sectors], sin[sectors], cos2[sectors], sin2[sectors] of its azimuth
 *    phi = (k + 1/2) 2 pi / sectors and of 2 phi,
 *    seg[4 nseg] = {a, b, z0, z1}}
 * The mantle grid is a surface of revolution (crusher_pin.machine.chamber.Chamber): element e
 * is ring e / sectors, sector e % sectors, at (radius cos, radius sin, height) in the mantle
 * frame with the outward normal (normal_radial cos, normal_radial sin, normal_z).
 */
#ifndef CRUSHER_BED_H
#define CRUSHER_BED_H

#define BED_HEADER 11
#define BED_MAX_SECTORS 512 /* as crusher_pin.machine.chamber.MAX_SECTORS */
#define BED_OPEN_SIDE_GUARD 1e-9 /* as crusher_pin.loads.material.OPEN_SIDE_GUARD */
#define BED_RATIO_SMOOTHING 0.01 /* as crusher_pin.loads.material.RATIO_SMOOTHING */

/* Number of doubles a bed of n elements in rings of `sectors` and nseg concave pieces takes. */
long bed_size(long n, long nseg, long sectors);

/* 1 when b (len doubles) is a packed bed of a sane size: 1 <= n <= 1e7 elements, 1 <= nseg
 * <= 1e4 pieces, refill 0 or 1, 1 <= sectors <= BED_MAX_SECTORS dividing n, a finite header
 * and bed_size(n, nseg, sectors) values; else 0 */
int bed_check(const double *b, long len);

/* Q (6) at (X, Xd); when pressure is not NULL it receives each element's pressure [Pa]. */
void bed_load(const double *bed, const double *X, const double *Xd, double *Q,
              double *pressure);

#endif
