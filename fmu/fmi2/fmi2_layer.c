/* FMI 2.0 co-simulation API, written once for every model of the project.
 *
 * Each function checks the instance's state against its mask of allowed
 * states, then dispatches by value reference into the instance's typed
 * arrays. The model provides model_initialize, model_do_step and
 * model_check_state. Values are checked against the bounds and relations
 * generated from the variable list (variables.c; the checks in fmu/common/, shared
 * with the FMI 3.0 layer): parameters before the model initializes, inputs when
 * they are set, a restored FMU state field by field. A model with continuous states
 * (N_STATES > 0) also gets Model Exchange: its states and derivatives, no events.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "layer_checks.h"

#define ANY_STATE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | \
                   STATE_TERMINATED | STATE_ERROR | STATE_FATAL | STATE_EVENT_MODE | \
                   STATE_CONTINUOUS_TIME)
#define ME_RUNNING (STATE_EVENT_MODE | STATE_CONTINUOUS_TIME)

/* Per-function masks of allowed states (FMI 2.0 standard, section 4.2.4). */
#define MASK_SetDebugLogging (ANY_STATE & ~STATE_FATAL)
#define MASK_SetupExperiment STATE_INSTANTIATED
#define MASK_EnterInitializationMode STATE_INSTANTIATED
#define MASK_ExitInitializationMode STATE_INITIALIZATION
#define MASK_Terminate (STATE_STEP_COMPLETE | STATE_ERROR | ME_RUNNING)
#define MASK_Reset (ANY_STATE & ~STATE_FATAL)
#define MASK_Get (STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR | ME_RUNNING)
#define MASK_Set (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | ME_RUNNING)
/* Model Exchange (FMI 2.0 standard, section 3.2.3) */
#define MASK_EnterEventMode ME_RUNNING
#define MASK_NewDiscreteStates STATE_EVENT_MODE
#define MASK_EnterContinuousTimeMode STATE_EVENT_MODE
#define MASK_CompletedIntegratorStep STATE_CONTINUOUS_TIME
#define MASK_SetTime ME_RUNNING
#define MASK_SetContinuousStates STATE_CONTINUOUS_TIME
#define MASK_GetStates (STATE_INITIALIZATION | ME_RUNNING | STATE_TERMINATED | STATE_ERROR)
#define MASK_FMUstate (ANY_STATE & ~STATE_FATAL)
#define MASK_DoStep STATE_STEP_COMPLETE
#define MASK_GetStatus (STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR)

/* Serialized FMU state: a header that identifies the model, then the data. */
typedef struct {
    unsigned int magic;
    unsigned int size;
    char guid[40];
} StateHeader;

#define STATE_MAGIC 0x43524653u /* "CRFS" */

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

static int allowed(Instance *inst, const char *function, int mask)
{
    if (!inst) return 0;
    if (inst->d.state & mask) return 1;
    log_error(inst, "%s: not allowed in the current state (illegal call sequence)", function);
    return 0;
}

/* ---------------------------------------------------------------- initialization */

/* The parameters are checked here, so a model initializes only from values in range. */
static fmi2Status initialize_model(Instance *inst)
{
    if (layer_parameter_violations(inst, "") != 0)
        return fmi2Error;
    inst->stale = 1;
    return model_initialize(inst);
}

/* Before values are read: Model Exchange evaluates derivatives and outputs at the present
 * time, states and inputs once they changed; co-simulation computes the outputs in doStep
 * and the derivatives (locals there) only when one of them is read. */
static fmi2Status evaluate_if_stale(Instance *inst, const fmi2ValueReference vr[], size_t nvr)
{
#if N_STATES > 0
    size_t k;
    int needed = inst->model_exchange && (inst->d.state & (ME_RUNNING | STATE_INITIALIZATION));
    if (!inst->stale) return fmi2OK;
    for (k = 0; k < nvr && !needed && vr; k++)
        needed = REAL_IS_DERIVATIVE[vr[k]];
    if (!needed) return fmi2OK;
    if (model_evaluate(inst, inst->model_exchange) > fmi2Warning) return fmi2Error;
    inst->stale = 0;
#else
    (void)inst; (void)vr; (void)nvr;
#endif
    return fmi2OK;
}

/* In initialization mode the outputs are whatever the current parameters and
 * inputs make them (FMI 2.0: the initial unknowns can be read there), so a master
 * can propagate them before the first step. */
