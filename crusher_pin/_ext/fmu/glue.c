/* The FMI 2.0 co-simulation interface over a model (model.h): the functions every FMU exports,
 * their state machine and their error paths. Written after the Modelica Association's
 * Reference-FMUs (src/fmi2Functions.c): one glue, a model per FMU.
 *
 * What an importer gets wrong is refused with fmi2Error and a logged line, never a crash: a
 * NULL instance or array, a value reference that does not exist, a variable set in a phase
 * that does not allow it (a parameter after initialization, an output ever), a NaN or infinite
 * Real, a step of zero or negative size or from the wrong time, a call after an error. FMU
 * states are the plant's (common.c: a copy of the instance, serializable); what the FMU does
 * not do (model exchange, the controller's states, directional and input derivatives) is
 * declared so in the model description and refused the same way.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#define CHECK_INSTANCE(c) \
    if ((c) == NULL) return fmi2Error

int fmu_log(Instance *c, int s, const char *fmt, ...) {
    if (c == NULL || c->cb.logger == NULL) return s;
    if (s == FMU_OK && !c->logging) return s;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    for (char *p = text; *p; p++)  /* the logger takes a format: no directive may survive */
        if (*p == '%') *p = ' ';
    c->cb.logger(c->cb.componentEnvironment, c->name, (fmi2Status)s,
                 s == FMU_ERROR ? "logStatusError" : "logAll", text);
    return s;
}

static fmi2Status fail(Instance *c, const char *fmt, const char *what) {
    fmu_log(c, fmi2Error, fmt, what);
    return fmi2Error;
}

/* an error in the model: the instance is failed from now on */
static fmi2Status failed(Instance *c) {
    c->phase = FMU_FAILED;
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    (void)nCategories;
    (void)categories;
    c->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL)
        return NULL;
    const char *name = instanceName != NULL ? instanceName : "";
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, FMU_GUID) != 0) {
        if (functions->logger != NULL)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              fmuType != fmi2CoSimulation
                              ? "this FMU is for co-simulation only (no model exchange)"
                              : "the GUID is not this FMU's: its model description and binary "
                                "do not belong together");
        return NULL;
    }
    Instance *c = functions->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    memset(c, 0, sizeof *c);
    snprintf(c->name, sizeof c->name, "%s", name);
    c->cb = *functions;
    c->logging = loggingOn ? 1 : 0;
    fmu_set_starts(c);
    c->phase = FMU_INSTANTIATED;
    if (model_reset(c) != 0) {
        functions->freeMemory(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = comp;
    if (c == NULL) return;
    model_terminate(c);
    fmi2CallbackFreeMemory release = c->cb.freeMemory;
    release(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    (void)toleranceDefined;
    (void)tolerance;  /* the integrator's tolerance is the plant's parameter "tolerance" */
    (void)stopTimeDefined;
    (void)stopTime;
    if (c->phase != FMU_INSTANTIATED) return fail(c, "fmi2SetupExperiment: %s", "only after "
                                                  "instantiation or reset");
    if (!isfinite(startTime)) return fail(c, "fmi2SetupExperiment: %s", "the start time is not "
                                          "finite");
    c->start_time = c->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (c->phase != FMU_INSTANTIATED) return fail(c, "fmi2EnterInitializationMode: %s", "only "
                                                  "after instantiation or reset");
    c->phase = FMU_INITIALIZING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (c->phase != FMU_INITIALIZING) return fail(c, "fmi2ExitInitializationMode: %s", "not in "
                                                  "initialization mode");
    if (model_initialize(c) != 0) return failed(c);
    c->phase = FMU_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    return fmu_terminate(c, "fmi2Terminate") == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    return fmu_reset(c) == 0 ? fmi2OK : fmi2Error;
}

/* -- get and set ---------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(c, "fmi2GetReal: %s", "NULL array");
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] >= FMU_NR) {
            fmu_log(c, fmi2Error, "fmi2GetReal: no Real of value reference %u", (unsigned)vr[k]);
            return fmi2Error;
        }
        value[k] = c->r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(c, "fmi2GetInteger: %s", "NULL array");
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] >= FMU_NI) {
            fmu_log(c, fmi2Error, "fmi2GetInteger: no Integer of value reference %u",
                    (unsigned)vr[k]);
            return fmi2Error;
        }
        value[k] = c->i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : fail(c, "fmi2GetBoolean: %s", "this FMU has no Boolean variable");
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : fail(c, "fmi2GetString: %s", "this FMU has no String variable");
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(c, "fmi2SetReal: %s", "NULL array");
    for (size_t k = 0; k < nvr; k++) {  /* all checked before any is set */
        if (vr[k] >= FMU_NR) {
            fmu_log(c, fmi2Error, "fmi2SetReal: no Real of value reference %u", (unsigned)vr[k]);
            return fmi2Error;
        }
        if (!fmu_settable(c, "fmi2SetReal", vr[k], fmu_real_kind[vr[k]])
            || !fmu_finite(c, "fmi2SetReal", vr[k], value[k]))
            return fmi2Error;
    }
    for (size_t k = 0; k < nvr; k++) c->r[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (nvr > 0 && (vr == NULL || value == NULL))
        return fail(c, "fmi2SetInteger: %s", "NULL array");
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] >= FMU_NI) {
            fmu_log(c, fmi2Error, "fmi2SetInteger: no Integer of value reference %u",
                    (unsigned)vr[k]);
            return fmi2Error;
        }
        if (!fmu_settable(c, "fmi2SetInteger", vr[k], fmu_integer_kind[vr[k]]))
            return fmi2Error;
    }
    for (size_t k = 0; k < nvr; k++) c->i[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : fail(c, "fmi2SetBoolean: %s", "this FMU has no Boolean variable");
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : fail(c, "fmi2SetString: %s", "this FMU has no String variable");
}

