/* Model Exchange, for a model with continuous states (N_STATES > 0), both layers
 * (model_exchange.c): continuous states and their derivatives only, no event indicators and
 * no time events. `function` names the FMI call in the messages. */
#ifndef MODEL_EXCHANGE_H
#define MODEL_EXCHANGE_H

#include <stddef.h>

#include "instance.h"

#if N_STATES > 0
fmi2Status layer_enter_event_mode(Instance *inst, const char *function);
fmi2Status layer_enter_continuous_time_mode(Instance *inst, const char *function);
fmi2Status layer_set_time(Instance *inst, const char *function, double time);
/* x: the N_STATES continuous states (nx of them), in the order of STATE_VR. */
fmi2Status layer_set_continuous_states(Instance *inst, const char *function, const double x[], size_t nx);
fmi2Status layer_get_continuous_states(Instance *inst, const char *function, double x[], size_t nx);
/* Their derivatives at the present time, states and inputs (evaluated once they changed). */
fmi2Status layer_get_derivatives(Instance *inst, const char *function, double dx[], size_t nx);
/* The FMU has none: ni must be 0. */
fmi2Status layer_get_event_indicators(Instance *inst, const char *function, size_t ni);
/* 1 for every state. */
fmi2Status layer_get_nominals(Instance *inst, const char *function, double nominals[], size_t nx);
#endif

#endif
