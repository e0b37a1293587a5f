/* FMI 3.0 co-simulation API, written once for every model of the project, on the same
 * model hooks and generated variable tables as the FMI 2.0 layer (fmu/fmi2/fmi2_layer.c):
 * per-function masks of allowed states, value references mapped onto the typed arrays
 * (fmi3_vr.h), the same bounds, relation and restored-state checks (fmu/common/).
 * Co-simulation (no event mode, no intermediate update) and, for a model with continuous
 * states, Model Exchange; the other functions exist and return fmi3Error with a log message.
 * What this file holds is FMI 3.0's own: the signatures, the logger, the value-reference
 * mapping and the calls FMI 2.0 does not have; the bodies both layers share are in
 * fmu/common/ (layer.c, fmu_state.c, model_exchange.c).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "fmu_state.h"
#include "layer.h"
#include "layer_checks.h"
#include "model_exchange.h"
#include "fmi3_vr.h"

/* ---------------------------------------------------------------- logging */

static void log_message(Instance *inst, fmi3Status status, const char *category,
                        const char *fmt, va_list args)
{
    char buf[1024];
    if (!inst || !inst->logger) return;
    vsnprintf(buf, sizeof buf, fmt, args);
    inst->logger(inst->environment, status, category, buf);
}

void log_error(Instance *inst, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    log_message(inst, fmi3Error, "logError", fmt, args);
    va_end(args);
}

void log_event(Instance *inst, const char *fmt, ...)
{
    va_list args;
    if (!inst || !inst->logging_on) return;
    va_start(args, fmt);
    log_message(inst, fmi3OK, "logEvents", fmt, args);
    va_end(args);
}

/* ---------------------------------------------------------------- value references */

/* Every vr[k] one of the `count` variables of a type, its references offset + 0 .. count - 1
 * (or 0, the independent variable time, when `time_ok`); logs and returns 0 for a reference of
 * another type or none, or a count that does not match (every variable is a scalar:
 * nValues == nValueReferences). The shared bodies (fmu/common/layer.c) take variable
 * vr[k] - offset. */
static int valid_vrs(Instance *inst, const char *function, const fmi3ValueReference vr[], size_t nvr,
                     const void *values, size_t nvalues, unsigned int offset, int count, int time_ok)
{
    size_t k;
    if (nvr > 0 && (!vr || !values)) {
        log_error(inst, "%s: null value reference or value array", function);
        return 0;
    }
    if (nvalues != nvr) {
        log_error(inst, "%s: %lu values for %lu scalar variables", function, (unsigned long)nvalues,
                  (unsigned long)nvr);
        return 0;
    }
    for (k = 0; k < nvr; k++) {
        if (time_ok && vr[k] == 0) continue;
        if (vr[k] < offset || vr[k] >= offset + (unsigned int)count) {
            log_error(inst, "%s: unknown value reference %u", function, (unsigned)vr[k]);
            return 0;
        }
    }
    return 1;
}

/* The call allowed in this state, its value references those of one type. */
#define CHECK_CALL(function, mask, offset, count, time_ok)                                        \
    if (!layer_allowed(inst, function, mask) ||                                                   \
        !valid_vrs(inst, function, vr, nvr, values, nValues, offset, count, time_ok)) return fmi3Error

