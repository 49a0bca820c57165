/* The FMI 3.0 co-simulation interface over a model (model.h): the same state machine and error
 * paths as glue.c (FMI 2.0), for importers of FMI 3.0. Written after the Modelica Association's
 * Reference-FMUs (src/fmi3Functions.c).
 *
 * Value references are one namespace in FMI 3.0: the Float64 variables are 0 ... FMU_NR - 1
 * (the model's Reals), the Int32 ones FMU_NR ... FMU_NR + FMU_NI - 1, and the independent
 * variable "time" FMU_NR + FMU_NI. FMU states are the plant's (common.c). The FMU has no event
 * mode, no clocks, no derivatives and no model exchange or scheduled execution: those calls
 * return fmi3Error with a logged line, as every wrong call does.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

#define VR_TIME (FMU_NR + FMU_NI)

int fmu_log(Instance *c, int s, const char *fmt, ...) {
    if (c == NULL || c->logger == NULL) return s;
    if (s == FMU_OK && !c->logging) return s;
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    c->logger(c->environment, (fmi3Status)s, s == FMU_ERROR ? "logStatusError" : "logAll", text);
    return s;
}

static fmi3Status fail(Instance *c, const char *what) {
    fmu_log(c, FMU_ERROR, "%s", what);
    return fmi3Error;
}

static fmi3Status failed(Instance *c) {
    c->phase = FMU_FAILED;
    return fmi3Error;
}

#define CHECK(c) \
    if ((c) == NULL) return fmi3Error
#define UNSUPPORTED(name, why) \
    do { \
        CHECK(instance); \
        return fail((Instance *)instance, name ": " why); \
    } while (0)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[]) {
    Instance *c = instance;
    CHECK(c);
    (void)nCategories;
    (void)categories;
    c->logging = loggingOn ? 1 : 0;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String token,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback logMessage) {
    (void)token;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL)
        logMessage(env, fmi3Error, "logStatusError", "this FMU is for co-simulation only (no "
                   "model exchange)");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String token,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (token == NULL || strcmp(token, FMU_GUID) != 0 || eventModeUsed) {
        if (logMessage != NULL)
            logMessage(env, fmi3Error, "logStatusError", eventModeUsed
                       ? "this FMU has no event mode (hasEventMode is false)"
                       : "the instantiation token is not this FMU's: its model description "
                         "and binary do not belong together");
        return NULL;
    }
    Instance *c = calloc(1, sizeof(Instance));
    if (c == NULL) return NULL;
    snprintf(c->name, sizeof c->name, "%s", instanceName != NULL ? instanceName : "");
    c->environment = env;
    c->logger = logMessage;
    c->logging = loggingOn ? 1 : 0;
    fmu_set_starts(c);
    c->phase = FMU_INSTANTIATED;
    if (model_reset(c) != 0) {
        free(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String token, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)token;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(env, fmi3Error, "logStatusError", "this FMU is for co-simulation only (no "
                   "scheduled execution)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *c = instance;
    if (c == NULL) return;
    model_terminate(c);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *c = instance;
    CHECK(c);
    (void)toleranceDefined;
    (void)tolerance;  /* the integrator's tolerance is the plant's parameter "tolerance" */
    (void)stopTimeDefined;
    (void)stopTime;
    if (c->phase != FMU_INSTANTIATED)
        return fail(c, "fmi3EnterInitializationMode: only after instantiation or reset");
    if (!isfinite(startTime))
        return fail(c, "fmi3EnterInitializationMode: the start time is not finite");
    c->start_time = c->time = startTime;
    c->phase = FMU_INITIALIZING;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *c = instance;
    CHECK(c);
    if (c->phase != FMU_INITIALIZING)
        return fail(c, "fmi3ExitInitializationMode: not in initialization mode");
    if (model_initialize(c) != 0) return failed(c);
    c->phase = FMU_STEPPING;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3EnterEventMode", "this FMU has no event mode");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *c = instance;
    CHECK(c);
    return fmu_terminate(c, "fmi3Terminate") == 0 ? fmi3OK : fmi3Error;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *c = instance;
    CHECK(c);
    return fmu_reset(c) == 0 ? fmi3OK : fmi3Error;
}

