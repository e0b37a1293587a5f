/* What both FMI layers (fmu/fmi2/, fmu/fmi3/) check, written once: values against the
 * bounds and relations generated from the variable list (variables.c), the start values,
 * which causality may be set when, and a restored FMU state's data field by field. Built
 * with either layer's instance.h (the same Instance data, the same status names).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "instance.h"
#include "layer_checks.h"

int layer_is_parameter(unsigned char causality)
{
    return causality == CAUSALITY_PARAMETER || causality == CAUSALITY_TUNABLE_PARAMETER;
}

const char *layer_value_kind(unsigned char causality)
{
    return causality == CAUSALITY_INPUT ? "input" : layer_is_parameter(causality) ? "parameter" : "output";
}

/* 1 (after logging "<prefix>[<kind> ]<name> = <value> ...") if the Real `vr` may not take
 * value v: not finite, or outside its bounds when `ranged`. */
int layer_real_refused(Instance *inst, const char *prefix, int vr, double v, int ranged)
{
    const char *kind = layer_value_kind(REAL_CAUSALITY[vr]);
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

int layer_integer_refused(Instance *inst, const char *prefix, int vr, int v)
{
    if (v < INTEGER_MIN[vr] || v > INTEGER_MAX[vr]) {
        log_error(inst, "%s%s %s = %d is out of range; allowed: [%d, %d]", prefix,
                  layer_value_kind(INTEGER_CAUSALITY[vr]), INTEGER_NAME[vr], v, INTEGER_MIN[vr], INTEGER_MAX[vr]);
        return 1;
    }
    return 0;
}

void layer_report_error(void *ctx, const char *message)
{
    log_error((Instance *)ctx, "%s", message);
}

/* Every parameter within its bounds, then every relation: the number of violations,
 * each logged as cycle_runner.variables.ModelVariables.check words it. */
int layer_parameter_violations(Instance *inst, const char *prefix)
{
    int bad = 0, vr;
    for (vr = 0; vr < N_REAL; vr++)
        if (layer_is_parameter(REAL_CAUSALITY[vr]))
            bad += layer_real_refused(inst, prefix, vr, inst->d.r[vr], 1);
    for (vr = 0; vr < N_INTEGER; vr++)
        if (layer_is_parameter(INTEGER_CAUSALITY[vr]))
            bad += layer_integer_refused(inst, prefix, vr, inst->d.i[vr]);
    if (bad)
        return bad;
    return variables_check_relations(inst->d.r, inst->d.i, inst->d.b, layer_report_error, inst);
}

void layer_set_start_values(Instance *inst)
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
int layer_settable(const Instance *inst, unsigned char causality)
{
    if (causality == CAUSALITY_INPUT || causality == CAUSALITY_TUNABLE_PARAMETER) return 1;
    if (causality == CAUSALITY_PARAMETER)
        return inst->d.state & (STATE_INSTANTIATED | STATE_INITIALIZATION);
    return 0;
}

const char *layer_causality_name(unsigned char c)
{
    switch (c) {
    case CAUSALITY_PARAMETER: return "fixed parameter";
    case CAUSALITY_TUNABLE_PARAMETER: return "tunable parameter";
    case CAUSALITY_INPUT: return "input";
    case CAUSALITY_OUTPUT: return "output";
    default: return "local";
    }
}

int layer_data_valid(Instance *inst, const char *prefix, int live)
{
    const InstanceData *d = &inst->d;
    int bad = 0, k;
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
        if (causality == CAUSALITY_INPUT || layer_is_parameter(causality))
            bad += layer_real_refused(inst, prefix, k, d->r[k], causality == CAUSALITY_INPUT || live);
        else if (d->state != STATE_ERROR)
            bad += layer_real_refused(inst, prefix, k, d->r[k], 0);
    }
    for (k = 0; k < N_INTEGER; k++)
        if (INTEGER_CAUSALITY[k] == CAUSALITY_INPUT || (live && layer_is_parameter(INTEGER_CAUSALITY[k])))
            bad += layer_integer_refused(inst, prefix, k, d->i[k]);
    for (k = 0; k < N_BOOLEAN; k++)
        if (d->b[k] != 0 && d->b[k] != 1) {
            log_error(inst, "%s%s = %d is not a boolean (0 or 1)", prefix, BOOLEAN_NAME[k], d->b[k]);
            bad++;
        }
    if (bad == 0 && live) {
        bad += variables_check_relations(d->r, d->i, d->b, layer_report_error, inst);
        if (bad == 0 && !model_check_state(inst))
            bad++;
    }
    return bad == 0;
}

