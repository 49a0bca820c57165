/* What the FMI co-simulation glues (glue.c: FMI 2.0, glue3.c: FMI 3.0) need of a model (one
 * folder a model, as the Reference-FMUs keep them: plant/ and controller/, each its config.h
 * and model.c).
 *
 * Every variable of an FMU lives in one of two arrays of its instance, indexed by its value
 * reference: r (the Reals) and i (the Integers). vars.h, written by crusher_pin.fmu from the
 * same table as the model description, gives their number (FMU_NR, FMU_NI), each one's kind
 * (FMU_K_*), its start value (the exported machine's), the blocks the model reads (FMU_R_*
 * offsets) and the model's identity (FMU_MODEL_IDENTIFIER, FMU_GUID). So the description lists
 * exactly the variables the code has: both come from one table.
 *
 * Nothing is allocated after instantiation: the instance (arrays and the model's state) is one
 * block, from the environment's allocateMemory (FMI 2.0) or calloc (FMI 3.0, which has none).
 */
#ifndef CRUSHER_FMU_MODEL_H
#define CRUSHER_FMU_MODEL_H

/* the kinds of a variable */
#define FMU_K_PARAMETER 0  /* causality parameter, variability fixed: set before initialization */
#define FMU_K_INPUT 1      /* causality input: set at any time after instantiation */
#define FMU_K_OUTPUT 2     /* causality output: read only */
#define FMU_K_CALCULATED 3 /* a constant: read only, fixed by the export */

/* the statuses the model logs with (FMI 2.0's and 3.0's have these values) */
#define FMU_OK 0
#define FMU_ERROR 3

#include "vars.h" /* FMU_FMI3 defined: an FMI 3.0 FMU (glue3.c), else FMI 2.0 (glue.c); it
                     * includes the model's config.h (its state, FMU_MODEL_STATE) */

#ifdef FMU_FMI3
#include "fmi3Functions.h"
#else
#include "fmi2Functions.h"
#endif

/* the instance's phase */
#define FMU_INSTANTIATED 0 /* after fmi2Instantiate, fmi2Reset */
#define FMU_INITIALIZING 1 /* between enter and exit initialization mode */
#define FMU_STEPPING 2     /* after exit initialization mode */
#define FMU_TERMINATED 3
#define FMU_FAILED 4       /* after an error: only get, reset and free are allowed */

typedef struct {
    char name[128];
#ifdef FMU_FMI3
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
#else
    fmi2CallbackFunctions cb;
#endif
    int logging;
    int phase;
    double start_time, time;
    double r[FMU_NR];
    int i[FMU_NI > 0 ? FMU_NI : 1];
    FMU_MODEL_STATE model;  /* the model's state (its config.h) */
} Instance;

/* Logs a message of status s (FMU_ERROR, FMU_OK) in category "logStatusError" or "logAll";
 * errors are always logged, the others with logging on. Returns s. (Each glue has its own.) */
int fmu_log(Instance *c, int s, const char *fmt, ...);

/* common.c: the start values into the arrays; whether variable vr of kind may be set now by
 * setter ("fmi2SetReal", ...), 1 or 0 after logging why; whether Real vr's value v is finite,
 * likewise; a doStep's checks (initialized, h finite and > 0, from the FMU's time), 0 or -1
 * after logging why. */
void fmu_set_starts(Instance *c);
int fmu_settable(Instance *c, const char *setter, unsigned vr, int kind);
int fmu_finite(Instance *c, const char *setter, unsigned vr, double v);
int fmu_check_step(Instance *c, const char *api, double t, double h);
/* FMU states (common.c; FMU_CAN_SAVE_STATE, vars.h, says whether the model can): a state is a
 * copy of the instance, allocated by fmu_alloc and released by fmu_release (each glue's: the
 * environment's allocator in FMI 2.0, calloc in 3.0); set keeps the instance's own name,
 * callbacks and logging and lets the model re-point into its arrays (model_restore). Each
 * returns 0, or -1 after logging why (api names the FMI call). */
void *fmu_alloc(Instance *c, size_t n);
void fmu_release(Instance *c, void *p);
int fmu_get_state(Instance *c, const char *api, void **s);
int fmu_set_state(Instance *c, const char *api, const void *s);
int fmu_free_state(Instance *c, const char *api, void **s);
size_t fmu_state_bytes(void);
int fmu_serialize(Instance *c, const char *api, const void *s, unsigned char *b, size_t n);
int fmu_deserialize(Instance *c, const char *api, const unsigned char *b, size_t n, void **s);

/* fmi2/3Terminate and Reset's work (api names the call): 0, or -1 after logging why */
int fmu_terminate(Instance *c, const char *api);
int fmu_reset(Instance *c);

/* The model's part (each returns 0, or -1 after logging why with fmu_log):
 * model_reset: the state at instantiation and at fmi2Reset (parameters at their start values
 *   already); model_initialize: at fmi2ExitInitializationMode, the parameters checked and the
 *   state made from them, its outputs set; model_step: one communication step from t [s] of
 *   h > 0 [s], the inputs held over it, the outputs at t + h; model_terminate: release. */
int model_reset(Instance *c);
int model_initialize(Instance *c);
int model_restore(Instance *c); /* after an FMU state was set: re-point into the arrays */
int model_step(Instance *c, double t, double h);
void model_terminate(Instance *c);

#endif
