/* The checks both FMI layers share (layer_checks.c). */
#ifndef LAYER_CHECKS_H
#define LAYER_CHECKS_H

#include "instance.h"

int layer_is_parameter(unsigned char causality);
const char *layer_value_kind(unsigned char causality);

/* 1 (after logging "<prefix>[<kind> ]<name> = <value> ...") if the Real `vr` may not take
 * value v: not finite, or outside its bounds when `ranged`. */
int layer_real_refused(Instance *inst, const char *prefix, int vr, double v, int ranged);
int layer_integer_refused(Instance *inst, const char *prefix, int vr, int v);

/* log_error of a relation's message (the report callback of variables_check_relations). */
void layer_report_error(void *ctx, const char *message);

/* Every parameter within its bounds, then every relation: the number of violations, each
 * logged as cycle_runner.variables.ModelVariables.check words it. */
int layer_parameter_violations(Instance *inst, const char *prefix);

/* The start values of every variable; the model's data zeroed; time 0. */
void layer_set_start_values(Instance *inst);

/* May a variable of this causality be set in the instance's current state? Inputs and
 * tunable parameters always (where setting is allowed at all), fixed parameters only
 * before initialization ends. */
int layer_settable(const Instance *inst, unsigned char causality);
const char *layer_causality_name(unsigned char c);

/* Is the instance data just restored into inst->d consistent (its model state already
 * checked by the layer)? A finite time, terminated strings, inputs within their bounds,
 * parameters within theirs (finite before initialization ends), outputs finite (except in
 * the error state), booleans 0 or 1; when `live` (past initialization) also the relations
 * and model_check_state. Logs every problem, prefixed by `prefix`. */
int layer_data_valid(Instance *inst, const char *prefix, int live);

#endif
