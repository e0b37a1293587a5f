/* Model Exchange of both layers (model_exchange.h). The plant's torque noise is drawn per
 * co-simulation step and is not part of Model Exchange. */
#include <math.h>

#include "instance.h"
#include "layer.h"
#include "model_exchange.h"

#if N_STATES > 0
fmi2Status layer_enter_event_mode(Instance *inst, const char *function)
{
    return layer_change_state(inst, function, MASK_EnterEventMode, STATE_EVENT_MODE);
}

fmi2Status layer_enter_continuous_time_mode(Instance *inst, const char *function)
{
    return layer_change_state(inst, function, MASK_EnterContinuousTimeMode, STATE_CONTINUOUS_TIME);
}

fmi2Status layer_set_time(Instance *inst, const char *function, double time)
{
    if (!layer_allowed(inst, function, MASK_SetTime)) return fmi2Error;
    if (!isfinite(time)) {
        log_error(inst, "%s: time %g is not finite", function, time);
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

fmi2Status layer_set_continuous_states(Instance *inst, const char *function, const double x[], size_t nx)
{
    size_t k;
    if (!layer_allowed(inst, function, MASK_SetContinuousStates)) return fmi2Error;
    if (!state_count_ok(inst, function, x, nx)) return fmi2Error;
    for (k = 0; k < nx; k++)
        if (!isfinite(x[k])) {
            log_error(inst, "%s: %s = %g is not finite", function, REAL_NAME[STATE_VR[k]], x[k]);
            return fmi2Error;
        }
    model_set_states(inst, x);
    inst->stale = 1;
    return fmi2OK;
}

fmi2Status layer_get_continuous_states(Instance *inst, const char *function, double x[], size_t nx)
{
    if (!layer_allowed(inst, function, MASK_GetStates)) return fmi2Error;
    if (!state_count_ok(inst, function, x, nx)) return fmi2Error;
    if (layer_update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    model_get_states(inst, x);
    return fmi2OK;
}

fmi2Status layer_get_derivatives(Instance *inst, const char *function, double dx[], size_t nx)
{
    size_t k;
    if (!layer_allowed(inst, function, MASK_GetStates)) return fmi2Error;
    if (!state_count_ok(inst, function, dx, nx)) return fmi2Error;
    if (layer_update_in_initialization(inst) > fmi2Warning) return fmi2Error;
    if (inst->stale) {
        if (model_evaluate(inst, inst->model_exchange) > fmi2Warning) return fmi2Error;
        inst->stale = 0;
    }
    for (k = 0; k < nx; k++) dx[k] = inst->d.r[DERIVATIVE_VR[k]];
    return fmi2OK;
}

fmi2Status layer_get_event_indicators(Instance *inst, const char *function, size_t ni)
{
    if (!layer_allowed(inst, function, MASK_GetStates)) return fmi2Error;
    if (ni != 0) {
        log_error(inst, "%s: %lu asked for, the FMU has none", function, (unsigned long)ni);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status layer_get_nominals(Instance *inst, const char *function, double nominals[], size_t nx)
{
    size_t k;
    if (!layer_allowed(inst, function, MASK_GetStates | STATE_INSTANTIATED)) return fmi2Error;
    if (!state_count_ok(inst, function, nominals, nx)) return fmi2Error;
    for (k = 0; k < nx; k++) nominals[k] = 1.0;
    return fmi2OK;
}
#endif