/* -- get and set ---------------------------------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    Instance *c = instance;
    CHECK(c);
    if (nvr > 0 && (vr == NULL || values == NULL)) return fail(c, "fmi3GetFloat64: NULL array");
    if (nValues != nvr) return fail(c, "fmi3GetFloat64: every variable is a scalar (nValues "
                                       "must be nValueReferences)");
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] == VR_TIME) {
            values[k] = c->time;
        } else if (vr[k] < FMU_NR) {
            values[k] = c->r[vr[k]];
        } else {
            fmu_log(c, FMU_ERROR, "fmi3GetFloat64: no Float64 of value reference %u",
                    (unsigned)vr[k]);
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    Instance *c = instance;
    CHECK(c);
    if (nvr > 0 && (vr == NULL || values == NULL)) return fail(c, "fmi3GetInt32: NULL array");
    if (nValues != nvr) return fail(c, "fmi3GetInt32: every variable is a scalar");
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < FMU_NR || vr[k] >= FMU_NR + FMU_NI) {
            fmu_log(c, FMU_ERROR, "fmi3GetInt32: no Int32 of value reference %u",
                    (unsigned)vr[k]);
            return fmi3Error;
        }
        values[k] = c->i[vr[k] - FMU_NR];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Instance *c = instance;
    CHECK(c);
    if (nvr > 0 && (vr == NULL || values == NULL)) return fail(c, "fmi3SetFloat64: NULL array");
    if (nValues != nvr) return fail(c, "fmi3SetFloat64: every variable is a scalar");
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] == VR_TIME) return fail(c, "fmi3SetFloat64: time is independent: it cannot "
                                             "be set");
        if (vr[k] >= FMU_NR) {
            fmu_log(c, FMU_ERROR, "fmi3SetFloat64: no Float64 of value reference %u",
                    (unsigned)vr[k]);
            return fmi3Error;
        }
        if (!fmu_settable(c, "fmi3SetFloat64", vr[k], fmu_real_kind[vr[k]])
            || !fmu_finite(c, "fmi3SetFloat64", vr[k], values[k]))
            return fmi3Error;
    }
    for (size_t k = 0; k < nvr; k++) c->r[vr[k]] = values[k];
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    Instance *c = instance;
    CHECK(c);
    if (nvr > 0 && (vr == NULL || values == NULL)) return fail(c, "fmi3SetInt32: NULL array");
    if (nValues != nvr) return fail(c, "fmi3SetInt32: every variable is a scalar");
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < FMU_NR || vr[k] >= FMU_NR + FMU_NI) {
            fmu_log(c, FMU_ERROR, "fmi3SetInt32: no Int32 of value reference %u",
                    (unsigned)vr[k]);
            return fmi3Error;
        }
        if (!fmu_settable(c, "fmi3SetInt32", vr[k], fmu_integer_kind[vr[k] - FMU_NR]))
            return fmi3Error;
    }
    for (size_t k = 0; k < nvr; k++) c->i[vr[k] - FMU_NR] = values[k];
    return fmi3OK;
}

/* the types this FMU has none of: a call with variables is an error */
#define NO_TYPE(Get, T, Tname) \
    fmi3Status fmi3##Get##Tname(fmi3Instance instance, const fmi3ValueReference vr[], \
                                size_t nvr, T values[], size_t nValues) { \
        (void)vr; \
        (void)values; \
        (void)nValues; \
        CHECK(instance); \
        return nvr == 0 ? fmi3OK : fail((Instance *)instance, "fmi3" #Get #Tname ": this FMU " \
                                        "has no " #Tname " variable"); \
    }
NO_TYPE(Get, fmi3Float32, Float32)
NO_TYPE(Get, fmi3Int8, Int8)
NO_TYPE(Get, fmi3UInt8, UInt8)
NO_TYPE(Get, fmi3Int16, Int16)
NO_TYPE(Get, fmi3UInt16, UInt16)
NO_TYPE(Get, fmi3UInt32, UInt32)
NO_TYPE(Get, fmi3Int64, Int64)
NO_TYPE(Get, fmi3UInt64, UInt64)
NO_TYPE(Get, fmi3Boolean, Boolean)
NO_TYPE(Get, fmi3String, String)
NO_TYPE(Set, const fmi3Float32, Float32)
NO_TYPE(Set, const fmi3Int8, Int8)
NO_TYPE(Set, const fmi3UInt8, UInt8)
NO_TYPE(Set, const fmi3Int16, Int16)
NO_TYPE(Set, const fmi3UInt16, UInt16)
NO_TYPE(Set, const fmi3UInt32, UInt32)
NO_TYPE(Set, const fmi3Int64, Int64)
NO_TYPE(Set, const fmi3UInt64, UInt64)
NO_TYPE(Set, const fmi3Boolean, Boolean)
NO_TYPE(Set, const fmi3String, String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK(instance);
    return nvr == 0 ? fmi3OK : fail(instance, "fmi3GetBinary: this FMU has no Binary variable");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK(instance);
    return nvr == 0 ? fmi3OK : fail(instance, "fmi3SetBinary: this FMU has no Binary variable");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)vr;
    (void)values;
    CHECK(instance);
    return nvr == 0 ? fmi3OK : fail(instance, "fmi3GetClock: this FMU has no clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)vr;
    (void)values;
    CHECK(instance);
    return nvr == 0 ? fmi3OK : fail(instance, "fmi3SetClock: this FMU has no clock");
}

/* -- what the FMU does not do ----------------------------------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr,
                                               size_t *n) {
    (void)vr;
    (void)n;
    UNSUPPORTED("fmi3GetNumberOfVariableDependencies", "not provided "
                "(providesPerElementDependencies is false)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t n) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)n;
    UNSUPPORTED("fmi3GetVariableDependencies", "not provided");
}

void *fmu_alloc(Instance *c, size_t n) {
    (void)c;
    return calloc(1, n);
}

void fmu_release(Instance *c, void *p) {
    (void)c;
    free(p);
}

#define STATUS(x) ((x) == 0 ? fmi3OK : fmi3Error)

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *s) {
    CHECK(instance);
    return STATUS(fmu_get_state(instance, "fmi3GetFMUState", s));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) {
    CHECK(instance);
    return STATUS(fmu_set_state(instance, "fmi3SetFMUState", s));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *s) {
    CHECK(instance);
    return STATUS(fmu_free_state(instance, "fmi3FreeFMUState", s));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t *n) {
    CHECK(instance);
    (void)s;
    if (!FMU_CAN_SAVE_STATE || n == NULL)
        return fail(instance, "fmi3SerializedFMUStateSize: no FMU states here, or NULL size");
    *n = fmu_state_bytes();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte b[],
                                 size_t n) {
    CHECK(instance);
    return STATUS(fmu_serialize(instance, "fmi3SerializeFMUState", s, b, n));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte b[], size_t n,
                                   fmi3FMUState *s) {
    CHECK(instance);
    return STATUS(fmu_deserialize(instance, "fmi3DeserializeFMUState", b, n, s));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                        const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED("fmi3GetDirectionalDerivative", "not provided");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    UNSUPPORTED("fmi3GetAdjointDerivative", "not provided");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3EnterConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3ExitConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    (void)qualifiers;
    UNSUPPORTED("fmi3GetIntervalDecimal", "this FMU has no clock");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    UNSUPPORTED("fmi3GetIntervalFraction", "this FMU has no clock");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                               size_t nvr, fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    UNSUPPORTED("fmi3GetShiftDecimal", "this FMU has no clock");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    UNSUPPORTED("fmi3GetShiftFraction", "this FMU has no clock");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    UNSUPPORTED("fmi3SetIntervalDecimal", "this FMU has no clock");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    UNSUPPORTED("fmi3SetIntervalFraction", "this FMU has no clock");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    UNSUPPORTED("fmi3SetShiftDecimal", "this FMU has no clock");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    UNSUPPORTED("fmi3SetShiftFraction", "this FMU has no clock");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    UNSUPPORTED("fmi3EvaluateDiscreteStates", "this FMU has no event mode");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *needed,
                                    fmi3Boolean *terminate, fmi3Boolean *nominalsChanged,
                                    fmi3Boolean *valuesChanged, fmi3Boolean *nextDefined,
                                    fmi3Float64 *next) {
    (void)needed;
    (void)terminate;
    (void)nominalsChanged;
    (void)valuesChanged;
    (void)nextDefined;
    (void)next;
    UNSUPPORTED("fmi3UpdateDiscreteStates", "this FMU has no event mode");
}

/* model exchange */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3EnterContinuousTimeMode", "co-simulation only");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSet,
                                       fmi3Boolean *enter, fmi3Boolean *terminate) {
    (void)noSet;
    (void)enter;
    (void)terminate;
    UNSUPPORTED("fmi3CompletedIntegratorStep", "co-simulation only");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    UNSUPPORTED("fmi3SetTime", "co-simulation only");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    (void)x;
    (void)n;
    UNSUPPORTED("fmi3SetContinuousStates", "co-simulation only");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 d[], size_t n) {
    (void)d;
    (void)n;
    UNSUPPORTED("fmi3GetContinuousStateDerivatives", "co-simulation only");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 e[], size_t n) {
    (void)e;
    (void)n;
    UNSUPPORTED("fmi3GetEventIndicators", "co-simulation only");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x;
    (void)n;
    UNSUPPORTED("fmi3GetContinuousStates", "co-simulation only");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x;
    (void)n;
    UNSUPPORTED("fmi3GetNominalsOfContinuousStates", "co-simulation only");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)n;
    UNSUPPORTED("fmi3GetNumberOfEventIndicators", "co-simulation only");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)n;
    UNSUPPORTED("fmi3GetNumberOfContinuousStates", "co-simulation only");
}

/* -- co-simulation ----------------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    UNSUPPORTED("fmi3EnterStepMode", "this FMU has no event mode: it is in step mode after "
                "initialization");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    UNSUPPORTED("fmi3GetOutputDerivatives", "not provided (maxOutputDerivativeOrder 0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *c = instance;
    CHECK(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->time;
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (fmu_check_step(c, "fmi3DoStep", t, h) != 0) return fmi3Error;
    if (model_step(c, t, h) != 0) return failed(c);
    c->time = t + h;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->time;
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    UNSUPPORTED("fmi3ActivateModelPartition", "co-simulation only");
}
