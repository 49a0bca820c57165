/* The digital controller's step in C: what a real-time loop calls once per sample, without
 * Python. The same algorithm as crusher_pin.control.chain.DigitalController (the tested
 * reference): leg readings -> forward kinematics (Newton, warm-started, the controller's own
 * hinge points, its encoder offsets subtracted) -> extended state observer (constant or
 * harmonic disturbance model) -> law (computed torque, the paper's robust law or ADRC, with the
 * bed model fed forward when it has one) -> delay line -> the command. One model evaluation
 * (the Lagrange terms at the estimate) serves the law's feedforward, the bed's and the
 * observer's known input; nothing is allocated after crusher_chain_new.
 *
 * Controllers are handles (small positive integers) into a fixed table, so that a call with
 * a handle that was never made, or was freed, returns CHAIN_E_HANDLE instead of touching
 * freed memory. Not thread-safe: one thread owns the table (a real-time loop does).
 *
 * Units: SI (m, rad, s, N). Poses X = (x, y, z, alpha, beta, gamma), the mantle frame's origin
 * and its Z-Y-X Euler angles in the base frame.
 */
#ifndef CRUSHER_CHAIN_H
#define CRUSHER_CHAIN_H

#define CHAIN_LAW_CTC 0
#define CHAIN_LAW_ROBUST 1
#define CHAIN_LAW_ADRC 2
#define CHAIN_MAX_DELAY 64   /* samples */
#define CHAIN_MAX_STATES 11  /* observer states per coordinate: x, xd, d0 and 4 harmonics */
#define CHAIN_MAX_HANDLES 64
#define CHAIN_MAX_BED 1000000 /* doubles of a packed bed (bed.h) */
#define CHAIN_FK_TOLERANCE 1e-13 /* [m] leg-length residual of the forward kinematics */
#define CHAIN_FK_MAX_ITER 30

/* status codes: 0 or a negative number; crusher_chain_message names it */
#define CHAIN_OK 0
#define CHAIN_E_HANDLE -1    /* no such controller (never made, or freed) */
#define CHAIN_E_ARGUMENT -2  /* a NULL pointer or a setting out of range */
#define CHAIN_E_NONFINITE -3 /* a reading or the time is NaN or infinite */
#define CHAIN_E_STROKE -4    /* a reading (less its offset) outside the legs' stroke */
#define CHAIN_E_KINEMATICS -5 /* the forward kinematics did not converge */
#define CHAIN_E_SINGULAR -6  /* the leg Jacobian or the mass matrix is singular */
#define CHAIN_E_FULL -7      /* every handle is in use */

/* The supervisor (supervise.h; docs/faults.md): its packed settings' size, its fixed memory */
#define CHAIN_SUP_FACING 144   /* facing poses of the gyration */
#define CHAIN_SUP_HISTORY 1024 /* samples of the disturbance estimate kept (before_s) */
#define CHAIN_SUP_EVENTS 64    /* detections recorded (later ones counted, not kept) */
#define CHAIN_SUP_LENGTH(n) (15 + 1 + 1 + 6 + 1 + 7 * (n)) /* the settings, n facing poses */
#define CHAIN_SUP_WINDOW 1000000 /* samples of the residual's baseline window, at most */

/* what a detection was, and what the supervisor did */
#define CHAIN_EVENT_ENCODER 0
#define CHAIN_EVENT_LEG 1
#define CHAIN_EVENT_OVERLOAD 2
#define CHAIN_ACT_REZERO 0   /* an encoder's jump taken off its readings; value: the jump [m] */
#define CHAIN_ACT_MISSING 1  /* a reading missing: excluded, controlled stop */
#define CHAIN_ACT_FROZEN 2   /* a reading frozen: excluded, controlled stop */
#define CHAIN_ACT_JUMPING 3  /* a reading jumping again: excluded, controlled stop */
#define CHAIN_ACT_STOP 4     /* a leg fault: controlled stop */
#define CHAIN_ACT_OPEN 5     /* an overload: the chamber opened; value: the azimuth [rad]
                                (NaN: toward the centre pose) */

typedef struct {
    int kind;            /* CHAIN_EVENT_* */
    int leg;             /* 1 ... 6, 0: none (an overload) */
    int action;          /* CHAIN_ACT_* */
    double detected_at;  /* [s] */
    double cleared_at;   /* [s], NaN: not cleared */
    double value;        /* CHAIN_ACT_*'s */
} crusher_chain_event;

