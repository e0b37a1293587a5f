/* FMI 2.0 co-simulation API, written once for every model of the project.
 *
 * Each function checks the instance's state against its mask of allowed
 * states, then dispatches by value reference into the instance's typed
 * arrays. The model provides model_initialize, model_do_step and
 * model_check_state. Values are checked here against the bounds and relations
 * generated from the variable list (variables.c): parameters before the model
 * initializes, inputs when they are set, a restored FMU state field by field.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"

#define ANY_STATE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | \
                   STATE_TERMINATED | STATE_ERROR | STATE_FATAL)

/* Per-function masks of allowed states (FMI 2.0 standard, section 4.2.4). */
#define MASK_SetDebugLogging (ANY_STATE & ~STATE_FATAL)
#define MASK_SetupExperiment STATE_INSTANTIATED
#define MASK_EnterInitializationMode STATE_INSTANTIATED
#define MASK_ExitInitializationMode STATE_INITIALIZATION
#define MASK_Terminate (STATE_STEP_COMPLETE | STATE_ERROR)
#define MASK_Reset (ANY_STATE & ~STATE_FATAL)
#define MASK_Get (STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR)
#define MASK_Set (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE)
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

/* ---------------------------------------------------------------- bounds */

static int is_parameter(unsigned char causality)
{
    return causality == CAUSALITY_PARAMETER || causality == CAUSALITY_TUNABLE_PARAMETER;
}

static const char *value_kind(unsigned char causality)
{
    return causality == CAUSALITY_INPUT ? "input" : is_parameter(causality) ? "parameter" : "output";
}

/* 1 (after logging "<prefix>[<kind> ]<name> = <value> ...") if the Real `vr` may not take
 * value v: not finite, or outside its bounds when `ranged`. */
static int real_refused(Instance *inst, const char *prefix, int vr, double v, int ranged)
{
    const char *kind = value_kind(REAL_CAUSALITY[vr]);
    if (!isfinite(v)) {
        log_error(inst, "%s%s = %g is not a finite number", prefix, REAL_NAME[vr], v);
        return 1;
    }
    if (ranged && ((REAL_MIN_EXCLUSIVE[vr] ? v <= REAL_MIN[vr] : v < REAL_MIN[vr]) || v > REAL_MAX[vr])) {
        log_error(inst, "%s%s %s = %g is out of range; allowed: %c%g, %g]", prefix, kind, REAL_NAME[vr],
                  v, REAL_MIN_EXCLUSIVE[vr] ? '(' : '[', REAL_MIN[vr], REAL_MAX[vr]);
        return 1;
    }
    return 0;
}

static int integer_refused(Instance *inst, const char *prefix, int vr, int v)
{
    if (v < INTEGER_MIN[vr] || v > INTEGER_MAX[vr]) {
        log_error(inst, "%s%s %s = %d is out of range; allowed: [%d, %d]", prefix,
                  value_kind(INTEGER_CAUSALITY[vr]), INTEGER_NAME[vr], v, INTEGER_MIN[vr], INTEGER_MAX[vr]);
        return 1;
    }
    return 0;
}

static void report_error(void *ctx, const char *message)
{
    log_error((Instance *)ctx, "%s", message);
}

/* Every parameter within its bounds, then every relation: the number of violations,
 * each logged as cycle_runner.variables.ModelVariables.check words it. */
static int parameter_violations(Instance *inst, const char *prefix)
{
    int bad = 0, vr;
    for (vr = 0; vr < N_REAL; vr++)
        if (is_parameter(REAL_CAUSALITY[vr]))
            bad += real_refused(inst, prefix, vr, inst->d.r[vr], 1);
    for (vr = 0; vr < N_INTEGER; vr++)
        if (is_parameter(INTEGER_CAUSALITY[vr]))
            bad += integer_refused(inst, prefix, vr, inst->d.i[vr]);
    if (bad)
        return bad;
    return variables_check_relations(inst->d.r, inst->d.i, inst->d.b, report_error, inst);
}

/* The parameters are checked here, so a model initializes only from values in range. */
static fmi2Status initialize_model(Instance *inst)
{
    if (parameter_violations(inst, "") != 0)
        return fmi2Error;
    return model_initialize(inst);
}

/* In initialization mode the outputs are whatever the current parameters and
 * inputs make them (FMI 2.0: the initial unknowns can be read there), so a master
 * can propagate them before the first step. */
static fmi2Status update_in_initialization(Instance *inst)
{
    if (inst->d.state != STATE_INITIALIZATION) return fmi2OK;
    return initialize_model(inst);
}

/* ---------------------------------------------------------------- start values */

static void set_start_values(Instance *inst)
{
    int k;
    for (k = 0; k < N_REAL; k++) inst->d.r[k] = REAL_START[k];
    for (k = 0; k < N_INTEGER; k++) inst->d.i[k] = INTEGER_START[k];
    for (k = 0; k < N_BOOLEAN; k++) inst->d.b[k] = BOOLEAN_START[k];
    for (k = 0; k < N_STRING; k++) {
        strncpy(inst->d.s[k], STRING_START[k], STRING_MAX - 1);
        inst->d.s[k][STRING_MAX - 1] = '\0';
    }
    memset(&inst->d.m, 0, sizeof inst->d.m);
    inst->d.time = 0.0;
}

