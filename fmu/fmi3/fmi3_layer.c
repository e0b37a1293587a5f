/* FMI 3.0 co-simulation API, written once for every model of the project, on the same
 * model hooks and generated variable tables as the FMI 2.0 layer (fmu/fmi2/fmi2_layer.c):
 * per-function masks of allowed states, value references mapped onto the typed arrays
 * (fmi3_vr.h), the same bounds, relation and restored-state checks (fmu/common/).
 * Co-simulation (no event mode, no intermediate update) and, for a model with continuous
 * states, Model Exchange; the other functions exist and return fmi3Error with a log message.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "layer_checks.h"
#include "fmi3_vr.h"

#define ANY_STATE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | \
                   STATE_TERMINATED | STATE_ERROR | STATE_FATAL | STATE_EVENT_MODE | \
                   STATE_CONTINUOUS_TIME)
#define ME_RUNNING (STATE_EVENT_MODE | STATE_CONTINUOUS_TIME)

/* Per-function masks of allowed states (FMI 3.0 standard, section 4.2, co-simulation). */
#define MASK_SetDebugLogging (ANY_STATE & ~STATE_FATAL)
#define MASK_EnterInitializationMode STATE_INSTANTIATED
#define MASK_ExitInitializationMode STATE_INITIALIZATION
#define MASK_Terminate (STATE_STEP_COMPLETE | STATE_ERROR | ME_RUNNING)
#define MASK_Reset (ANY_STATE & ~STATE_FATAL)
#define MASK_Get (STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR | ME_RUNNING)
#define MASK_Set (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | ME_RUNNING)
/* Model Exchange (FMI 3.0 standard, section 3.2) */
#define MASK_GetStates (STATE_INITIALIZATION | ME_RUNNING | STATE_TERMINATED | STATE_ERROR)
#define MASK_FMUState (ANY_STATE & ~STATE_FATAL)
#define MASK_DoStep STATE_STEP_COMPLETE

typedef struct {
    unsigned int magic;
    unsigned int size;
    char guid[40];
} StateHeader;

#define STATE_MAGIC 0x43524633u /* "CRF3" */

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

static int allowed(Instance *inst, const char *function, int mask)
{
    if (!inst) return 0;
    if (inst->d.state & mask) return 1;
    log_error(inst, "%s: not allowed in the current state (illegal call sequence)", function);
    return 0;
}

/* ---------------------------------------------------------------- initialization */

static fmi3Status initialize_model(Instance *inst)
{
    if (layer_parameter_violations(inst, "") != 0)
        return fmi3Error;
    inst->stale = 1;
    return model_initialize(inst);
}

static fmi3Status update_in_initialization(Instance *inst)
{
    if (inst->d.state != STATE_INITIALIZATION) return fmi3OK;
    return initialize_model(inst);
}

/* The derivatives (locals) are evaluated only when one of them is read. */
static fmi3Status evaluate_if_stale(Instance *inst, const int index[], size_t n)
{
#if N_STATES > 0
    size_t k;
    int needed = inst->model_exchange && (inst->d.state & (ME_RUNNING | STATE_INITIALIZATION));
    if (!inst->stale) return fmi3OK;
    for (k = 0; k < n && !needed; k++)
        needed = index[k] >= 0 && REAL_IS_DERIVATIVE[index[k]];
    if (!needed) return fmi3OK;
    if (model_evaluate(inst, inst->model_exchange) > fmi3Warning) return fmi3Error;
    inst->stale = 0;
#else
    (void)inst; (void)index; (void)n;
#endif
    return fmi3OK;
}

/* ---------------------------------------------------------------- value references */

/* index[k] = the type-local index of vr[k] (-1: the independent variable time, when
 * `time_ok`); logs and returns 0 for a reference of another type or none, or a count
 * that does not match (every variable is a scalar: nValues == nValueReferences). */
#define VR_BATCH 512
static int map_vrs(Instance *inst, const char *function, const fmi3ValueReference vr[], size_t nvr,
                   const void *values, size_t nvalues, unsigned int offset, int count, int time_ok,
                   int index[VR_BATCH])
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
    if (nvr > VR_BATCH) {
        log_error(inst, "%s: at most %d value references a call", function, VR_BATCH);
        return 0;
    }
    for (k = 0; k < nvr; k++) {
        if (time_ok && vr[k] == 0) {
            index[k] = -1;
            continue;
        }
        if (vr[k] < offset || vr[k] >= offset + (unsigned int)count) {
            log_error(inst, "%s: unknown value reference %u", function, (unsigned)vr[k]);
            return 0;
        }
        index[k] = (int)(vr[k] - offset);
    }
    return 1;
}

