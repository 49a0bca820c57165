/* The crusher's Lagrange model in C: the same algorithm as crusher_pin/machine/lagrange.py
 * (docs/lagrange.md), one state at a time. No Python, no Pinocchio.
 *
 * Parameters come as LAGRANGE_NPARAM doubles: b (6x3, base hinges), pts (7x3: mantle hinges
 * a_1..a_6 and the CoM, mantle frame), mass, Ixx, Iyy, Izz, m1, s1, m2, s2, g.
 */
#ifndef CRUSHER_LAGRANGE_H
#define CRUSHER_LAGRANGE_H

#define LAGRANGE_NPARAM 48

typedef struct {
    const double *b, *pts;
    double mass, I[3], m1, s1, m2, s2, g, k1;
} Params;

typedef struct {
    double cb, sb, cg, sg;
    double E[3][3], Iw[3][3];
    double P[7][3];     /* R * points, base axes */
    double u[6][3], l[6];
} Pose;

/* read the parameter vector */
void lagrange_unpack(const double *q, Params *p);

/* the pose-dependent part, then M, G, J from it, and c(X, U) = C(X, U) U for a velocity U */
void lagrange_pose(const Params *p, const double *X, Pose *st);
void lagrange_mass(const Params *p, const Pose *st, double *M);
void lagrange_gravity(const Params *p, const Pose *st, double *G);
void lagrange_jacobian(const Pose *st, double *J);
void lagrange_quadratic(const Params *p, const Pose *st, const double *U, double *c);

/* C(X, Xd) w by polarization: (c(Xd + w) - c(Xd - w)) / 4 */
void lagrange_coriolis_product(const Params *p, const Pose *st, const double *Xd,
                               const double *w, double *cw);

/* M (6x6 row major), cw = C(X, Xd) w (C(X, Xd) Xd when w is NULL), G (6), J (6x6) */
void lagrange_terms(const Params *p, const double *X, const double *Xd, const double *w,
                    double *M, double *cw, double *G, double *J);

#endif
