/* The FMI 2.0 co-simulation layer shared by every model.
 *
 * fmi2_layer.c implements the whole fmi2Functions.h API once: instance
 * lifecycle, the per-function mask of allowed states, value-reference
 * dispatch, logging through the importer's callback and get/set/serialize
 * of the FMU state. A model supplies:
 *   - model.h: `typedef struct {...} ModelData;` plain data, no pointers
 *     (the FMU state is a byte copy of InstanceData);
 *   - variables.h / variables.c: generated from cycle_runner/variables.py
 *     (VR_<name> macros, N_REAL..N_STRING, start values and causalities);
 *   - model.c: the hooks declared at the end of this file.
 * The layer checks every parameter against the generated bounds and relations
 * before model_initialize, every input at fmi2SetReal / fmi2SetInteger, and a
 * restored FMU state field by field, so the model sees only values in range.
 * There are no globals: everything lives in one Instance.
 */
#ifndef INSTANCE_H
#define INSTANCE_H

#include "fmi2Functions.h"
#include "variables.h"
#include "model.h"

#define STRING_MAX 256

/* Arrays of size 0 are not C99; the counts are padded by one. */
typedef struct {
    int state;                              /* one of the ModelState bits */
    double time;                            /* current communication point */
    double r[N_REAL + 1];
    int i[N_INTEGER + 1];
    int b[N_BOOLEAN + 1];
    char s[N_STRING + 1][STRING_MAX];
    ModelData m;                            /* the model's own states */
} InstanceData;

typedef struct {
    InstanceData d;                         /* everything an FMU state holds */
    char instance_name[STRING_MAX];
    fmi2CallbackFunctions cb;
    int logging_on;
    const char *string_ptr[N_STRING + 1];   /* returned by fmi2GetString */
    int model_exchange;                     /* instantiated as fmi2ModelExchange */
    int stale;                              /* derivatives (and, in ME, outputs) not yet
                                               evaluated at the present time, states, inputs */
    /* The fmuResourceLocation URI given to fmi2Instantiate ("" if none), and memory a
     * model allocates with cb.allocateMemory for data read from its resources (not part
     * of the FMU state: it must not change after it is read); the layer frees it. */
    char resource_location[4096];
    void *model_memory;
} Instance;

/* Memory for model code, through the importer's callbacks (zeroed, freed with model_free). */
static inline void *model_alloc(Instance *inst, size_t count, size_t size) { return inst->cb.allocateMemory(count, size); }
static inline void model_free(Instance *inst, void *p) { inst->cb.freeMemory(p); }

/* Model states, as bits, for the per-function masks. */
enum {
    STATE_INSTANTIATED = 1 << 0,
    STATE_INITIALIZATION = 1 << 1,
    STATE_STEP_COMPLETE = 1 << 2,
    STATE_TERMINATED = 1 << 3,
    STATE_ERROR = 1 << 4,
    STATE_FATAL = 1 << 5,
    STATE_EVENT_MODE = 1 << 6,              /* Model Exchange */
    STATE_CONTINUOUS_TIME = 1 << 7          /* Model Exchange */
};

/* Access to variables by value reference, for model code: R(VR_q + k). */
#define R(vr) (inst->d.r[(vr)])
#define I(vr) (inst->d.i[(vr)])
#define B(vr) (inst->d.b[(vr)])

/* Log through the importer's callback; category "logError" / "logEvents". */
void log_error(Instance *inst, const char *fmt, ...);
void log_event(Instance *inst, const char *fmt, ...);

/* ---- hooks every model implements ---- */

/* Called by fmi2ExitInitializationMode: check the parameters (log and return
 * fmi2Error naming the bad one), derive what the model needs from them,
 * set the initial states and compute the outputs at time inst->d.time. */
fmi2Status model_initialize(Instance *inst);

/* Advance from t to t + h, reading inputs and writing outputs in inst->d.r.
 * Returns fmi2Error (after logging why) if the step cannot be completed. */
fmi2Status model_do_step(Instance *inst, double t, double h);

/* Called after fmi2SetFMUstate / fmi2DeSerializeFMUstate for a state past
 * initialization, once the layer has found every variable within its bounds
 * and every relation holding: is the model's own data inst->d.m consistent
 * (indices and counts in range, every double finite)? Returns 1 if so; else
 * logs why with log_error and returns 0, and the layer keeps the previous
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
