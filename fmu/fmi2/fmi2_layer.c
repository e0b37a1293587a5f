/* FMI 2.0 co-simulation API, written once for every model of the project.
 *
 * Each function checks the instance's state against its mask of allowed
 * states, then dispatches by value reference into the instance's typed
 * arrays. The model provides model_initialize, model_do_step and
 * model_check_state. What this file holds is FMI 2.0's own: the signatures,
 * the callbacks (logger, memory), the value-reference checks and the status
 * calls; the bodies it shares with the FMI 3.0 layer are in fmu/common/
 * (layer.c: the state machine, setting values, the step; fmu_state.c: the FMU
 * state; model_exchange.c). Values are checked against the bounds and relations
 * generated from the variable list (variables.c, layer_checks.c): parameters
 * before the model initializes, inputs when they are set, a restored FMU state
 * field by field. A model with continuous states (N_STATES > 0) also gets Model
 * Exchange: its states and derivatives, no events.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "instance.h"
#include "fmu_state.h"
#include "layer.h"
#include "layer_checks.h"
#include "model_exchange.h"

/* The masks only FMI 2.0 has (the shared ones are in layer.h). */
#define MASK_SetupExperiment STATE_INSTANTIATED
#define MASK_GetStatus (STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR)

/* ---------------------------------------------------------------- logging */

static void log_message(Instance *inst, fmi2Status status, const char *category,
                        const char *fmt, va_list args)
{
    char buf[1024];
    if (!inst || !inst->cb.logger) return;
    vsnprintf(buf, sizeof buf, fmt, args);
    /* The message goes through the importer's format handling: escape '#'
     * and '%' cannot be meant as value references or format specifiers. */
    inst->cb.logger(inst->cb.componentEnvironment, inst->instance_name, status,
                    category, "%s", buf);
}

void log_error(Instance *inst, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    log_message(inst, fmi2Error, "logError", fmt, args);
    va_end(args);
}