typedef struct {
    double rate;              /* [Hz] the sample rate */
    int law;                  /* CHAIN_LAW_* */
    /* CTC: {0, Kp[6], Kd[6], limit}; robust: {1, alpha, K, rho, eps, limit} (laws.h);
     * ADRC: {kp, kd, limit}; limit [N] > 0 saturates every force, 0 does not */
    const double *law_vector;
    int law_length;
    const double *model;      /* LAGRANGE_NPARAM (lagrange.h): the controller's model and
                                 geometry */
    double stroke_min, stroke_max; /* [m] the legs' stroke, readings outside are refused */
    const double *trajectory; /* STAGE_NTRAJ (stage.h): the reference */
    const double *offsets;    /* [m] (6) the encoder zero offsets the controller believes */
    int pose_input;           /* 1: the step takes the pose itself (an ideal sensor), 0: legs */
    int delay;                /* [samples] 0 ... CHAIN_MAX_DELAY */
    int states;               /* observer states per coordinate, 3 ... CHAIN_MAX_STATES */
    const double *Phi, *Gamma, *L, *fvec; /* (states^2), (states), (states), (states): the
                                 observer's transition, input, gain and f = fvec . z */
    const double *bed;        /* a packed bed (bed.h) or NULL: no bed model */
    long bed_length;
    double bed_ramp;          /* [s] the bed model's feed ramp */
    double lead;              /* [s] how far ahead the bed's wrench is taken */
    const double *X0, *Xd0;   /* the start state (the estimate at power-up) */
    int hold;                 /* 1: the delay line starts at the holding force */
    const double *supervisor; /* the supervisor's packed settings (supervise.h) or NULL: none;
                                 with one, a reading may be NaN (missing): it screens them */
    long supervisor_length;   /* CHAIN_SUP_LENGTH(n) */
    /* the bed estimator (crusher_pin.control.chain.bed_estimator: the bed's factor by
     * recursive least squares) or NULL: none; with one, the bed model's wrench is fed
     * forward times the learnt factor. {lambda in (0, 1], lower, upper, 6 weights, the
     * actuators' limit [N] (0: none): no update while a command acting reaches it, the time
     * [s] it starts learning at} */
    const double *estimator;
    /* the CSS loop (crusher_pin.control.chain.css_loop) or NULL: none; with one, the reference
     * is raised by the height that holds the closed-side setting at its setpoint.
     * {CSS0 [m], k_z, omega T, start [s], n <= CHAIN_CSS_POINTS, times (n), values [m] (n)}
     * and the controller's chamber (css.h) */
    const double *css_loop;
    long css_loop_length;
    /* the harmonic compensator (bed_estimator.py HarmonicCompensator) or NULL: none; it needs
     * the bed model. {H <= CHAIN_REP_HARMONICS, omega [rad/s], lead [s], the actuators'
     * limit [N] (0: none), start [s], gains (re, im) x H} */
    const double *repetitive;
    long repetitive_length;
    const double *chamber;
    long chamber_length;
} crusher_chain_config;
#define CHAIN_EST_LENGTH 11
#define CHAIN_CSS_POINTS 256
#define CHAIN_REP_HARMONICS 16

/* A controller from cfg; returns its handle (> 0) or a negative status. */
int crusher_chain_new(const crusher_chain_config *cfg);

/* One sample at time t [s]: readings (6 leg lengths [m], or the pose with pose_input) in,
 * the newest command [N] (6) out. Returns the forward kinematics' Newton iterations (>= 0)
 * or a negative status; on an error the controller's state is unchanged. */
int crusher_chain_step(int handle, double t, const double *readings, double *command);

/* The state after the last step: pose and rate estimates, disturbance estimate f [m/s^2,
 * rad/s^2], the command acting now (after the delay line) [N]; any pointer may be NULL. */
int crusher_chain_state(int handle, double *X, double *Xd, double *f, double *applied);

/* The supervisor's record: up to capacity detections copied to events (may be NULL with
 * capacity 0); returns how many were detected (>= 0, more than CHAIN_SUP_EVENTS: the later
 * ones not kept) or a negative status. version (may be NULL) changes with every new or
 * cleared detection; envelope (2, may be NULL): the largest leg-force residual [N] and reading
 * innovation [m] seen while armed and before any detection. A controller without a
 * supervisor has none: 0. */
int crusher_chain_events(int handle, crusher_chain_event *events, int capacity, int *version,
                         double *envelope);

/* The leg readings [m] (6) the last step's estimator used: as given, or as its supervisor
 * screened them (a re-zeroed encoder's less its jump, an excluded one's the prediction). */
int crusher_chain_readings(int handle, double *readings);

/* The CSS loop's height offset [m] of the reference (feedforward and integral) at the last
 * sample and the CSS it measured on the estimate [m] (NaN before the first; a controller
 * without one: 0 and NaN). */
int crusher_chain_css(int handle, double *offset, double *measured);

/* The bed estimator's factor theta (1 at the start; a controller without one: 1). */
int crusher_chain_bed_factor(int handle, double *theta);

/* Release a controller; a second call returns CHAIN_E_HANDLE. */
int crusher_chain_free(int handle);

/* The status in words. */
const char *crusher_chain_message(int status);

#endif
