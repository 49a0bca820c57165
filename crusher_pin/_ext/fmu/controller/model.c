/* The digital controller as a co-simulation FMU (crusher_controller.fmu): the compiled step of
 * crusher_chain.h (the leg readings' forward kinematics on the controller's own hinge points
 * less its encoder offsets, the extended state observer, the law with the bed model fed
 * forward when it has one, the delay line), the same step `simulate` runs.
 *
 * One doStep is one sample: at the communication point t [s] it reads the inputs l1 ... l6 (the
 * encoders' readings [m], taken at t) and sets the outputs tau1 ... tau6 to the command acting
 * from t to t + h (after the delay line; with delay 0 the one just computed) and the estimates
 * of the pose and its rate. Its step must be the period of its parameter sample_rate; the
 * constant-disturbance observer is discretised at that rate and bandwidth here (the closed
 * forms of observer.transition and current_gains), a harmonic one was by the export.
 *
 * The controller's memory is taken once, when initialization ends (crusher_chain_new), and
 * released at fmi2Terminate, fmi2Reset or fmi2FreeInstance; a step allocates nothing. At most
 * CHAIN_MAX_HANDLES (64) controllers exist at once in one process.
 */
#include <math.h>
#include <string.h>

#include "crusher_chain.h"
#include "lagrange.h"
#include "model.h"

extern const double fmu_Phi[], fmu_Gamma[], fmu_L[], fmu_fvec[];
extern const int fmu_states;
extern const double fmu_bed[];
extern const long fmu_bed_length;

int model_reset(Instance *c) {
    memset(&c->model, 0, sizeof c->model);
    return 0;
}

int model_initialize(Instance *c) {
    ControllerState *s = &c->model;
    const double *r = c->r;
    int delay = c->i[FMU_I_DELAY], hold = c->i[FMU_I_HOLD];
    if (delay < 0 || delay > CHAIN_MAX_DELAY) {
        fmu_log(c, FMU_ERROR, "delay = %d samples: it must be in [0, %d]", delay, CHAIN_MAX_DELAY);
        return -1;
    }
    if (hold != 0 && hold != 1) {
        fmu_log(c, FMU_ERROR, "hold = %d: it must be 0 or 1", hold);
        return -1;
    }
    if (!(r[FMU_R_STROKE_MIN] > 0.0 && r[FMU_R_STROKE_MAX] > r[FMU_R_STROKE_MIN])) {
        fmu_log(c, FMU_ERROR, "stroke_min = %g m, stroke_max = %g m: not a stroke",
                r[FMU_R_STROKE_MIN], r[FMU_R_STROKE_MAX]);
        return -1;
    }
    double rate = r[FMU_R_RATE_HZ], wo = r[FMU_R_OBSERVER_BANDWIDTH];
    if (!(rate >= 1e-3 && rate <= 1e7) || !(wo > 0.0 && isfinite(wo))) {
        fmu_log(c, FMU_ERROR, "sample_rate = %g Hz, observer_bandwidth = %g rad/s: the rate must "
                "be in [1e-3, 1e7] Hz (observer.RATE_RANGE), the bandwidth finite and > 0",
                rate, wo);
        return -1;
    }
    const double *Phi = fmu_Phi, *Gamma = fmu_Gamma, *L = fmu_L;
    if (fmu_states == 3) {  /* as observer.transition and observer.current_gains, term by term */
        double T = 1.0 / rate, b = exp(-wo * T);
        double P[9] = {1.0, T, 0.5 * T * T, 0.0, 1.0, T, 0.0, 0.0, 1.0};
        double G[3] = {0.5 * T * T, T, 0.0};
        double K[3] = {1.0 - pow(b, 3.0), 1.5 * pow(1.0 - b, 2.0) * (1.0 + b) / T,
                       pow(1.0 - b, 3.0) / pow(T, 2.0)};
        memcpy(s->Phi, P, sizeof P);
        memcpy(s->Gamma, G, sizeof G);
        memcpy(s->L, K, sizeof K);
        Phi = s->Phi;
        Gamma = s->Gamma;
        L = s->L;
    }
    crusher_chain_config cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.rate = rate;
    cfg.law = FMU_LAW;
    cfg.law_vector = r + FMU_R_LAW;
    cfg.law_length = FMU_LAW_LENGTH;
    cfg.model = r + FMU_R_MODEL;
    cfg.stroke_min = r[FMU_R_STROKE_MIN];
    cfg.stroke_max = r[FMU_R_STROKE_MAX];
    cfg.trajectory = r + FMU_R_TRAJECTORY;
    cfg.offsets = r + FMU_R_OFFSETS;
    cfg.pose_input = 0;
    cfg.delay = delay;
    cfg.states = fmu_states;
    cfg.Phi = Phi;
    cfg.Gamma = Gamma;
    cfg.L = L;
    cfg.fvec = fmu_fvec;
    cfg.bed = fmu_bed_length > 0 ? fmu_bed : NULL;
    cfg.bed_length = fmu_bed_length;
    cfg.bed_ramp = r[FMU_R_BED_RAMP];
    cfg.lead = (delay + 0.5) / rate;  /* as DigitalController.lead */
    cfg.X0 = r + FMU_R_X0;
    cfg.Xd0 = r + FMU_R_XD0;
    cfg.hold = hold;
    int h = crusher_chain_new(&cfg);
    if (h < 0) {
        fmu_log(c, FMU_ERROR, "the controller's settings are refused: %s",
                crusher_chain_message(h));
        return -1;
    }
    s->handle = h;
    double X[6], Xd[6], f[6], applied[6];
    crusher_chain_state(h, X, Xd, f, applied);
    for (int k = 0; k < 6; k++) {
        c->r[FMU_R_COMMAND + k] = hold ? applied[k] : 0.0;
        c->r[FMU_R_ESTIMATE + k] = X[k];
        c->r[FMU_R_RATE_ESTIMATE + k] = Xd[k];
    }
    return 0;
}