void log_event(Instance *inst, const char *fmt, ...)
{
    va_list args;
    if (!inst || !inst->logging_on) return;
    va_start(args, fmt);
    log_message(inst, fmi2OK, "logEvents", fmt, args);
    va_end(args);
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                               size_t nCategories, const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    return layer_set_debug_logging((Instance *)c, "fmi2SetDebugLogging", loggingOn);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *inst;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    memset(inst, 0, sizeof *inst);
    inst->cb = *functions;
    inst->logging_on = loggingOn ? 1 : 0;
    strncpy(inst->instance_name, instanceName ? instanceName : "", STRING_MAX - 1);
    if (fmuResourceLocation)
        strncpy(inst->resource_location, fmuResourceLocation, sizeof inst->resource_location - 1);
    if (!instanceName || !instanceName[0]) {
        log_error(inst, "fmi2Instantiate: an instance name is required");
        functions->freeMemory(inst);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation && !(N_STATES > 0 && fmuType == fmi2ModelExchange)) {
        log_error(inst, "fmi2Instantiate: this FMU supports co-simulation only");
        functions->freeMemory(inst);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        log_error(inst, "fmi2Instantiate: GUID '%s' does not match the FMU's '%s'",
                  fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        functions->freeMemory(inst);
        return NULL;
    }
    inst->model_exchange = fmuType == fmi2ModelExchange;
    layer_instantiated(inst, "fmi2Instantiate");
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { layer_free_instance((Instance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!layer_allowed(inst, "fmi2SetupExperiment", MASK_SetupExperiment)) return fmi2Error;
    if (!isfinite(startTime)) {
        log_error(inst, "fmi2SetupExperiment: start time must be finite");
        return fmi2Error;
    }
    inst->d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!layer_allowed(inst, "fmi2EnterInitializationMode", MASK_EnterInitializationMode))
        return fmi2Error;
    inst->d.state = STATE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return layer_exit_initialization((Instance *)c, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) { return layer_terminate((Instance *)c, "fmi2Terminate"); }
fmi2Status fmi2Reset(fmi2Component c) { return layer_reset((Instance *)c, "fmi2Reset"); }

/* ---------------------------------------------------------------- get / set */

/* Every value reference must exist; the arrays must be given. */
static int valid_vrs(Instance *inst, const char *function, const fmi2ValueReference vr[],
                     size_t nvr, const void *value, size_t count)
{
    size_t k;
    if (nvr > 0 && (!vr || !value)) {
        log_error(inst, "%s: null value reference or value array", function);
        return 0;
    }
    for (k = 0; k < nvr; k++) {
        if ((size_t)vr[k] >= count) {
            log_error(inst, "%s: unknown value reference %u", function, (unsigned)vr[k]);
            return 0;
        }
    }
    return 1;
}

/* The call allowed in this state, its value references those of `count` variables. */
#define CHECK_CALL(function, mask, count)                                                 \
    if (!layer_allowed(inst, function, mask) ||                                           \
        !valid_vrs(inst, function, vr, nvr, value, (size_t)(count))) return fmi2Error

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi2GetReal", MASK_Get, N_REAL);
    if (layer_update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    if (layer_evaluate_if_stale(inst, vr, nvr, 0) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->d.r[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi2GetInteger", MASK_Get, N_INTEGER);
    if (layer_update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->d.i[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi2GetBoolean", MASK_Get, N_BOOLEAN);
    if (layer_update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->d.b[vr[k]] ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    CHECK_CALL("fmi2GetString", MASK_Get, N_STRING);
    if (layer_update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->string_ptr[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi2SetReal", MASK_Set, N_REAL);
    return layer_set_reals(inst, "fmi2SetReal: ", vr, 0, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi2SetInteger", MASK_Set, N_INTEGER);
    return layer_set_integers(inst, "fmi2SetInteger: ", vr, 0, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi2SetBoolean", MASK_Set, N_BOOLEAN);
    return layer_set_booleans(inst, "fmi2SetBoolean: ", vr, 0, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *inst = (Instance *)c;
    CHECK_CALL("fmi2SetString", MASK_Set, N_STRING);
    return layer_set_strings(inst, "fmi2SetString: ", vr, 0, nvr, value);
}

/* ---------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return layer_get_state((Instance *)c, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return layer_set_state((Instance *)c, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return layer_free_state((Instance *)c, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    return layer_serialized_state_size((Instance *)c, "fmi2SerializedFMUstateSize", size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    return layer_serialize_state((Instance *)c, "fmi2SerializeFMUstate", FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return layer_deserialize_state((Instance *)c, "fmi2DeSerializeFMUstate", serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    Instance *inst = (Instance *)c;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    log_error(inst, "fmi2GetDirectionalDerivative: not provided by this FMU");
    return fmi2Error;
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    log_error(inst, "fmi2SetRealInputDerivatives: not provided by this FMU");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    log_error(inst, "fmi2GetRealOutputDerivatives: not provided by this FMU");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!layer_allowed(inst, "fmi2DoStep", MASK_DoStep)) return fmi2Error;
    return layer_do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    log_error(inst, "fmi2CancelStep: steps complete synchronously; nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    Instance *inst = (Instance *)c;
    (void)s;
    if (!layer_allowed(inst, "fmi2GetStatus", MASK_GetStatus)) return fmi2Error;
    *value = fmi2OK;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *inst = (Instance *)c;
    if (!layer_allowed(inst, "fmi2GetRealStatus", MASK_GetStatus)) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = inst->d.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    Instance *inst = (Instance *)c;
    (void)s; (void)value;
    if (!layer_allowed(inst, "fmi2GetIntegerStatus", MASK_GetStatus)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *inst = (Instance *)c;
    (void)s; (void)value;
    if (!layer_allowed(inst, "fmi2GetBooleanStatus", MASK_GetStatus)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    Instance *inst = (Instance *)c;
    (void)s; (void)value;
    if (!layer_allowed(inst, "fmi2GetStringStatus", MASK_GetStatus)) return fmi2Error;
    return fmi2Discard;
}

/* ---------------------------------------------------------------- model exchange */

#if N_STATES > 0
/* Continuous states and their derivatives only (fmu/common/model_exchange.c). */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    return layer_enter_event_mode((Instance *)c, "fmi2EnterEventMode");
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    Instance *inst = (Instance *)c;
    if (!layer_allowed(inst, "fmi2NewDiscreteStates", MASK_NewDiscreteStates)) return fmi2Error;
    if (!eventInfo) {
        log_error(inst, "fmi2NewDiscreteStates: null event info");
        return fmi2Error;
    }
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return layer_enter_continuous_time_mode((Instance *)c, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!layer_allowed(inst, "fmi2CompletedIntegratorStep", MASK_CompletedIntegratorStep)) return fmi2Error;
    if (!enterEventMode || !terminateSimulation) {
        log_error(inst, "fmi2CompletedIntegratorStep: null result pointer");
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    return layer_set_time((Instance *)c, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    return layer_set_continuous_states((Instance *)c, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    return layer_get_derivatives((Instance *)c, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    (void)eventIndicators;
    return layer_get_event_indicators((Instance *)c, "fmi2GetEventIndicators", ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    return layer_get_continuous_states((Instance *)c, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    return layer_get_nominals((Instance *)c, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}
#endif