/* ---------------------------------------------------------------- common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    return layer_set_debug_logging((Instance *)c, "fmi3SetDebugLogging", loggingOn);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Instance *inst;
    (void)visible; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)intermediateUpdate;
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    if (resourcePath)
        strncpy(inst->resource_location, resourcePath, sizeof inst->resource_location - 1);
    inst->environment = instanceEnvironment;
    inst->logger = logMessage;
    inst->logging_on = loggingOn ? 1 : 0;
    strncpy(inst->instance_name, instanceName ? instanceName : "", STRING_MAX - 1);
    if (!instanceName || !instanceName[0]) {
        log_error(inst, "fmi3InstantiateCoSimulation: an instance name is required");
        free(inst);
        return NULL;
    }
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        log_error(inst, "fmi3InstantiateCoSimulation: this FMU has no event mode and no intermediate update");
        free(inst);
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        log_error(inst, "fmi3InstantiateCoSimulation: instantiation token '%s' does not match the FMU's '%s'",
                  instantiationToken ? instantiationToken : "(null)", MODEL_GUID);
        free(inst);
        return NULL;
    }
    layer_instantiated(inst, "fmi3InstantiateCoSimulation");
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
#if N_STATES > 0
    Instance *inst = (Instance *)fmi3InstantiateCoSimulation(instanceName, instantiationToken, resourcePath,
                                                             visible, loggingOn, fmi3False, fmi3False, NULL, 0,
                                                             instanceEnvironment, logMessage, NULL);
    if (inst) inst->model_exchange = 1;
    return inst;
#else
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logError",
                   "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    return NULL;
#endif
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logError",
                   "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { layer_free_instance((Instance *)c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined,
                                       fmi3Float64 stopTime)
{
    Instance *inst = (Instance *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!layer_allowed(inst, "fmi3EnterInitializationMode", MASK_EnterInitializationMode)) return fmi3Error;
    if (!isfinite(startTime)) {
        log_error(inst, "fmi3EnterInitializationMode: start time must be finite");
        return fmi3Error;
    }
    inst->d.time = startTime;
    inst->d.state = STATE_INITIALIZATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    return layer_exit_initialization((Instance *)c, "fmi3ExitInitializationMode");
}

fmi3Status fmi3Terminate(fmi3Instance c) { return layer_terminate((Instance *)c, "fmi3Terminate"); }
fmi3Status fmi3Reset(fmi3Instance c) { return layer_reset((Instance *)c, "fmi3Reset"); }

/* ---------------------------------------------------------------- get / set */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi3GetFloat64", MASK_Get, VR3_REAL_OFFSET, N_REAL, 1);
    if (layer_update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    if (layer_evaluate_if_stale(inst, vr, nvr, VR3_REAL_OFFSET) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = vr[k] == 0 ? inst->d.time : inst->d.r[vr[k] - VR3_REAL_OFFSET];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi3GetInt32", MASK_Get, VR3_INTEGER_OFFSET, N_INTEGER, 0);
    if (layer_update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = inst->d.i[vr[k] - VR3_INTEGER_OFFSET];
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi3GetBoolean", MASK_Get, VR3_BOOLEAN_OFFSET, N_BOOLEAN, 0);
    if (layer_update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = inst->d.b[vr[k] - VR3_BOOLEAN_OFFSET] ? fmi3True : fmi3False;
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi3GetString", MASK_Get, VR3_STRING_OFFSET, N_STRING, 0);
    if (layer_update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = inst->string_ptr[vr[k] - VR3_STRING_OFFSET];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi3SetFloat64", MASK_Set, VR3_REAL_OFFSET, N_REAL, 0);
    return layer_set_reals(inst, "fmi3SetFloat64: ", vr, VR3_REAL_OFFSET, nvr, values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi3SetInt32", MASK_Set, VR3_INTEGER_OFFSET, N_INTEGER, 0);
    return layer_set_integers(inst, "fmi3SetInt32: ", vr, VR3_INTEGER_OFFSET, nvr, values);
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi3SetBoolean", MASK_Set, VR3_BOOLEAN_OFFSET, N_BOOLEAN, 0);
    return layer_set_booleans(inst, "fmi3SetBoolean: ", vr, VR3_BOOLEAN_OFFSET, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi3SetString", MASK_Set, VR3_STRING_OFFSET, N_STRING, 0);
    return layer_set_strings(inst, "fmi3SetString: ", vr, VR3_STRING_OFFSET, nvr, values);
}

/* Types this FMU has no variables of: every value reference is unknown. */
#define NO_SUCH_TYPE(name, ctype, constness)                                                   \
    fmi3Status name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,                 \
                    constness ctype values[], size_t nValues)                                  \
    {                                                                                          \
        Instance *inst = (Instance *)c;                                                        \
        (void)vr; (void)values; (void)nValues;                                                 \
        if (nvr == 0) return fmi3OK;                                                           \
        log_error(inst, "%s: unknown value reference %u (the FMU has no variable of this type)", \
                  #name, nvr ? (unsigned)vr[0] : 0u);                                          \
        return fmi3Error;                                                                      \
    }
#define NOTHING
NO_SUCH_TYPE(fmi3GetFloat32, fmi3Float32, NOTHING)
NO_SUCH_TYPE(fmi3GetInt8, fmi3Int8, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt8, fmi3UInt8, NOTHING)
NO_SUCH_TYPE(fmi3GetInt16, fmi3Int16, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt16, fmi3UInt16, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt32, fmi3UInt32, NOTHING)
NO_SUCH_TYPE(fmi3GetInt64, fmi3Int64, NOTHING)
NO_SUCH_TYPE(fmi3GetUInt64, fmi3UInt64, NOTHING)
NO_SUCH_TYPE(fmi3SetFloat32, fmi3Float32, const)
NO_SUCH_TYPE(fmi3SetInt8, fmi3Int8, const)
NO_SUCH_TYPE(fmi3SetUInt8, fmi3UInt8, const)
NO_SUCH_TYPE(fmi3SetInt16, fmi3Int16, const)
NO_SUCH_TYPE(fmi3SetUInt16, fmi3UInt16, const)
NO_SUCH_TYPE(fmi3SetUInt32, fmi3UInt32, const)
NO_SUCH_TYPE(fmi3SetInt64, fmi3Int64, const)
NO_SUCH_TYPE(fmi3SetUInt64, fmi3UInt64, const)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return fmi3OK;
    log_error(inst, "fmi3GetBinary: the FMU has no Binary variables");
    return fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    if (nvr == 0) return fmi3OK;
    log_error(inst, "fmi3SetBinary: the FMU has no Binary variables");
    return fmi3Error;
}

/* ---------------------------------------------------------------- FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    return layer_get_state((Instance *)c, "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    return layer_set_state((Instance *)c, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    return layer_free_state((Instance *)c, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    return layer_serialized_state_size((Instance *)c, "fmi3SerializedFMUStateSize", size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    return layer_serialize_state((Instance *)c, "fmi3SerializeFMUState", FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return layer_deserialize_state((Instance *)c, "fmi3DeserializeFMUState", serializedState, size, FMUState);
}

/* ---------------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    Instance *inst = (Instance *)c;
    if (!layer_allowed(inst, "fmi3EnterStepMode", STATE_STEP_COMPLETE)) return fmi3Error;
    return fmi3OK;  /* no event mode: the FMU is in step mode after initialization */
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Instance *inst = (Instance *)c;
    fmi3Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!layer_allowed(inst, "fmi3DoStep", MASK_DoStep)) return fmi3Error;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    status = layer_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->d.time;  /* unchanged by a refused or failed step */
    return status;
}

/* ---------------------------------------------------------------- not provided */

static fmi3Status not_provided(fmi3Instance c, const char *function)
{
    log_error((Instance *)c, "%s: not provided by this FMU", function);
    return fmi3Error;
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{ (void)vr; (void)nvr; (void)values; return not_provided(c, "fmi3GetClock"); }
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[])
{ (void)vr; (void)nvr; (void)values; return not_provided(c, "fmi3SetClock"); }
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n)
{ (void)vr; (void)n; return not_provided(c, "fmi3GetNumberOfVariableDependencies"); }
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t e1[],
                                       fmi3ValueReference independents[], size_t e2[],
                                       fmi3DependencyKind kinds[], size_t n)
{ (void)dependent; (void)e1; (void)independents; (void)e2; (void)kinds; (void)n;
  return not_provided(c, "fmi3GetVariableDependencies"); }
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 sens[], size_t nsens)
{ (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
  return not_provided(c, "fmi3GetDirectionalDerivative"); }
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk, const fmi3Float64 seed[],
                                    size_t ns, fmi3Float64 sens[], size_t nsens)
{ (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
  return not_provided(c, "fmi3GetAdjointDerivative"); }
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return not_provided(c, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return not_provided(c, "fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 iv[],
                                  fmi3IntervalQualifier q[])
{ (void)vr; (void)n; (void)iv; (void)q; return not_provided(c, "fmi3GetIntervalDecimal"); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 ct[],
                                   fmi3UInt64 res[], fmi3IntervalQualifier q[])
{ (void)vr; (void)n; (void)ct; (void)res; (void)q; return not_provided(c, "fmi3GetIntervalFraction"); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[])
{ (void)vr; (void)n; (void)s; return not_provided(c, "fmi3GetShiftDecimal"); }
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 ct[],
                                fmi3UInt64 res[])
{ (void)vr; (void)n; (void)ct; (void)res; return not_provided(c, "fmi3GetShiftFraction"); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 iv[])
{ (void)vr; (void)n; (void)iv; return not_provided(c, "fmi3SetIntervalDecimal"); }
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 ct[], const fmi3UInt64 res[])
{ (void)vr; (void)n; (void)ct; (void)res; return not_provided(c, "fmi3SetIntervalFraction"); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[])
{ (void)vr; (void)n; (void)s; return not_provided(c, "fmi3SetShiftDecimal"); }
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 ct[], const fmi3UInt64 res[])
{ (void)vr; (void)n; (void)ct; (void)res; return not_provided(c, "fmi3SetShiftFraction"); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { return not_provided(c, "fmi3EvaluateDiscreteStates"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{ (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
  return not_provided(c, "fmi3GetOutputDerivatives"); }
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t)
{ (void)clock; (void)t; return not_provided(c, "fmi3ActivateModelPartition"); }

/* ---------------------------------------------------------------- model exchange */

#if N_STATES > 0
/* Continuous states and their derivatives only (fmu/common/model_exchange.c). */

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    return layer_enter_event_mode((Instance *)c, "fmi3EnterEventMode");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    Instance *inst = (Instance *)c;
    if (!layer_allowed(inst, "fmi3UpdateDiscreteStates", MASK_NewDiscreteStates)) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    return layer_enter_continuous_time_mode((Instance *)c, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!layer_allowed(inst, "fmi3CompletedIntegratorStep", MASK_CompletedIntegratorStep)) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    return layer_set_time((Instance *)c, "fmi3SetTime", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{
    return layer_set_continuous_states((Instance *)c, "fmi3SetContinuousStates", x, nx);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx)
{
    return layer_get_derivatives((Instance *)c, "fmi3GetContinuousStateDerivatives", dx, nx);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz)
{
    (void)z;
    return layer_get_event_indicators((Instance *)c, "fmi3GetEventIndicators", nz);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{
    return layer_get_continuous_states((Instance *)c, "fmi3GetContinuousStates", x, nx);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx)
{
    return layer_get_nominals((Instance *)c, "fmi3GetNominalsOfContinuousStates", nominals, nx);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n)
{
    Instance *inst = (Instance *)c;
    if (!inst || !n) return fmi3Error;
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n)
{
    Instance *inst = (Instance *)c;
    if (!inst || !n) return fmi3Error;
    *n = N_STATES;
    return fmi3OK;
}
#else
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *a, fmi3Boolean *b, fmi3Boolean *d,
                                    fmi3Boolean *e, fmi3Boolean *f, fmi3Float64 *g)
{ (void)a; (void)b; (void)d; (void)e; (void)f; (void)g; return not_provided(c, "fmi3UpdateDiscreteStates"); }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { return not_provided(c, "fmi3EnterEventMode"); }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return not_provided(c, "fmi3EnterContinuousTimeMode"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean nosets, fmi3Boolean *enter, fmi3Boolean *term)
{ (void)nosets; (void)enter; (void)term; return not_provided(c, "fmi3CompletedIntegratorStep"); }
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) { (void)time; return not_provided(c, "fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{ (void)x; (void)nx; return not_provided(c, "fmi3SetContinuousStates"); }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx)
{ (void)dx; (void)nx; return not_provided(c, "fmi3GetContinuousStateDerivatives"); }
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz)
{ (void)z; (void)nz; return not_provided(c, "fmi3GetEventIndicators"); }
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{ (void)x; (void)nx; return not_provided(c, "fmi3GetContinuousStates"); }
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{ (void)x; (void)nx; return not_provided(c, "fmi3GetNominalsOfContinuousStates"); }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n)
{ (void)n; return not_provided(c, "fmi3GetNumberOfEventIndicators"); }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n)
{ (void)n; return not_provided(c, "fmi3GetNumberOfContinuousStates"); }
#endif
