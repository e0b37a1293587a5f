/* The bodies of the FMI calls both layers (fmu/fmi2/, fmu/fmi3/) share (layer.c): the state
 * machine's masks and transitions, setting values, the co-simulation step. The FMU state is in
 * fmu_state.h, Model Exchange in model_exchange.h. Each layer keeps its FMI version's
 * signatures, value-reference mapping and logger and calls these; they are built with either
 * layer's instance.h (the same Instance data, the FMI 2 status names, which FMI 3 maps onto its
 * own, and the types LayerValueReference, LayerInteger, LayerBoolean of its API).
 *
 * `function` names the FMI call in the messages ("fmi2SetReal"); `prefix` is the same with
 * ": " appended, given whole so that a call that logs nothing formats nothing.
 */
#ifndef LAYER_H
#define LAYER_H

#include <stddef.h>

#include "instance.h"

#define ANY_STATE (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | \
                   STATE_TERMINATED | STATE_ERROR | STATE_FATAL | STATE_EVENT_MODE | \
                   STATE_CONTINUOUS_TIME)
#define ME_RUNNING (STATE_EVENT_MODE | STATE_CONTINUOUS_TIME)

/* Per-function masks of allowed states, the same in FMI 2.0 (section 4.2.4, Model Exchange
 * 3.2.3) and FMI 3.0 (sections 4.2, 3.2) for the calls both have. */
#define MASK_SetDebugLogging (ANY_STATE & ~STATE_FATAL)
#define MASK_EnterInitializationMode STATE_INSTANTIATED
#define MASK_ExitInitializationMode STATE_INITIALIZATION
#define MASK_Terminate (STATE_STEP_COMPLETE | STATE_ERROR | ME_RUNNING)
#define MASK_Reset (ANY_STATE & ~STATE_FATAL)
#define MASK_Get (STATE_INITIALIZATION | STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR | ME_RUNNING)
#define MASK_Set (STATE_INSTANTIATED | STATE_INITIALIZATION | STATE_STEP_COMPLETE | ME_RUNNING)
#define MASK_DoStep STATE_STEP_COMPLETE
#define MASK_FMUState (ANY_STATE & ~STATE_FATAL)
#define MASK_EnterEventMode ME_RUNNING
#define MASK_NewDiscreteStates STATE_EVENT_MODE
#define MASK_EnterContinuousTimeMode STATE_EVENT_MODE
#define MASK_CompletedIntegratorStep STATE_CONTINUOUS_TIME
#define MASK_SetTime ME_RUNNING
#define MASK_SetContinuousStates STATE_CONTINUOUS_TIME
#define MASK_GetStates (STATE_INITIALIZATION | ME_RUNNING | STATE_TERMINATED | STATE_ERROR)

/* 1 if the instance exists and its state is in `mask`; else 0, logged as an illegal call
 * sequence. */
int layer_allowed(Instance *inst, const char *function, int mask);
/* A call that only moves the instance to `state`, where `mask` allows it: fmi2OK, else
 * fmi2Error (layer_allowed). */
fmi2Status layer_change_state(Instance *inst, const char *function, int mask, int state);

/* ---- the instance's life ---- */

/* A new instance (its names and callbacks set): the start values, the model's data zeroed,
 * time 0, instantiated; logged as an event. */
void layer_instantiated(Instance *inst, const char *function);
/* The model's memory and the instance, through model_free. */
void layer_free_instance(Instance *inst);
fmi2Status layer_set_debug_logging(Instance *inst, const char *function, int on);
/* Initialization ends: the parameters checked, model_initialize; on to event mode (Model
 * Exchange) or step mode. A refused parameter leaves the instance in initialization mode,
 * so the importer may correct it and try again. */
fmi2Status layer_exit_initialization(Instance *inst, const char *function);
fmi2Status layer_terminate(Instance *inst, const char *function);
/* Back to the start values, instantiated. */
fmi2Status layer_reset(Instance *inst, const char *function);

/* ---- before values are read ---- */

/* In initialization mode the outputs are whatever the current parameters and inputs make
 * them (the initial unknowns can be read there), so a master can propagate them before the
 * first step: model_initialize on the parameters, once they are found within bounds. */
fmi2Status layer_update_in_initialization(Instance *inst);

/* Model Exchange evaluates derivatives and outputs at the present time, states and inputs
 * once they changed; co-simulation computes the outputs in the step and the derivatives
 * (locals there) only when one of them is read: Real k = vr[k] - offset, for the vr[k] at or
 * past `offset` (below it: FMI 3's time). */
fmi2Status layer_evaluate_if_stale(Instance *inst, const LayerValueReference vr[], size_t nvr,
                                   unsigned int offset);

/* ---- setting values: variable k is vr[k] - offset, the references already checked ---- */

/* Inputs are checked against their bounds whenever they are set; a tunable parameter set in
 * step mode against its bounds and, once applied, every relation. Fixed parameters are
 * checked when initialization ends (they may be set in any order). A refused call changes
 * nothing. */
fmi2Status layer_set_reals(Instance *inst, const char *prefix, const LayerValueReference vr[],
                           unsigned int offset, size_t nvr, const double values[]);
fmi2Status layer_set_integers(Instance *inst, const char *prefix, const LayerValueReference vr[],
                              unsigned int offset, size_t nvr, const LayerInteger values[]);
fmi2Status layer_set_booleans(Instance *inst, const char *prefix, const LayerValueReference vr[],
                              unsigned int offset, size_t nvr, const LayerBoolean values[]);
/* Strings shorter than STRING_MAX, copied into the instance. */
fmi2Status layer_set_strings(Instance *inst, const char *prefix, const LayerValueReference vr[],
                             unsigned int offset, size_t nvr, const char *const values[]);

/* ---- co-simulation ---- */

/* From t (the instance's time, within 1e-9 relative) to t + h with model_do_step; a failed
 * step puts the instance in the error state. */
fmi2Status layer_do_step(Instance *inst, const char *function, double t, double h);

#endif
