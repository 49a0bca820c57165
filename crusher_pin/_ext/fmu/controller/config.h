/* crusher_controller.fmu's model (model.c beside it): its state and what the FMU can do (after
 * Reference-FMUs' config.h). Its variables are vars.h, written by crusher_pin.fmu with the
 * model description; the observer's matrices and the bed model are data.c. */
#ifndef CRUSHER_FMU_CONTROLLER_CONFIG_H
#define CRUSHER_FMU_CONTROLLER_CONFIG_H

#define FMU_MODEL_STATE ControllerState
#define FMU_ALLOCATES_AFTER_INSTANTIATION 1 /* one block, when initialization ends */

typedef struct {
    int handle;    /* the compiled controller (crusher_chain.h), 0: none yet */
    double Phi[9], Gamma[3], L[3]; /* the constant-disturbance observer at the parameters' rate
                                      and bandwidth (data.c's for a harmonic one) */
} ControllerState;

#endif
