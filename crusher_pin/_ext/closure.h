/* Closed-form loop closure of the crusher's legs: the same algorithm as
 * crusher_pin.machine.model.Crusher.tree_state and Crusher.loop_drift.
 *
 * Geometry: CLOSURE_NGEOM doubles: base hinge points b_i (6x3, base frame), base hinge
 * frames H_i (6x3x3 row major, hinge axes -> base axes), mantle hinge points a_i (6x3,
 * mantle frame). Leg joint values per leg: (q_x, q_y, l): the universal joint's two angles
 * [rad] and the actuator length [m]; rates likewise.
 */
#ifndef CRUSHER_CLOSURE_H
#define CRUSHER_CLOSURE_H

#define CLOSURE_NGEOM 90

/* legs (6x3) closing on mantle position p and rotation R (3x3 row major); with pd (mantle
 * velocity, base axes) and om (angular velocity, base axes) not NULL, their rates too. */
void closure_legs(const double *geom, const double *p, const double *R, const double *pd,
                  const double *om, double *legs, double *rates);

/* largest |leg tip - mantle anchor| over the legs (6x3 joint values) [m] */
double closure_drift(const double *geom, const double *legs, const double *p, const double *R);

/* The tree configuration q (25: 18 leg joints, then the mantle's position and quaternion
 * x y z w) moved onto the loops: quaternion normalised, every leg re-closed; returns the loop
 * drift of q before that [m]. */
double closure_close(const double *geom, const double *q, double *out);

#endif
