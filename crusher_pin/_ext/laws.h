/* The controllers' laws in C, and the implicit feedback solve of a stage: the same
 * algorithms as crusher_pin/controllers/ and crusher_pin.sim.closed_loop.solve_feedback.
 *
 * A law is a vector of doubles: {0, Kp[6], Kd[6], limit} for computed torque, and
 * {1, alpha, K, rho = beta*rho_f, eps, limit} for the robust law; limit > 0 saturates every
 * force at +-limit [N] (their derivatives vanish there), 0 leaves them free. A reference is
 * {X_d[6], Xd_d[6], Xdd_d[6]}.
 */
#ifndef CRUSHER_LAWS_H
#define CRUSHER_LAWS_H

#include "lagrange.h"

#define LAW_CTC 0
#define LAW_ROBUST 1
#define LAW_NPARAM_CTC 14
#define LAW_NPARAM_ROBUST 6

#define FEEDBACK_TOLERANCE 1e-10
#define FEEDBACK_MAX_ITER 30

/* tau = J^-T F and, when not NULL, dtau/dX and dtau/dXd (6x6 row major). Returns 0, or -1
 * when J is singular. */
int law_linearize(const Params *p, const double *law, const double *X, const double *Xd,
                  const double *ref, double *tau, double *dtau_dX, double *dtau_dXd);

/* tau = J^-T F of the law at (X, Xd) from the model terms already evaluated there (the pose
 * st, M, G, J and cxd = C(X, Xd) Xd): the same numbers as law_linearize, without evaluating the
 * pose terms again (the digital controller's step needs them for its observer too). Returns 0,
 * or -1 when J is singular. */
int law_forces(const Params *p, const double *law, const Pose *st, const double *M,
               const double *G, const double *J, const double *cxd, const double *X,
               const double *Xd, const double *ref, double *tau);

/* A law's forces as a function of the rates alone (the pose and the reference held): tau (6)
 * at Xd and, when dtau is not NULL, dtau/dXd (6x6 row major). Returns 0, or a negative status
 * of its own (which the solve below returns as it is). */
typedef int (*RateLaw)(void *ctx, const double *Xd, double *tau, double *dtau);

/* Solve Xd - c B tau(Xd) = b by damped Newton from the guess in Xd (overwritten), for any
 * rate law; tau receives the forces. Returns the number of iterations, -1 when it did not
 * converge, or the law's own negative status. */
int newton_feedback(RateLaw law, void *ctx, const double *B, double c, const double *b,
                    double *Xd, double *tau);

/* Solve Xd - c B tau(Xd) = b by damped Newton from the guess in Xd (overwritten); tau
 * receives the forces. Returns the number of iterations, or -1 when it did not converge. */
int feedback_solve(const Params *p, const double *law, const double *X, const double *ref,
                   const double *B, double c, const double *b, double *Xd, double *tau);

/* x = A^-1 y for an n x n row-major A (destroyed) and m right-hand sides in y (n x m,
 * overwritten by x); partial pivoting. Returns 0, or -1 when A is singular. */
int solve_small(int n, int m, double *A, double *y);

#endif
