/* The FMI 2.0 co-simulation layer shared by every model.
 *
 * fmi2_layer.c implements the whole fmi2Functions.h API once: instance
 * lifecycle, the per-function mask of allowed states, value-reference
 * dispatch, logging through the importer's callback and get/set/serialize
 * of the FMU state, on the call bodies it shares with the FMI 3.0 layer
 * (fmu/common/: layer.c, fmu_state.c, model_exchange.c). A model supplies:
 *   - model.h: `typedef struct {...} ModelData;` plain data, no pointers
 *     (the FMU state is a byte copy of InstanceData);
 *   - variables.h / variables.c: generated from cycle_runner/variables.py
 *     (VR_<name> macros, N_REAL..N_STRING, start values and causalities);
 *   - model.c: the hooks declared in fmu/common/model_hooks.h.
 * The layer checks every parameter against the generated bounds and relations
 * before model_initialize, every input at fmi2SetReal / fmi2SetInteger, and a
 * restored FMU state field by field, so the model sees only values in range.
 * There are no globals: everything lives in one Instance.
 */
#ifndef INSTANCE_H
#define INSTANCE_H

#include "fmi2Functions.h"

/* The API's types, for the call bodies in fmu/common/ shared with the FMI 3.0 layer, and the
 * first word of a serialized FMU state. */
typedef fmi2ValueReference LayerValueReference;
typedef fmi2Integer LayerInteger;
typedef fmi2Boolean LayerBoolean;
#define FMU_STATE_MAGIC 0x43524653u /* "CRFS" */

#include "instance_data.h"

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

#include "model_hooks.h"

#endif
