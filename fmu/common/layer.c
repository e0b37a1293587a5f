/* The FMI calls' bodies both layers share (layer.h): written once against the Instance and the
 * FMI 2 status names, called by fmi2_layer.c and fmi3_layer.c with their own function names.
 */
#include <math.h>
#include <string.h>

#include "instance.h"
#include "layer.h"
#include "layer_checks.h"

int layer_allowed(Instance *inst, const char *function, int mask)
{
    if (!inst) return 0;
    if (inst->d.state & mask) return 1;
    log_error(inst, "%s: not allowed in the current state (illegal call sequence)", function);
    return 0;
}

/* ---------------------------------------------------------------- the instance's life */

void layer_instantiated(Instance *inst, const char *function)
{
    int k;
    layer_set_start_values(inst);
    inst->stale = 1;
    for (k = 0; k < N_STRING; k++) inst->string_ptr[k] = inst->d.s[k];
    inst->d.state = STATE_INSTANTIATED;
    log_event(inst, "%s: %s instantiated", function, MODEL_NAME);
}

void layer_free_instance(Instance *inst)
{
    if (!inst) return;
    if (inst->model_memory) model_free(inst, inst->model_memory);
    model_free(inst, inst);
}

fmi2Status layer_set_debug_logging(Instance *inst, const char *function, int on)
{
    if (!layer_allowed(inst, function, MASK_SetDebugLogging)) return fmi2Error;
    inst->logging_on = on ? 1 : 0;
    return fmi2OK;
}

/* The parameters are checked here, so a model initializes only from values in range. */
static fmi2Status initialize_model(Instance *inst)
{
    if (layer_parameter_violations(inst, "") != 0)
        return fmi2Error;
    inst->stale = 1;
    return model_initialize(inst);
}

fmi2Status layer_exit_initialization(Instance *inst, const char *function)
{
    fmi2Status status;
    if (!layer_allowed(inst, function, MASK_ExitInitializationMode)) return fmi2Error;
    status = initialize_model(inst);
    if (status > fmi2Warning)
        return status;  /* stay in initialization mode: the importer may correct a parameter */
    inst->d.state = inst->model_exchange ? STATE_EVENT_MODE : STATE_STEP_COMPLETE;
    return status;
}

fmi2Status layer_change_state(Instance *inst, const char *function, int mask, int state)
{
    if (!layer_allowed(inst, function, mask)) return fmi2Error;
    inst->d.state = state;
    return fmi2OK;
}

fmi2Status layer_terminate(Instance *inst, const char *function)
{
    return layer_change_state(inst, function, MASK_Terminate, STATE_TERMINATED);
}

fmi2Status layer_reset(Instance *inst, const char *function)
{
    if (!layer_allowed(inst, function, MASK_Reset)) return fmi2Error;
    layer_set_start_values(inst);
    inst->stale = 1;
    inst->d.state = STATE_INSTANTIATED;
    return fmi2OK;
}

/* ---------------------------------------------------------------- before values are read */

fmi2Status layer_update_in_initialization(Instance *inst)
{
    if (inst->d.state != STATE_INITIALIZATION) return fmi2OK;
    return initialize_model(inst);
}

fmi2Status layer_evaluate_if_stale(Instance *inst, const LayerValueReference vr[], size_t nvr,
                                   unsigned int offset)
{
#if N_STATES > 0
    size_t k;
    int needed = inst->model_exchange && (inst->d.state & (ME_RUNNING | STATE_INITIALIZATION));
    if (!inst->stale) return fmi2OK;
    for (k = 0; k < nvr && !needed && vr; k++)
        needed = vr[k] >= offset && REAL_IS_DERIVATIVE[vr[k] - offset];
    if (!needed) return fmi2OK;
    if (model_evaluate(inst, inst->model_exchange) > fmi2Warning) return fmi2Error;
    inst->stale = 0;
#else
    (void)inst; (void)vr; (void)nvr; (void)offset;
#endif
    return fmi2OK;
}

/* ---------------------------------------------------------------- setting values */

static int refuse_unsettable(Instance *inst, const char *prefix, const char *name, unsigned char causality)
{
    if (layer_settable(inst, causality)) return 0;
    log_error(inst, "%s%s (%s) cannot be set in this state", prefix, name, layer_causality_name(causality));
    return 1;
}

/* A call that retuned a tunable parameter between steps must keep the relations between the
   variables (cycle_runner/variables.py); where they fail, the store is put back as it was. */
static int relations_kept(Instance *inst, void *store, const void *previous, size_t size)
{
    if (variables_check_relations(inst->d.r, inst->d.i, inst->d.b, layer_report_error, inst) == 0) return 1;
    memcpy(store, previous, size);
    return 0;
}