/* ---------------------------------------------------------------- common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Instance *inst = (Instance *)c;
    (void)nCategories;
    (void)categories;
    if (!allowed(inst, "fmi3SetDebugLogging", MASK_SetDebugLogging)) return fmi3Error;
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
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
    int k;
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
    layer_set_start_values(inst);
    inst->stale = 1;
    for (k = 0; k < N_STRING; k++) inst->string_ptr[k] = inst->d.s[k];
    inst->d.state = STATE_INSTANTIATED;
    log_event(inst, "fmi3InstantiateCoSimulation: %s instantiated", MODEL_NAME);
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

void fmi3FreeInstance(fmi3Instance c)
{
    Instance *inst = (Instance *)c;
    if (!inst) return;
    if (inst->model_memory) free(inst->model_memory);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined,
                                       fmi3Float64 stopTime)
{
    Instance *inst = (Instance *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!allowed(inst, "fmi3EnterInitializationMode", MASK_EnterInitializationMode)) return fmi3Error;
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
    Instance *inst = (Instance *)c;
    fmi3Status status;
    if (!allowed(inst, "fmi3ExitInitializationMode", MASK_ExitInitializationMode)) return fmi3Error;
    status = initialize_model(inst);
    if (status > fmi3Warning)
        return status;  /* stay in initialization mode: the importer may correct a parameter */
    inst->d.state = inst->model_exchange ? STATE_EVENT_MODE : STATE_STEP_COMPLETE;
    return status;
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3Terminate", MASK_Terminate)) return fmi3Error;
    inst->d.state = STATE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3Reset", MASK_Reset)) return fmi3Error;
    layer_set_start_values(inst);
    inst->stale = 1;
    inst->d.state = STATE_INSTANTIATED;
    return fmi3OK;
}

