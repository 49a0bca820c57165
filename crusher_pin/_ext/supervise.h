/* The supervisor beside the compiled controller step (crusher_chain.h): the same algorithm
 * as crusher_pin.control.chain.supervisor.Supervisor (the tested reference, whose docstring
 * says what it detects and does), in fixed memory. chain.c calls it at three points of a
 * sample: sup_screen on the readings before the forward kinematics, sup_check on the
 * observer's disturbance estimate as leg forces, sup_disturbance for the estimate the law
 * gets; sup_reference reshapes the reference the law tracks.
 *
 * The packed settings (CHAIN_SUP_* in crusher_chain.h): the 15 SupervisorParameters in their
 * declared order, the legs' rating [N], the gyration's period [s] (0: no baseline), its
 * centre pose (6), the number n of facing poses (0 ... CHAIN_SUP_FACING), then n poses (6
 * each) and their open sides' azimuths [rad] (n). */
#ifndef CRUSHER_SUPERVISE_H
#define CRUSHER_SUPERVISE_H

#include "crusher_chain.h"

#define SUP_NPARAM 15

typedef struct {
    double arm, jump, quiet, freeze, force_fraction, isolation, overload_fraction;
    double retract_m, retract_s, clear_s, return_s, stop_s, before_s, return_factor;
    double baseline_lag, rating, period, centre[6];
    int nfacing;
    double facing[CHAIN_SUP_FACING][6], open_side[CHAIN_SUP_FACING];
    /* the state (Supervisor.reset) */
    int excluded[6], any_excluded;
    double rezero[6], rezeroed_at[6];
    int has_last;
    double last[6], frozen_since[6], frozen_ref[6], frozen_lag[6];
    int has_track;                  /* the tracking envelope (Supervisor.tracking) */
    double tracking[6], t_track;
    int retracting;                 /* the chamber opened or a stop: (start, end, span) */
    double r_start, r_end, r_span;  /* r_end NaN: not returning */
    int has_hold;
    double hold[6];
    int stopping;
    int overload;                   /* an overload open */
    int overload_event;             /* its record's index, or -1 (the record full) */
    double overload_cleared;        /* [s] when the last overload cleared, NaN: none */
    int quiet_on;
    double quiet_since;
    int hist_head, hist_count, hist_cap; /* the ring of (t, f) of the last before_s */
    double hist_t[CHAIN_SUP_HISTORY], hist_f[CHAIN_SUP_HISTORY][6];
    int has_before;
    double f_before[6];
    int events;                     /* detections so far (the record keeps the first ones) */
    int version;                    /* changes with every new or cleared detection */
    crusher_chain_event record[CHAIN_SUP_EVENTS];
    double residual_max, innovation_max; /* the fault-free envelope [N], [m] */
    /* the residual's baseline: (t, |r|) of the window and its lag in a ring (cap entries,
     * n pushed so far, entered: the first not yet lag old), each leg's running maximum a
     * monotonic queue of ring indices (head ... tail); the baseline held through an overload */
    long cap, n, entered, head[6], tail[6];
    double *bt, *br;                /* (cap), (cap x 6) */
    long *queue;                    /* (6 x cap) */
    int has_held;
    double held[6];
} Sup;

/* Read the packed settings (length doubles) at sample rate [Hz], allocating the baseline's
 * window; 0, or CHAIN_E_ARGUMENT / CHAIN_E_NONFINITE / CHAIN_E_FULL (no memory). The state
 * starts as Supervisor.reset's. */
int sup_init(Sup *s, const double *packed, long length, double rate);

/* Release what sup_init allocated (safe on a zeroed or released Sup). */
void sup_release(Sup *s);

/* The reference {X, Xd, Xdd} (18) reshaped in place by the actions taken (Supervisor.reference). */
void sup_reference(const Sup *s, double t, double *ref);

/* Supervisor.screen: readings (6, may hold NaN: missing) checked against the predicted leg
 * readings, legs the prediction's leg lengths (without the offsets), ref_legs the
 * reference's leg lengths at t; the readings the estimator may use written to out. */
void sup_screen(Sup *s, double t, const double *readings, const double *predicted,
                const double *legs, const double *ref_legs, double *out);

/* Supervisor.check: residual [N] (6), wrench (6) = M f. */
void sup_check(Sup *s, double t, const double *residual, const double *wrench);

/* Supervisor.disturbance: f (6) recorded; the estimate the law gets written to out. */
void sup_disturbance(Sup *s, double t, const double *f, double *out);

#endif