static fmi2Status update_in_initialization(Instance *inst)
{
    if (inst->d.state != STATE_INITIALIZATION) return fmi2OK;
    return initialize_model(inst);
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn,
                               size_t nCategories, const fmi2String categories[])
{
    Instance *inst = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (!allowed(inst, "fmi2SetDebugLogging", MASK_SetDebugLogging)) return fmi2Error;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *inst;
    int k;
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
    layer_set_start_values(inst);
    inst->model_exchange = fmuType == fmi2ModelExchange;
    inst->stale = 1;
    for (k = 0; k < N_STRING; k++) inst->string_ptr[k] = inst->d.s[k];
    inst->d.state = STATE_INSTANTIATED;
    log_event(inst, "fmi2Instantiate: %s instantiated", MODEL_NAME);
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!inst) return;
    if (inst->model_memory) inst->cb.freeMemory(inst->model_memory);
    inst->cb.freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(inst, "fmi2SetupExperiment", MASK_SetupExperiment)) return fmi2Error;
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
    if (!allowed(inst, "fmi2EnterInitializationMode", MASK_EnterInitializationMode))
        return fmi2Error;
    inst->d.state = STATE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    fmi2Status status;
    if (!allowed(inst, "fmi2ExitInitializationMode", MASK_ExitInitializationMode))
        return fmi2Error;
    status = initialize_model(inst);
    if (status > fmi2Warning) {
        /* Stay in initialization mode: the importer may correct the
         * parameter and try again. */
        return status;
    }
    inst->d.state = inst->model_exchange ? STATE_EVENT_MODE : STATE_STEP_COMPLETE;
    return status;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2Terminate", MASK_Terminate)) return fmi2Error;
    inst->d.state = STATE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2Reset", MASK_Reset)) return fmi2Error;
    layer_set_start_values(inst);
    inst->stale = 1;
    inst->d.state = STATE_INSTANTIATED;
    return fmi2OK;
}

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

