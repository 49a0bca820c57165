/* crusher_plant.fmu's model (model.c beside it): its state between communication points and
 * what the FMU can do (after Reference-FMUs' config.h). Its variables (sizes, value references,
 * start values) are vars.h, written by crusher_pin.fmu with the model description. */
#ifndef CRUSHER_FMU_PLANT_CONFIG_H
#define CRUSHER_FMU_PLANT_CONFIG_H

#include "lagrange.h"

#define FMU_MODEL_STATE PlantState
#define FMU_ALLOCATES_AFTER_INSTANTIATION 0 /* nothing, ever */

typedef struct {
    Params p;           /* the machine, read from the parameters at initialization */
    double y[12];       /* (X, Xd) [m, rad, m/s, rad/s] */
    double f[12];       /* dy/dt at y under the last inputs (first-same-as-last) */
    int f_valid;        /* f belongs to y and the inputs now */
    double h;           /* [s] the integrator's next substep */
    double tau[6];      /* [N] the inputs f was evaluated with */
    long substeps;      /* accepted substeps since initialization (the output "substeps") */
} PlantState;

#endif
