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

/* -- FMU states: a copy of the instance (a model that can: FMU_CAN_SAVE_STATE) ---------------- */

#define STATE_MAGIC 0x48535243u /* "CRSH" */

static int no_states(Instance *c, const char *api) {
    fmu_log(c, FMU_ERROR, "%s: this FMU cannot save its state (its model description says so: "
            "the controller's memory lives outside the instance)", api);
    return -1;
}

int fmu_get_state(Instance *c, const char *api, void **s) {
    if (!FMU_CAN_SAVE_STATE) return no_states(c, api);
    if (s == NULL) {
        fmu_log(c, FMU_ERROR, "%s: NULL state pointer", api);
        return -1;
    }
    Instance *copy = *s != NULL ? *s : fmu_alloc(c, sizeof(Instance));  /* or overwrite it */
    if (copy == NULL) {
        fmu_log(c, FMU_ERROR, "%s: out of memory", api);
        return -1;
    }
    memcpy(copy, c, sizeof *c);
    *s = copy;
    return 0;
}

int fmu_set_state(Instance *c, const char *api, const void *s) {
    if (!FMU_CAN_SAVE_STATE) return no_states(c, api);
    if (s == NULL) {
        fmu_log(c, FMU_ERROR, "%s: NULL state", api);
        return -1;
    }
    Instance keep = *c;  /* the instance's own identity: its name, callbacks, logging */
    memcpy(c, s, sizeof *c);
    memcpy(c->name, keep.name, sizeof c->name);
#ifdef FMU_FMI3
    c->environment = keep.environment;
    c->logger = keep.logger;
#else
    c->cb = keep.cb;
#endif
    c->logging = keep.logging;
    return model_restore(c);
}

int fmu_free_state(Instance *c, const char *api, void **s) {
    if (!FMU_CAN_SAVE_STATE) return no_states(c, api);
    if (s != NULL && *s != NULL) {
        fmu_release(c, *s);
        *s = NULL;
    }
    return 0;
}

size_t fmu_state_bytes(void) { return 2 * sizeof(unsigned) + sizeof(Instance); }

int fmu_serialize(Instance *c, const char *api, const void *s, unsigned char *b, size_t n) {
    if (!FMU_CAN_SAVE_STATE) return no_states(c, api);
    if (s == NULL || b == NULL || n < fmu_state_bytes()) {
        fmu_log(c, FMU_ERROR, "%s: a NULL state or buffer, or a buffer under %lu bytes", api,
                (unsigned long)fmu_state_bytes());
        return -1;
    }
    unsigned head[2] = {STATE_MAGIC, (unsigned)sizeof(Instance)};
    memcpy(b, head, sizeof head);
    memcpy(b + sizeof head, s, sizeof(Instance));
    return 0;
}

int fmu_deserialize(Instance *c, const char *api, const unsigned char *b, size_t n, void **s) {
    if (!FMU_CAN_SAVE_STATE) return no_states(c, api);
    unsigned head[2] = {0, 0};
    if (b != NULL && n >= sizeof head) memcpy(head, b, sizeof head);
    if (s == NULL || b == NULL || n != fmu_state_bytes() || head[0] != STATE_MAGIC
        || head[1] != sizeof(Instance)) {
        fmu_log(c, FMU_ERROR, "%s: these %lu bytes are not a state this FMU serialized on this "
                "platform", api, (unsigned long)n);
        return -1;
    }
    Instance *copy = fmu_alloc(c, sizeof(Instance));
    if (copy == NULL) {
        fmu_log(c, FMU_ERROR, "%s: out of memory", api);
        return -1;
    }
    memcpy(copy, b + sizeof head, sizeof(Instance));
    if (copy->phase < FMU_INSTANTIATED || copy->phase > FMU_FAILED) {
        fmu_release(c, copy);
        fmu_log(c, FMU_ERROR, "%s: the bytes hold no valid phase", api);
        return -1;
    }
    *s = copy;
    return 0;
}