/* ---------------------------------------------------------------- get / set */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    if (!allowed(inst, "fmi3GetFloat64", MASK_Get)) return fmi3Error;
    if (!map_vrs(inst, "fmi3GetFloat64", vr, nvr, values, nValues, VR3_REAL_OFFSET, N_REAL, 1, index))
        return fmi3Error;
    if (update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    if (evaluate_if_stale(inst, index, nvr) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = index[k] < 0 ? inst->d.time : inst->d.r[index[k]];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    if (!allowed(inst, "fmi3GetInt32", MASK_Get)) return fmi3Error;
    if (!map_vrs(inst, "fmi3GetInt32", vr, nvr, values, nValues, VR3_INTEGER_OFFSET, N_INTEGER, 0, index))
        return fmi3Error;
    if (update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = inst->d.i[index[k]];
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    if (!allowed(inst, "fmi3GetBoolean", MASK_Get)) return fmi3Error;
    if (!map_vrs(inst, "fmi3GetBoolean", vr, nvr, values, nValues, VR3_BOOLEAN_OFFSET, N_BOOLEAN, 0, index))
        return fmi3Error;
    if (update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = inst->d.b[index[k]] ? fmi3True : fmi3False;
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    if (!allowed(inst, "fmi3GetString", MASK_Get)) return fmi3Error;
    if (!map_vrs(inst, "fmi3GetString", vr, nvr, values, nValues, VR3_STRING_OFFSET, N_STRING, 0, index))
        return fmi3Error;
    if (update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    for (k = 0; k < nvr; k++) values[k] = inst->string_ptr[index[k]];
    return fmi3OK;
}

/* As fmi2SetReal: inputs checked against their bounds whenever set, a tunable parameter
 * set in step mode against its bounds and then every relation; a refused call changes nothing. */
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    int retune = 0;
    if (!allowed(inst, "fmi3SetFloat64", MASK_Set)) return fmi3Error;
    if (!map_vrs(inst, "fmi3SetFloat64", vr, nvr, values, nValues, VR3_REAL_OFFSET, N_REAL, 0, index))
        return fmi3Error;
    for (k = 0; k < nvr; k++) {
        const unsigned char causality = REAL_CAUSALITY[index[k]];
        const int tuned = causality == CAUSALITY_TUNABLE_PARAMETER && inst->d.state == STATE_STEP_COMPLETE;
        if (!layer_settable(inst, causality)) {
            log_error(inst, "fmi3SetFloat64: %s (%s) cannot be set in this state",
                      REAL_NAME[index[k]], layer_causality_name(causality));
            return fmi3Error;
        }
        if (layer_real_refused(inst, "fmi3SetFloat64: ", index[k], values[k], causality == CAUSALITY_INPUT || tuned))
            return fmi3Error;
        retune |= tuned;
    }
    if (retune) {
        double previous[N_REAL + 1];
        memcpy(previous, inst->d.r, sizeof previous);
        for (k = 0; k < nvr; k++) inst->d.r[index[k]] = values[k];
        if (variables_check_relations(inst->d.r, inst->d.i, inst->d.b, layer_report_error, inst) != 0) {
            memcpy(inst->d.r, previous, sizeof previous);
            return fmi3Error;
        }
        inst->stale = 1;
        return fmi3OK;
    }
    for (k = 0; k < nvr; k++) inst->d.r[index[k]] = values[k];
    inst->stale = 1;
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    int retune = 0;
    if (!allowed(inst, "fmi3SetInt32", MASK_Set)) return fmi3Error;
    if (!map_vrs(inst, "fmi3SetInt32", vr, nvr, values, nValues, VR3_INTEGER_OFFSET, N_INTEGER, 0, index))
        return fmi3Error;
    for (k = 0; k < nvr; k++) {
        const unsigned char causality = INTEGER_CAUSALITY[index[k]];
        const int tuned = causality == CAUSALITY_TUNABLE_PARAMETER && inst->d.state == STATE_STEP_COMPLETE;
        if (!layer_settable(inst, causality)) {
            log_error(inst, "fmi3SetInt32: %s (%s) cannot be set in this state",
                      INTEGER_NAME[index[k]], layer_causality_name(causality));
            return fmi3Error;
        }
        if ((causality == CAUSALITY_INPUT || tuned) && layer_integer_refused(inst, "fmi3SetInt32: ", index[k], values[k]))
            return fmi3Error;
        retune |= tuned;
    }
    if (retune) {
        int previous[N_INTEGER + 1];
        memcpy(previous, inst->d.i, sizeof previous);
        for (k = 0; k < nvr; k++) inst->d.i[index[k]] = values[k];
        if (variables_check_relations(inst->d.r, inst->d.i, inst->d.b, layer_report_error, inst) != 0) {
            memcpy(inst->d.i, previous, sizeof previous);
            return fmi3Error;
        }
        return fmi3OK;
    }
    for (k = 0; k < nvr; k++) inst->d.i[index[k]] = values[k];
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    if (!allowed(inst, "fmi3SetBoolean", MASK_Set)) return fmi3Error;
    if (!map_vrs(inst, "fmi3SetBoolean", vr, nvr, values, nValues, VR3_BOOLEAN_OFFSET, N_BOOLEAN, 0, index))
        return fmi3Error;
    for (k = 0; k < nvr; k++)
        if (!layer_settable(inst, BOOLEAN_CAUSALITY[index[k]])) {
            log_error(inst, "fmi3SetBoolean: %s (%s) cannot be set in this state",
                      BOOLEAN_NAME[index[k]], layer_causality_name(BOOLEAN_CAUSALITY[index[k]]));
            return fmi3Error;
        }
    for (k = 0; k < nvr; k++) inst->d.b[index[k]] = values[k] ? 1 : 0;
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    Instance *inst = (Instance *)c;
    int index[VR_BATCH];
    size_t k;
    if (!allowed(inst, "fmi3SetString", MASK_Set)) return fmi3Error;
    if (!map_vrs(inst, "fmi3SetString", vr, nvr, values, nValues, VR3_STRING_OFFSET, N_STRING, 0, index))
        return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (!layer_settable(inst, STRING_CAUSALITY[index[k]])) {
            log_error(inst, "fmi3SetString: %s (%s) cannot be set in this state",
                      STRING_NAME[index[k]], layer_causality_name(STRING_CAUSALITY[index[k]]));
            return fmi3Error;
        }
        if (!values[k] || strlen(values[k]) >= STRING_MAX) {
            log_error(inst, "fmi3SetString: %s must be a string shorter than %d characters",
                      STRING_NAME[index[k]], STRING_MAX);
            return fmi3Error;
        }
    }
    for (k = 0; k < nvr; k++) strcpy(inst->d.s[index[k]], values[k]);
    return fmi3OK;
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

/* As fmi2_layer.c's: the restored data checked field by field, then model_check_state. */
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

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    Instance *inst = (Instance *)c;
    InstanceData *copy;
    if (!allowed(inst, "fmi3GetFMUState", MASK_FMUState)) return fmi3Error;
    if (!FMUState) {
        log_error(inst, "fmi3GetFMUState: null state pointer");
        return fmi3Error;
    }
    copy = (InstanceData *)*FMUState;
    if (!copy) {
        copy = (InstanceData *)malloc(sizeof(InstanceData));
        if (!copy) {
            log_error(inst, "fmi3GetFMUState: out of memory");
            return fmi3Error;
        }
    }
    memcpy(copy, &inst->d, sizeof(InstanceData));
    *FMUState = copy;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    Instance *inst = (Instance *)c;
    InstanceData previous;
    if (!allowed(inst, "fmi3SetFMUState", MASK_FMUState)) return fmi3Error;
    if (!FMUState) {
        log_error(inst, "fmi3SetFMUState: null state");
        return fmi3Error;
    }
    memcpy(&previous, &inst->d, sizeof previous);
    memcpy(&inst->d, FMUState, sizeof(InstanceData));
    if (!state_is_valid(inst, "fmi3SetFMUState")) {
        memcpy(&inst->d, &previous, sizeof previous);
        log_error(inst, "fmi3SetFMUState: the state is refused; the instance keeps its previous state");
        return fmi3Error;
    }
    inst->stale = 1;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    if (!c) return fmi3Error;
    if (FMUState && *FMUState) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    Instance *inst = (Instance *)c;
    (void)FMUState;
    if (!allowed(inst, "fmi3SerializedFMUStateSize", MASK_FMUState)) return fmi3Error;
    *size = sizeof(StateHeader) + sizeof(InstanceData);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    Instance *inst = (Instance *)c;
    StateHeader header;
    if (!allowed(inst, "fmi3SerializeFMUState", MASK_FMUState)) return fmi3Error;
    if (!FMUState || size < sizeof header + sizeof(InstanceData)) {
        log_error(inst, "fmi3SerializeFMUState: null state or buffer of %lu bytes, %lu needed",
                  (unsigned long)size, (unsigned long)(sizeof header + sizeof(InstanceData)));
        return fmi3Error;
    }
    memset(&header, 0, sizeof header);
    header.magic = STATE_MAGIC;
    header.size = (unsigned int)sizeof(InstanceData);
    strncpy(header.guid, MODEL_GUID, sizeof header.guid - 1);
    memcpy(serializedState, &header, sizeof header);
    memcpy(serializedState + sizeof header, FMUState, sizeof(InstanceData));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    Instance *inst = (Instance *)c;
    StateHeader header;
    InstanceData *copy, current;
    int valid;
    if (!allowed(inst, "fmi3DeserializeFMUState", MASK_FMUState)) return fmi3Error;
    if (!serializedState || !FMUState || size != sizeof header + sizeof(InstanceData)) {
        log_error(inst, "fmi3DeserializeFMUState: expected %lu bytes, got %lu",
                  (unsigned long)(sizeof header + sizeof(InstanceData)), (unsigned long)size);
        return fmi3Error;
    }
    memcpy(&header, serializedState, sizeof header);
    header.guid[sizeof header.guid - 1] = '\0';
    if (header.magic != STATE_MAGIC || header.size != sizeof(InstanceData) ||
        strncmp(header.guid, MODEL_GUID, sizeof header.guid - 1) != 0) {
        log_error(inst, "fmi3DeserializeFMUState: the bytes are not a state of this FMU");
        return fmi3Error;
    }
    memcpy(&current, &inst->d, sizeof current);
    memcpy(&inst->d, serializedState + sizeof header, sizeof(InstanceData));
    valid = state_is_valid(inst, "fmi3DeserializeFMUState");
    memcpy(&inst->d, &current, sizeof current);
    if (!valid) {
        log_error(inst, "fmi3DeserializeFMUState: the state is refused");
        return fmi3Error;
    }
    copy = (InstanceData *)*FMUState;
    if (!copy) copy = (InstanceData *)malloc(sizeof(InstanceData));
    if (!copy) {
        log_error(inst, "fmi3DeserializeFMUState: out of memory");
        return fmi3Error;
    }
    memcpy(copy, serializedState + sizeof header, sizeof(InstanceData));
    *FMUState = copy;
    return fmi3OK;
}

/* ---------------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3EnterStepMode", STATE_STEP_COMPLETE)) return fmi3Error;
    return fmi3OK;  /* no event mode: the FMU is in step mode after initialization */
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Instance *inst = (Instance *)c;
    fmi3Status status;
    double tol;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(inst, "fmi3DoStep", MASK_DoStep)) return fmi3Error;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->d.time;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        log_error(inst, "fmi3DoStep: communication step size %g must be positive", communicationStepSize);
        return fmi3Error;
    }
    tol = 1e-9 * (1.0 + fabs(inst->d.time));
    if (!(fabs(currentCommunicationPoint - inst->d.time) <= tol)) {
        log_error(inst, "fmi3DoStep: communication point %.12g does not continue from %.12g",
                  currentCommunicationPoint, inst->d.time);
        return fmi3Error;
    }
    status = model_do_step(inst, currentCommunicationPoint, communicationStepSize);
    if (status > fmi3Warning) {
        inst->d.state = STATE_ERROR;
        return status;
    }
    inst->d.time = currentCommunicationPoint + communicationStepSize;
    inst->stale = 1;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->d.time;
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
/* Continuous states and their derivatives only: no event indicators, no time events. */

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3EnterEventMode", ME_RUNNING)) return fmi3Error;
    inst->d.state = STATE_EVENT_MODE;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3UpdateDiscreteStates", STATE_EVENT_MODE)) return fmi3Error;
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
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3EnterContinuousTimeMode", STATE_EVENT_MODE)) return fmi3Error;
    inst->d.state = STATE_CONTINUOUS_TIME;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(inst, "fmi3CompletedIntegratorStep", STATE_CONTINUOUS_TIME)) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3SetTime", ME_RUNNING)) return fmi3Error;
    if (!isfinite(time)) {
        log_error(inst, "fmi3SetTime: time %g is not finite", time);
        return fmi3Error;
    }
    inst->d.time = time;
    inst->stale = 1;
    return fmi3OK;
}