/* -- FMU states (common.c): the plant's; the controller says why not ------------------------- */

void *fmu_alloc(Instance *c, size_t n) { return c->cb.allocateMemory(1, n); }

void fmu_release(Instance *c, void *p) { c->cb.freeMemory(p); }

#define STATUS(x) ((x) == 0 ? fmi2OK : fmi2Error)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    CHECK_INSTANCE(c);
    return STATUS(fmu_get_state(c, "fmi2GetFMUstate", s));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    CHECK_INSTANCE(c);
    return STATUS(fmu_set_state(c, "fmi2SetFMUstate", s));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    CHECK_INSTANCE(c);
    return STATUS(fmu_free_state(c, "fmi2FreeFMUstate", s));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    CHECK_INSTANCE(c);
    (void)s;
    if (!FMU_CAN_SAVE_STATE || n == NULL)
        return fail(c, "fmi2SerializedFMUstateSize: %s", "no FMU states here, or NULL size");
    *n = fmu_state_bytes();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    CHECK_INSTANCE(c);
    return STATUS(fmu_serialize(c, "fmi2SerializeFMUstate", s, (unsigned char *)b, n));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s) {
    CHECK_INSTANCE(c);
    return STATUS(fmu_deserialize(c, "fmi2DeSerializeFMUstate", (const unsigned char *)b, n,
                                  s));
}

/* -- what the FMU does not do (providesDirectionalDerivative false, no input derivatives) ---- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk,
                                        const fmi2Real dk[], fmi2Real du[]) {
    (void)u;
    (void)nu;
    (void)k;
    (void)nk;
    (void)dk;
    (void)du;
    return fail(c, "fmi2GetDirectionalDerivative: %s", "not supported "
                "(providesDirectionalDerivative is false)");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail(c, "fmi2SetRealInputDerivatives: %s", "not supported (maxOutputDerivativeOrder "
                "0, canInterpolateInputs false): the inputs are held over a step");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return fail(c, "fmi2GetRealOutputDerivatives: %s", "not supported");
}

/* -- co-simulation ----------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (fmu_check_step(c, "fmi2DoStep", t, h) != 0) return fmi2Error;
    if (model_step(c, t, h) != 0) return failed(c);
    c->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return fail(c, "fmi2CancelStep: %s", "doStep never runs asynchronously here");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return fail(c, "fmi2GetStatus: %s", "doStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = c->time;
        return fmi2OK;
    }
    return fail(c, "fmi2GetRealStatus: %s", "only fmi2LastSuccessfulTime");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return fail(c, "fmi2GetIntegerStatus: %s", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *c = comp;
    CHECK_INSTANCE(c);
    if (s == fmi2Terminated && value != NULL) {
        *value = c->phase == FMU_FAILED ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fail(c, "fmi2GetBooleanStatus: %s", "only fmi2Terminated");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return fail(c, "fmi2GetStringStatus: %s", "no string status");
}