#define CHECK_VRS(function, count) \
    if (!valid_vrs(inst, function, vr, nvr, value, (size_t)(count))) return fmi2Error

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2GetReal", MASK_Get)) return fmi2Error;
    CHECK_VRS("fmi2GetReal", N_REAL);
    if (update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    if (evaluate_if_stale(inst, vr, nvr) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->d.r[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2GetInteger", MASK_Get)) return fmi2Error;
    CHECK_VRS("fmi2GetInteger", N_INTEGER);
    if (update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->d.i[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2GetBoolean", MASK_Get)) return fmi2Error;
    CHECK_VRS("fmi2GetBoolean", N_BOOLEAN);
    if (update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->d.b[vr[k]] ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2GetString", MASK_Get)) return fmi2Error;
    CHECK_VRS("fmi2GetString", N_STRING);
    if (update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = inst->string_ptr[vr[k]];
    return fmi2OK;
}

/* Inputs are checked against their bounds whenever they are set; a tunable parameter
 * set after initialization against its bounds and, once applied, every relation.
 * Fixed parameters are checked when initialization ends (they may be set in any order). */
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    int retune = 0;
    if (!allowed(inst, "fmi2SetReal", MASK_Set)) return fmi2Error;
    CHECK_VRS("fmi2SetReal", N_REAL);
    /* Check everything first: a refused call changes nothing. */
    for (k = 0; k < nvr; k++) {
        const unsigned char causality = REAL_CAUSALITY[vr[k]];
        const int tuned = causality == CAUSALITY_TUNABLE_PARAMETER && inst->d.state == STATE_STEP_COMPLETE;
        if (!layer_settable(inst, causality)) {
            log_error(inst, "fmi2SetReal: %s (%s) cannot be set in this state",
                      REAL_NAME[vr[k]], layer_causality_name(causality));
            return fmi2Error;
        }
        if (layer_real_refused(inst, "fmi2SetReal: ", (int)vr[k], value[k], causality == CAUSALITY_INPUT || tuned))
            return fmi2Error;
        retune |= tuned;
    }
    if (retune) {
        double previous[N_REAL + 1];
        memcpy(previous, inst->d.r, sizeof previous);
        for (k = 0; k < nvr; k++) inst->d.r[vr[k]] = value[k];
        if (variables_check_relations(inst->d.r, inst->d.i, inst->d.b, layer_report_error, inst) != 0) {
            memcpy(inst->d.r, previous, sizeof previous);
            return fmi2Error;
        }
        inst->stale = 1;
        return fmi2OK;
    }
    for (k = 0; k < nvr; k++) inst->d.r[vr[k]] = value[k];
    inst->stale = 1;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    int retune = 0;
    if (!allowed(inst, "fmi2SetInteger", MASK_Set)) return fmi2Error;
    CHECK_VRS("fmi2SetInteger", N_INTEGER);
    for (k = 0; k < nvr; k++) {
        const unsigned char causality = INTEGER_CAUSALITY[vr[k]];
        const int tuned = causality == CAUSALITY_TUNABLE_PARAMETER && inst->d.state == STATE_STEP_COMPLETE;
        if (!layer_settable(inst, causality)) {
            log_error(inst, "fmi2SetInteger: %s (%s) cannot be set in this state",
                      INTEGER_NAME[vr[k]], layer_causality_name(causality));
            return fmi2Error;
        }
        if ((causality == CAUSALITY_INPUT || tuned) && layer_integer_refused(inst, "fmi2SetInteger: ", (int)vr[k], value[k]))
            return fmi2Error;
        retune |= tuned;
    }
    if (retune) {
        int previous[N_INTEGER + 1];
        memcpy(previous, inst->d.i, sizeof previous);
        for (k = 0; k < nvr; k++) inst->d.i[vr[k]] = value[k];
        if (variables_check_relations(inst->d.r, inst->d.i, inst->d.b, layer_report_error, inst) != 0) {
            memcpy(inst->d.i, previous, sizeof previous);
            return fmi2Error;
        }
        return fmi2OK;
    }
    for (k = 0; k < nvr; k++) inst->d.i[vr[k]] = value[k];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2SetBoolean", MASK_Set)) return fmi2Error;
    CHECK_VRS("fmi2SetBoolean", N_BOOLEAN);
    for (k = 0; k < nvr; k++) {
        if (!layer_settable(inst, BOOLEAN_CAUSALITY[vr[k]])) {
            log_error(inst, "fmi2SetBoolean: %s (%s) cannot be set in this state",
                      BOOLEAN_NAME[vr[k]], layer_causality_name(BOOLEAN_CAUSALITY[vr[k]]));
            return fmi2Error;
        }
    }
    for (k = 0; k < nvr; k++) inst->d.b[vr[k]] = value[k] ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2SetString", MASK_Set)) return fmi2Error;
    CHECK_VRS("fmi2SetString", N_STRING);
    for (k = 0; k < nvr; k++) {
        if (!layer_settable(inst, STRING_CAUSALITY[vr[k]])) {
            log_error(inst, "fmi2SetString: %s (%s) cannot be set in this state",
                      STRING_NAME[vr[k]], layer_causality_name(STRING_CAUSALITY[vr[k]]));
            return fmi2Error;
        }
        if (!value[k] || strlen(value[k]) >= STRING_MAX) {
            log_error(inst, "fmi2SetString: %s must be a string shorter than %d characters",
                      STRING_NAME[vr[k]], STRING_MAX);
            return fmi2Error;
        }
    }
    for (k = 0; k < nvr; k++) strcpy(inst->d.s[vr[k]], value[k]);
    return fmi2OK;
}

/* ---------------------------------------------------------------- FMU state */

/* Is the instance data just restored into inst->d consistent? Checks it field by field:
 * a known model state, a finite time, terminated strings, inputs within their bounds,
 * parameters within theirs (finite before initialization ends), outputs finite (except in
 * the error state, which may hold the failed values), booleans 0 or 1; past
 * initialization also the relations and the model's own data (model_check_state).
 * Logs every problem found, prefixed by `function`. */
static int state_is_valid(Instance *inst, const char *function)
{
    const InstanceData *d = &inst->d;
    char prefix[64];
    snprintf(prefix, sizeof prefix, "%s: ", function);
    if (d->state != STATE_INSTANTIATED && d->state != STATE_INITIALIZATION && d->state != STATE_STEP_COMPLETE
        && d->state != STATE_TERMINATED && d->state != STATE_ERROR
        && !(N_STATES > 0 && inst->model_exchange && (d->state & ME_RUNNING))) {
        log_error(inst, "%smodel state %d is not one an FMU state can hold", prefix, d->state);
        return 0;
    }
    return layer_data_valid(inst, prefix,
                            d->state & (STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR | ME_RUNNING));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *inst = (Instance *)c;
    InstanceData *copy;
    if (!allowed(inst, "fmi2GetFMUstate", MASK_FMUstate)) return fmi2Error;
    if (!FMUstate) {
        log_error(inst, "fmi2GetFMUstate: null state pointer");
        return fmi2Error;
    }
    copy = (InstanceData *)*FMUstate;
    if (!copy) {
        copy = (InstanceData *)inst->cb.allocateMemory(1, sizeof(InstanceData));
        if (!copy) {
            log_error(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(copy, &inst->d, sizeof(InstanceData));
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Instance *inst = (Instance *)c;
    InstanceData previous;
    if (!allowed(inst, "fmi2SetFMUstate", MASK_FMUstate)) return fmi2Error;
    if (!FMUstate) {
        log_error(inst, "fmi2SetFMUstate: null state");
        return fmi2Error;
    }
    memcpy(&previous, &inst->d, sizeof previous);
    memcpy(&inst->d, FMUstate, sizeof(InstanceData));
    if (!state_is_valid(inst, "fmi2SetFMUstate")) {
        memcpy(&inst->d, &previous, sizeof previous);
        log_error(inst, "fmi2SetFMUstate: the state is refused; the instance keeps its previous state");
        return fmi2Error;
    }
    inst->stale = 1;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    if (FMUstate && *FMUstate) {
        inst->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    Instance *inst = (Instance *)c;
    (void)FMUstate;
    if (!allowed(inst, "fmi2SerializedFMUstateSize", MASK_FMUstate)) return fmi2Error;
    *size = sizeof(StateHeader) + sizeof(InstanceData);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    Instance *inst = (Instance *)c;
    StateHeader header;
    if (!allowed(inst, "fmi2SerializeFMUstate", MASK_FMUstate)) return fmi2Error;
    if (!FMUstate || size < sizeof header + sizeof(InstanceData)) {
        log_error(inst, "fmi2SerializeFMUstate: null state or buffer of %lu bytes, %lu needed",
                  (unsigned long)size, (unsigned long)(sizeof header + sizeof(InstanceData)));
        return fmi2Error;
    }
    memset(&header, 0, sizeof header);
    header.magic = STATE_MAGIC;
    header.size = (unsigned int)sizeof(InstanceData);
    strncpy(header.guid, MODEL_GUID, sizeof header.guid - 1);
    memcpy(serializedState, &header, sizeof header);
    memcpy(serializedState + sizeof header, FMUstate, sizeof(InstanceData));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    Instance *inst = (Instance *)c;
    StateHeader header;
    InstanceData *copy, current;
    int valid;
    if (!allowed(inst, "fmi2DeSerializeFMUstate", MASK_FMUstate)) return fmi2Error;
    if (!serializedState || !FMUstate || size != sizeof header + sizeof(InstanceData)) {
        log_error(inst, "fmi2DeSerializeFMUstate: expected %lu bytes, got %lu",
                  (unsigned long)(sizeof header + sizeof(InstanceData)), (unsigned long)size);
        return fmi2Error;
    }
    memcpy(&header, serializedState, sizeof header);
    header.guid[sizeof header.guid - 1] = '\0';
    if (header.magic != STATE_MAGIC || header.size != sizeof(InstanceData) ||
        strncmp(header.guid, MODEL_GUID, sizeof header.guid - 1) != 0) {
        log_error(inst, "fmi2DeSerializeFMUstate: the bytes are not a state of this FMU");
        return fmi2Error;
    }
    /* Validate the data in place of the instance's own, then put those back. */
    memcpy(&current, &inst->d, sizeof current);
    memcpy(&inst->d, serializedState + sizeof header, sizeof(InstanceData));
    valid = state_is_valid(inst, "fmi2DeSerializeFMUstate");
    memcpy(&inst->d, &current, sizeof current);
    if (!valid) {
        log_error(inst, "fmi2DeSerializeFMUstate: the state is refused");
        return fmi2Error;
    }
    copy = (InstanceData *)*FMUstate;
    if (!copy) copy = (InstanceData *)inst->cb.allocateMemory(1, sizeof(InstanceData));
    if (!copy) {
        log_error(inst, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(copy, serializedState + sizeof header, sizeof(InstanceData));
    *FMUstate = copy;
    return fmi2OK;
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
    fmi2Status status;
    double tol;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(inst, "fmi2DoStep", MASK_DoStep)) return fmi2Error;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        log_error(inst, "fmi2DoStep: communication step size %g must be positive",
                  communicationStepSize);
        return fmi2Error;
    }
    tol = 1e-9 * (1.0 + fabs(inst->d.time));
    if (!(fabs(currentCommunicationPoint - inst->d.time) <= tol)) {
        log_error(inst, "fmi2DoStep: communication point %.12g does not continue from %.12g",
                  currentCommunicationPoint, inst->d.time);
        return fmi2Error;
    }
    status = model_do_step(inst, currentCommunicationPoint, communicationStepSize);
    if (status > fmi2Warning) {
        inst->d.state = STATE_ERROR;
        return status;
    }
    inst->d.time = currentCommunicationPoint + communicationStepSize;
    inst->stale = 1;
    return status;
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
    if (!allowed(inst, "fmi2GetStatus", MASK_GetStatus)) return fmi2Error;
    *value = fmi2OK;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2GetRealStatus", MASK_GetStatus)) return fmi2Error;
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
    if (!allowed(inst, "fmi2GetIntegerStatus", MASK_GetStatus)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *inst = (Instance *)c;
    (void)s; (void)value;
    if (!allowed(inst, "fmi2GetBooleanStatus", MASK_GetStatus)) return fmi2Error;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    Instance *inst = (Instance *)c;
    (void)s; (void)value;
    if (!allowed(inst, "fmi2GetStringStatus", MASK_GetStatus)) return fmi2Error;
    return fmi2Discard;
}

/* ---------------------------------------------------------------- model exchange */

#if N_STATES > 0
/* Continuous states and their derivatives only: no event indicators, no time events. The
 * plant's torque noise is drawn per co-simulation step and is not part of Model Exchange. */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2EnterEventMode", MASK_EnterEventMode)) return fmi2Error;
    inst->d.state = STATE_EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2NewDiscreteStates", MASK_NewDiscreteStates)) return fmi2Error;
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
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2EnterContinuousTimeMode", MASK_EnterContinuousTimeMode)) return fmi2Error;
    inst->d.state = STATE_CONTINUOUS_TIME;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(inst, "fmi2CompletedIntegratorStep", MASK_CompletedIntegratorStep)) return fmi2Error;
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
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2SetTime", MASK_SetTime)) return fmi2Error;
    if (!isfinite(time)) {
        log_error(inst, "fmi2SetTime: time %g is not finite", time);
        return fmi2Error;
    }
    inst->d.time = time;
    inst->stale = 1;
    return fmi2OK;
}

static int state_count_ok(Instance *inst, const char *function, const void *array, size_t n)
{
    if (n != N_STATES || !array) {
        log_error(inst, "%s: %lu states given, the FMU has %d", function, (unsigned long)n, N_STATES);
        return 0;
    }
    return 1;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2SetContinuousStates", MASK_SetContinuousStates)) return fmi2Error;
    if (!state_count_ok(inst, "fmi2SetContinuousStates", x, nx)) return fmi2Error;
    for (k = 0; k < nx; k++)
        if (!isfinite(x[k])) {
            log_error(inst, "fmi2SetContinuousStates: %s = %g is not finite", REAL_NAME[STATE_VR[k]], x[k]);
            return fmi2Error;
        }
    model_set_states(inst, x);
    inst->stale = 1;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2GetDerivatives", MASK_GetStates)) return fmi2Error;
    if (!state_count_ok(inst, "fmi2GetDerivatives", derivatives, nx)) return fmi2Error;
    if (update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    if (inst->stale) {
        if (model_evaluate(inst, inst->model_exchange) > fmi2Warning) return fmi2Error;
        inst->stale = 0;
    }
    for (k = 0; k < nx; k++) derivatives[k] = inst->d.r[DERIVATIVE_VR[k]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    Instance *inst = (Instance *)c;
    (void)eventIndicators;
    if (!allowed(inst, "fmi2GetEventIndicators", MASK_GetStates)) return fmi2Error;
    if (ni != 0) {
        log_error(inst, "fmi2GetEventIndicators: %lu asked for, the FMU has none", (unsigned long)ni);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2GetContinuousStates", MASK_GetStates)) return fmi2Error;
    if (!state_count_ok(inst, "fmi2GetContinuousStates", x, nx)) return fmi2Error;
    if (update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    model_get_states(inst, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi2GetNominalsOfContinuousStates", MASK_GetStates | STATE_INSTANTIATED))
        return fmi2Error;
    if (!state_count_ok(inst, "fmi2GetNominalsOfContinuousStates", x_nominal, nx)) return fmi2Error;
    for (k = 0; k < nx; k++) x_nominal[k] = 1.0;
    return fmi2OK;
}
#endif