int model_step(Instance *c, double t, double h) {
    ControllerState *s = &c->model;
    double period = 1.0 / c->r[FMU_R_RATE_HZ];
    if (fabs(h - period) > 1e-9 * period) {
        fmu_log(c, FMU_ERROR, "a step of %.9g s: the controller samples at %g Hz, its "
                "communication step must be %.9g s (re-export for another rate)", h,
                c->r[FMU_R_RATE_HZ], period);
        return -1;
    }
    double command[6], X[6], Xd[6], f[6], applied[6];
    int it = crusher_chain_step(s->handle, t, c->r + FMU_R_READING, command);
    if (it < 0) {
        const double *l = c->r + FMU_R_READING;
        fmu_log(c, FMU_ERROR, "the sample at t = %.9g s is refused: %s (readings %.9f %.9f %.9f "
                "%.9f %.9f %.9f m, stroke [%.6f, %.6f] m)", t, crusher_chain_message(it), l[0],
                l[1], l[2], l[3], l[4], l[5], c->r[FMU_R_STROKE_MIN], c->r[FMU_R_STROKE_MAX]);
        return -1;
    }
    crusher_chain_state(s->handle, X, Xd, f, applied);
    for (int k = 0; k < 6; k++) {
        c->r[FMU_R_COMMAND + k] = applied[k];
        c->r[FMU_R_ESTIMATE + k] = X[k];
        c->r[FMU_R_RATE_ESTIMATE + k] = Xd[k];
    }
    c->i[FMU_I_ITERATIONS] = it;
    return 0;
}

int model_restore(Instance *c) {
    fmu_log(c, FMU_ERROR, "the controller cannot restore an FMU state");
    return -1;
}

void model_terminate(Instance *c) {
    if (c->model.handle > 0) crusher_chain_free(c->model.handle);
    c->model.handle = 0;
}
