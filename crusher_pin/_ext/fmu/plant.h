/* The crusher as a co-simulation FMU's model (plant.c): its state between communication
 * points. */
#ifndef CRUSHER_FMU_PLANT_H
#define CRUSHER_FMU_PLANT_H

#include "lagrange.h"

typedef struct {
    Params p;           /* the machine, read from the parameters at initialization */
    double y[12];       /* (X, Xd) [m, rad, m/s, rad/s] */
    double f[12];       /* dy/dt at y under the last inputs (first-same-as-last) */
    int f_valid;        /* f belongs to y and the inputs now */
    double h;           /* [s] the integrator's next substep */
    double tau[6];      /* [N] the inputs f was evaluated with */
    long substeps, rejected, evaluations;
} PlantState;

#endif