static int state_count_ok(Instance *inst, const char *function, const void *array, size_t n)
{
    if (n != N_STATES || !array) {
        log_error(inst, "%s: %lu states given, the FMU has %d", function, (unsigned long)n, N_STATES);
        return 0;
    }
    return 1;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi3SetContinuousStates", STATE_CONTINUOUS_TIME)) return fmi3Error;
    if (!state_count_ok(inst, "fmi3SetContinuousStates", x, nx)) return fmi3Error;
    for (k = 0; k < nx; k++)
        if (!isfinite(x[k])) {
            log_error(inst, "fmi3SetContinuousStates: %s = %g is not finite", REAL_NAME[STATE_VR[k]], x[k]);
            return fmi3Error;
        }
    model_set_states(inst, x);
    inst->stale = 1;
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx)
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi3GetContinuousStateDerivatives", MASK_GetStates)) return fmi3Error;
    if (!state_count_ok(inst, "fmi3GetContinuousStateDerivatives", dx, nx)) return fmi3Error;
    if (update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    if (inst->stale) {
        if (model_evaluate(inst, inst->model_exchange) > fmi3Warning) return fmi3Error;
        inst->stale = 0;
    }
    for (k = 0; k < nx; k++) dx[k] = inst->d.r[DERIVATIVE_VR[k]];
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz)
{
    Instance *inst = (Instance *)c;
    (void)z;
    if (!allowed(inst, "fmi3GetEventIndicators", MASK_GetStates)) return fmi3Error;
    if (nz != 0) {
        log_error(inst, "fmi3GetEventIndicators: %lu asked for, the FMU has none", (unsigned long)nz);
        return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3GetContinuousStates", MASK_GetStates)) return fmi3Error;
    if (!state_count_ok(inst, "fmi3GetContinuousStates", x, nx)) return fmi3Error;
    if (update_in_initialization(inst) > fmi3Warning) return fmi3Error;
    model_get_states(inst, x);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx)
{
    Instance *inst = (Instance *)c;
    size_t k;
    if (!allowed(inst, "fmi3GetNominalsOfContinuousStates", MASK_GetStates | STATE_INSTANTIATED))
        return fmi3Error;
    if (!state_count_ok(inst, "fmi3GetNominalsOfContinuousStates", nominals, nx)) return fmi3Error;
    for (k = 0; k < nx; k++) nominals[k] = 1.0;
    return fmi3OK;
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