/* May a variable of this causality be set in the instance's current state?
 * Inputs and tunable parameters always (where setting is allowed at all);
 * fixed parameters only before initialization ends. */
static int settable(const Instance *inst, unsigned char causality)
{
    if (causality == CAUSALITY_INPUT || causality == CAUSALITY_TUNABLE_PARAMETER) return 1;
    if (causality == CAUSALITY_PARAMETER)
        return inst->d.state & (STATE_INSTANTIATED | STATE_INITIALIZATION);
    return 0;
}

static const char *causality_name(unsigned char c)
{
    switch (c) {
    case CAUSALITY_PARAMETER: return "fixed parameter";
    case CAUSALITY_TUNABLE_PARAMETER: return "tunable parameter";
    case CAUSALITY_INPUT: return "input";
    case CAUSALITY_OUTPUT: return "output";
    default: return "local";
    }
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
    if (fmuType != fmi2CoSimulation) {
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
    set_start_values(inst);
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
    inst->d.state = STATE_STEP_COMPLETE;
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
    set_start_values(inst);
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
        if (!settable(inst, causality)) {
            log_error(inst, "fmi2SetReal: %s (%s) cannot be set in this state",
                      REAL_NAME[vr[k]], causality_name(causality));
            return fmi2Error;
        }
        if (real_refused(inst, "fmi2SetReal: ", (int)vr[k], value[k], causality == CAUSALITY_INPUT || tuned))
            return fmi2Error;
        retune |= tuned;
    }
    if (retune) {
        double previous[N_REAL + 1];
        memcpy(previous, inst->d.r, sizeof previous);
        for (k = 0; k < nvr; k++) inst->d.r[vr[k]] = value[k];
        if (variables_check_relations(inst->d.r, inst->d.i, inst->d.b, report_error, inst) != 0) {
            memcpy(inst->d.r, previous, sizeof previous);
            return fmi2Error;
        }
        return fmi2OK;
    }
    for (k = 0; k < nvr; k++) inst->d.r[vr[k]] = value[k];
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
        if (!settable(inst, causality)) {
            log_error(inst, "fmi2SetInteger: %s (%s) cannot be set in this state",
                      INTEGER_NAME[vr[k]], causality_name(causality));
            return fmi2Error;
        }
        if ((causality == CAUSALITY_INPUT || tuned) && integer_refused(inst, "fmi2SetInteger: ", (int)vr[k], value[k]))
            return fmi2Error;
        retune |= tuned;
    }
    if (retune) {
        int previous[N_INTEGER + 1];
        memcpy(previous, inst->d.i, sizeof previous);
        for (k = 0; k < nvr; k++) inst->d.i[vr[k]] = value[k];
        if (variables_check_relations(inst->d.r, inst->d.i, inst->d.b, report_error, inst) != 0) {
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
        if (!settable(inst, BOOLEAN_CAUSALITY[vr[k]])) {
            log_error(inst, "fmi2SetBoolean: %s (%s) cannot be set in this state",
                      BOOLEAN_NAME[vr[k]], causality_name(BOOLEAN_CAUSALITY[vr[k]]));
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
        if (!settable(inst, STRING_CAUSALITY[vr[k]])) {
            log_error(inst, "fmi2SetString: %s (%s) cannot be set in this state",
                      STRING_NAME[vr[k]], causality_name(STRING_CAUSALITY[vr[k]]));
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
    int bad = 0, k, live;
    snprintf(prefix, sizeof prefix, "%s: ", function);
    if (d->state != STATE_INSTANTIATED && d->state != STATE_INITIALIZATION && d->state != STATE_STEP_COMPLETE
        && d->state != STATE_TERMINATED && d->state != STATE_ERROR) {
        log_error(inst, "%smodel state %d is not one an FMU state can hold", prefix, d->state);
        return 0;
    }
    live = d->state & (STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR);
    if (!isfinite(d->time)) {
        log_error(inst, "%stime = %g is not finite", prefix, d->time);
        bad++;
    }
    for (k = 0; k < N_STRING; k++)
        if (!memchr(d->s[k], '\0', STRING_MAX)) {
            log_error(inst, "%sstring %s is not terminated", prefix, STRING_NAME[k]);
            bad++;
        }
    for (k = 0; k < N_REAL; k++) {
        const unsigned char causality = REAL_CAUSALITY[k];
        if (causality == CAUSALITY_INPUT || is_parameter(causality))
            bad += real_refused(inst, prefix, k, d->r[k], causality == CAUSALITY_INPUT || live);
        else if (d->state != STATE_ERROR)
            bad += real_refused(inst, prefix, k, d->r[k], 0);
    }
    for (k = 0; k < N_INTEGER; k++)
        if (INTEGER_CAUSALITY[k] == CAUSALITY_INPUT || (live && is_parameter(INTEGER_CAUSALITY[k])))
            bad += integer_refused(inst, prefix, k, d->i[k]);
    for (k = 0; k < N_BOOLEAN; k++)
        if (d->b[k] != 0 && d->b[k] != 1) {
            log_error(inst, "%s%s = %d is not a boolean (0 or 1)", prefix, BOOLEAN_NAME[k], d->b[k]);
            bad++;
        }
    if (bad == 0 && live) {
        bad += variables_check_relations(d->r, d->i, d->b, report_error, inst);
        if (bad == 0 && !model_check_state(inst))
            bad++;
    }
    return bad == 0;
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
