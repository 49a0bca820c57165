/* One stage of the closed loop, compiled: the same algorithm as the NumPy path of
 * crusher_pin.sim.closed_loop.ClosedLoop (readout of the task state, the implicit feedback
 * solve, the legs' rates from the loop closure and dq/dt).
 *
 * The state y = (q, v_m): q (STAGE_NQ) holds the 18 leg joints first (leg 1 hinge x,
 * hinge y, length, leg 2 ...) and the mantle free-flyer (p, quaternion x y z w) last;
 * v_m (6) is the mantle's twist (v, omega) in mantle axes. v (STAGE_NV) is the tree
 * velocity handed to Pinocchio: 18 leg rates, then v_m.
 */
#ifndef CRUSHER_STAGE_H
#define CRUSHER_STAGE_H

#include "lagrange.h"

#define STAGE_NQ 25
#define STAGE_NV 24
#define STAGE_NY 31

/* A law called back (a user's own law, in Python through the engine): tau (6) at time t, pose
 * X, rates Xd and reference ref (18); with dtau not NULL also dtau/dXd (6x6 row major).
 * Returns 0, or -2 when it failed (it has reported why: a Python exception). */
typedef int (*StageLawFn)(void *ctx, double t, const double *X, const double *Xd,
                          const double *ref, double *tau, double *dtau);

typedef struct {
    const double *geometry;   /* closure.h */
    Params model;             /* the controller's Lagrange model */
    const double *law;        /* laws.h, or NULL for held forces or a called law */
    StageLawFn call;          /* a called law (law NULL), or NULL */
    void *ctx;                /* its context */
    int implicit;             /* the called law gives dtau/dXd (Newton); else it acts explicitly */
    double t;                 /* the stage's time [s], for a called law */
} Stage;

/* The task state of y: X (6), R (3x3 row major), Xd (6). */
void stage_readout(const double *y, double *X, double *R, double *Xd);

/* Forces (the law at ref, the called law, or tau as given when there is none), the tree
 * velocity v and dq/dt of state y. Returns 0, -1 when the law's Jacobian is singular, -2 when
 * a called law failed. */
int stage_evaluate(const Stage *s, const double *ref, const double *y, double *tau, double *v,
                   double *qdot, double *X, double *Xd, double *R);

/* The implicit stage: y = r + c (0, A tau(y)), tau from the law at ref (Newton from the guess
 * in Xd, overwritten by the solution) or as given when the law is NULL. A called law that
 * gives its derivative is solved for the same way; one that does not acts explicitly: y = r
 * and tau the law's at r (the caller passes A = 0 then: f_I vanishes and the scheme is its
 * explicit part). Fills y, tau, v, dq/dt, X, R. Returns Newton's iterations, -1 when it
 * failed, -2 when a called law failed. */
int stage_implicit(const Stage *s, const double *ref, const double *r, double c,
                   const double *A, double *Xd, double *y, double *tau, double *v,
                   double *qdot, double *X, double *R);

/* dq/dt (STAGE_NQ) of mantle twist w at configuration q with mantle rotation R: the legs'
 * rates from the loop closure (linear in w). */
void stage_twist_rates(const Stage *s, const double *q, const double *R, const double *w,
                       double *qdot);

/* The precession reference (crusher_pin.control.trajectory.PrecessionTrajectory) at time t:
 * traj = {d, theta, omega, z of the suspension point, soft start T_s [s] (0: none), start pose
 * X_0 (6)} (STAGE_NTRAJ); fills ref = {X_d, Xd_d, Xdd_d} (18). */
#define STAGE_NTRAJ 11
void stage_precession(const double *traj, double t, double *ref);

/* The LOCAL wrench (f, m) on the mantle of a generalized force d on X (f in base axes,
 * d[3:] = E^T m_base): (R^T f, R^T E^-T d[3:]). */
void stage_wrench(const double *R, const double *theta, const double *d, double *w);

#endif
