/* The FMI 3.0 co-simulation layer shared by every model: the same model hooks as the
 * FMI 2.0 layer (fmu/common/model_hooks.h), so one model.c builds either FMU.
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

typedef fmi3Status fmi2Status;
#define fmi2OK fmi3OK
#define fmi2Warning fmi3Warning
#define fmi2Discard fmi3Discard
#define fmi2Error fmi3Error
#define fmi2Fatal fmi3Fatal

/* The API's types, for the call bodies in fmu/common/ shared with the FMI 2.0 layer, and the
 * first word of a serialized FMU state. */
typedef fmi3ValueReference LayerValueReference;
typedef fmi3Int32 LayerInteger;
typedef fmi3Boolean LayerBoolean;
#define FMU_STATE_MAGIC 0x43524633u /* "CRF3" */

#include "instance_data.h"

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

#include "model_hooks.h"

#endif