fmi2Status layer_set_reals(Instance *inst, const char *prefix, const LayerValueReference vr[],
                           unsigned int offset, size_t nvr, const double values[])
{
    size_t k;
    int retune = 0;
    double previous[N_REAL + 1];
    /* Check everything first: a refused call changes nothing. */
    for (k = 0; k < nvr; k++) {
        const int index = (int)(vr[k] - offset);
        const unsigned char causality = REAL_CAUSALITY[index];
        const int tuned = causality == CAUSALITY_TUNABLE_PARAMETER && inst->d.state == STATE_STEP_COMPLETE;
        if (refuse_unsettable(inst, prefix, REAL_NAME[index], causality)) return fmi2Error;
        if (layer_real_refused(inst, prefix, index, values[k], causality == CAUSALITY_INPUT || tuned))
            return fmi2Error;
        retune |= tuned;
    }
    if (retune) memcpy(previous, inst->d.r, sizeof previous);
    for (k = 0; k < nvr; k++) inst->d.r[vr[k] - offset] = values[k];
    if (retune && !relations_kept(inst, inst->d.r, previous, sizeof previous)) return fmi2Error;
    inst->stale = 1;
    return fmi2OK;
}

fmi2Status layer_set_integers(Instance *inst, const char *prefix, const LayerValueReference vr[],
                              unsigned int offset, size_t nvr, const LayerInteger values[])
{
    size_t k;
    int retune = 0;
    int previous[N_INTEGER + 1];
    for (k = 0; k < nvr; k++) {
        const int index = (int)(vr[k] - offset);
        const unsigned char causality = INTEGER_CAUSALITY[index];
        const int tuned = causality == CAUSALITY_TUNABLE_PARAMETER && inst->d.state == STATE_STEP_COMPLETE;
        if (refuse_unsettable(inst, prefix, INTEGER_NAME[index], causality)) return fmi2Error;
        if ((causality == CAUSALITY_INPUT || tuned) && layer_integer_refused(inst, prefix, index, values[k]))
            return fmi2Error;
        retune |= tuned;
    }
    if (retune) memcpy(previous, inst->d.i, sizeof previous);
    for (k = 0; k < nvr; k++) inst->d.i[vr[k] - offset] = values[k];
    if (retune && !relations_kept(inst, inst->d.i, previous, sizeof previous)) return fmi2Error;
    return fmi2OK;
}

fmi2Status layer_set_booleans(Instance *inst, const char *prefix, const LayerValueReference vr[],
                              unsigned int offset, size_t nvr, const LayerBoolean values[])
{
    size_t k;
    for (k = 0; k < nvr; k++)
        if (refuse_unsettable(inst, prefix, BOOLEAN_NAME[vr[k] - offset], BOOLEAN_CAUSALITY[vr[k] - offset]))
            return fmi2Error;
    for (k = 0; k < nvr; k++) inst->d.b[vr[k] - offset] = values[k] ? 1 : 0;
    return fmi2OK;
}

fmi2Status layer_set_strings(Instance *inst, const char *prefix, const LayerValueReference vr[],
                             unsigned int offset, size_t nvr, const char *const values[])
{
    size_t k;
    for (k = 0; k < nvr; k++) {
        const unsigned int index = vr[k] - offset;
        if (refuse_unsettable(inst, prefix, STRING_NAME[index], STRING_CAUSALITY[index])) return fmi2Error;
        if (!values[k] || strlen(values[k]) >= STRING_MAX) {
            log_error(inst, "%s%s must be a string shorter than %d characters", prefix, STRING_NAME[index],
                      STRING_MAX);
            return fmi2Error;
        }
    }
    for (k = 0; k < nvr; k++) strcpy(inst->d.s[vr[k] - offset], values[k]);
    return fmi2OK;
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status layer_do_step(Instance *inst, const char *function, double t, double h)
{
    fmi2Status status;
    double tol;
    if (!(h > 0.0) || !isfinite(h)) {
        log_error(inst, "%s: communication step size %g must be positive", function, h);
        return fmi2Error;
    }
    tol = 1e-9 * (1.0 + fabs(inst->d.time));
    if (!(fabs(t - inst->d.time) <= tol)) {
        log_error(inst, "%s: communication point %.12g does not continue from %.12g", function, t, inst->d.time);
        return fmi2Error;
    }
    status = model_do_step(inst, t, h);
    if (status > fmi2Warning) {
        inst->d.state = STATE_ERROR;
        return status;
    }
    inst->d.time = t + h;
    inst->stale = 1;
    return status;
}
