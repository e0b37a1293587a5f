/* What a model sees of either FMI layer, included by each layer's instance.h after its
 * Instance: variable access, logging, and the hooks every model implements (model.c). The
 * hooks are written against the FMI 2 status names (fmi2Status, fmi2OK, ...), which the FMI
 * 3.0 layer maps onto fmi3Status (same codes, same meaning), so one model.c builds either FMU. */
#ifndef MODEL_HOOKS_H
#define MODEL_HOOKS_H

/* Access to variables by value reference, for model code: R(VR_q + k). */
#define R(vr) (inst->d.r[(vr)])
#define I(vr) (inst->d.i[(vr)])
#define B(vr) (inst->d.b[(vr)])

/* Log through the importer's callback; category "logError" / "logEvents". */
void log_error(Instance *inst, const char *fmt, ...);
void log_event(Instance *inst, const char *fmt, ...);

/* ---- hooks every model implements ---- */

/* Called when initialization ends (and on reads in initialization mode): check the
 * parameters (log and return fmi2Error naming the bad one), derive what the model needs from
 * them, set the initial states and compute the outputs at time inst->d.time. */
fmi2Status model_initialize(Instance *inst);

/* Advance from t to t + h, reading inputs and writing outputs in inst->d.r.
 * Returns fmi2Error (after logging why) if the step cannot be completed. */
fmi2Status model_do_step(Instance *inst, double t, double h);

/* Called after a set or deserialized FMU state past initialization, once the layer has
 * found every variable within its bounds and every relation holding: is the model's own
 * data inst->d.m consistent (indices and counts in range, every double finite)? Returns 1
 * if so; else logs why with log_error and returns 0, and the layer keeps the previous
 * state and returns fmi2Error. */
int model_check_state(Instance *inst);

#if N_STATES > 0
/* ---- Model Exchange hooks (a model with continuous states: N_STATES > 0) ---- */

/* The continuous states x, in the order of STATE_VR (generated from the variable list). */
void model_get_states(const Instance *inst, double x[N_STATES]);
void model_set_states(Instance *inst, const double x[N_STATES]);

/* Evaluate at time inst->d.time, the present states and inputs: the derivatives into the
 * Reals DERIVATIVE_VR and, when `outputs` (Model Exchange), every output. Returns fmi2Error
 * (after logging why) if they cannot be evaluated there. */
fmi2Status model_evaluate(Instance *inst, int outputs);
#endif

#endif
