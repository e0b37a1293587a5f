/* The FMI 3.0 co-simulation layer shared by every model: the same model hooks as the
 * FMI 2.0 layer (fmu/fmi2/instance.h), so one model.c builds either FMU.
 *
 * The hooks are written against the FMI 2 status names (fmi2Status, fmi2OK, ...); here
 * they are fmi3Status, whose codes OK, Warning, Discard, Error, Fatal have the same
 * meaning. The variables are the FMI 2 FMU's scalars, held in the same typed arrays
 * (r, i, b, s); fmi3_layer.c maps the FMI 3 value references, unique across types
 * (fmi3_vr.h, generated), onto them: Float64 -> r, Int32 -> i, Boolean -> b. A model with
 * continuous states (N_STATES > 0) also gets Model Exchange, as in the FMI 2.0 layer.
 */
#ifndef INSTANCE_H
#define INSTANCE_H

#include <stdlib.h>

#include "fmi3Functions.h"
#include "variables.h"
#include "model.h"

typedef fmi3Status fmi2Status;
#define fmi2OK fmi3OK
#define fmi2Warning fmi3Warning
#define fmi2Discard fmi3Discard
#define fmi2Error fmi3Error
#define fmi2Fatal fmi3Fatal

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
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
    int logging_on;
    int model_exchange;                     /* instantiated by fmi3InstantiateModelExchange */
    int stale;                              /* derivatives (and, in ME, outputs) not evaluated
                                               since the last change of time, states, inputs */
    const char *string_ptr[N_STRING + 1];   /* returned by fmi3GetString */
    /* The resourcePath given to fmi3Instantiate* ("" if none: FMI 3 gives a path, not a URI),
     * and memory a model allocates with model_alloc for data read from its resources (not
     * part of the FMU state); the layer frees it. */
    char resource_location[4096];
    void *model_memory;
} Instance;

/* Memory for model code (FMI 3 has no allocation callbacks): zeroed, freed with model_free. */
static inline void *model_alloc(Instance *inst, size_t count, size_t size) { (void)inst; return calloc(count, size); }
static inline void model_free(Instance *inst, void *p) { (void)inst; free(p); }

enum {
    STATE_INSTANTIATED = 1 << 0,
    STATE_INITIALIZATION = 1 << 1,
    STATE_STEP_COMPLETE = 1 << 2,           /* FMI 3: step mode */
    STATE_TERMINATED = 1 << 3,
    STATE_ERROR = 1 << 4,
    STATE_FATAL = 1 << 5,
    STATE_EVENT_MODE = 1 << 6,              /* Model Exchange */
    STATE_CONTINUOUS_TIME = 1 << 7          /* Model Exchange */
};

#define R(vr) (inst->d.r[(vr)])
#define I(vr) (inst->d.i[(vr)])
#define B(vr) (inst->d.b[(vr)])

void log_error(Instance *inst, const char *fmt, ...);
void log_event(Instance *inst, const char *fmt, ...);

/* ---- hooks every model implements (see fmu/fmi2/instance.h) ---- */
fmi2Status model_initialize(Instance *inst);
fmi2Status model_do_step(Instance *inst, double t, double h);
int model_check_state(Instance *inst);

#if N_STATES > 0
/* A model with continuous states: Model Exchange (see fmu/fmi2/instance.h). */
void model_get_states(const Instance *inst, double x[N_STATES]);
void model_set_states(Instance *inst, const double x[N_STATES]);
fmi2Status model_evaluate(Instance *inst, int outputs);
#endif

#endif
