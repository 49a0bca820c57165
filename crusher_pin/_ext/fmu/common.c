/* What the FMI 2.0 and 3.0 glues (glue.c, glue3.c) share: the start values, whether a variable
 * may be set now, the checks of a step. Each logs through the glue's own fmu_log. */
#include <math.h>
#include <string.h>

#include "model.h"

void fmu_set_starts(Instance *c) {
    memcpy(c->r, fmu_real_start, sizeof c->r);
    for (int k = 0; k < FMU_NI; k++) c->i[k] = fmu_integer_start[k];
}

int fmu_settable(Instance *c, const char *setter, unsigned vr, int kind) {
    if (c->phase == FMU_FAILED || c->phase == FMU_TERMINATED) {
        fmu_log(c, FMU_ERROR, "%s: the instance has %s", setter,
                c->phase == FMU_FAILED ? "failed (reset it)" : "terminated");
        return 0;
    }
    if (kind == FMU_K_OUTPUT || kind == FMU_K_CALCULATED) {
        fmu_log(c, FMU_ERROR, "%s: value reference %u is %s: it cannot be set", setter, vr,
                kind == FMU_K_OUTPUT ? "an output" : "fixed by the export (re-export to change "
                                                      "it)");
        return 0;
    }
    if (kind == FMU_K_PARAMETER && c->phase == FMU_STEPPING) {
        fmu_log(c, FMU_ERROR, "%s: value reference %u is a fixed parameter: set it before "
                "the initialization ends", setter, vr);
        return 0;
    }
    return 1;
}

int fmu_finite(Instance *c, const char *setter, unsigned vr, double v) {
    if (isfinite(v)) return 1;
    fmu_log(c, FMU_ERROR, "%s: %s = %g is not a finite number", setter, fmu_real_name[vr], v);
    return 0;
}

int fmu_check_step(Instance *c, const char *api, double t, double h) {
    if (c->phase != FMU_STEPPING) {
        fmu_log(c, FMU_ERROR, "%s: %s", api, c->phase == FMU_FAILED
                ? "the instance has failed (reset it)" : "not initialized (end the "
                  "initialization first) or terminated");
        return -1;
    }
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0)) {
        fmu_log(c, FMU_ERROR, "%s: a step of %g s from t = %g s: the step size must be finite "
                "and > 0", api, h, t);
        return -1;
    }
    if (fabs(t - c->time) > 1e-9 * (1.0 + fabs(t))) {
        fmu_log(c, FMU_ERROR, "%s: a step from t = %.12g s, but the FMU is at t = %.12g s (no "
                "FMU states to roll back to)", api, t, c->time);
        return -1;
    }
    return 0;
}

int fmu_terminate(Instance *c, const char *api) {
    if (c->phase != FMU_STEPPING && c->phase != FMU_FAILED) {
        fmu_log(c, FMU_ERROR, "%s: only after initialization", api);
        return -1;
    }
    model_terminate(c);
    c->phase = FMU_TERMINATED;
    return 0;
}

int fmu_reset(Instance *c) {
    model_terminate(c);
    fmu_set_starts(c);
    c->time = c->start_time = 0.0;
    c->phase = FMU_INSTANTIATED;
    if (model_reset(c) == 0) return 0;
    c->phase = FMU_FAILED;
    return -1;
}
