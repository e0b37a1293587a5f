/* The FMU state both layers share (fmu_state.c): a byte copy of the instance's data
 * (InstanceData: no pointers), kept in memory from model_alloc, serialized behind a header
 * that names the model (the layer's FMU_STATE_MAGIC, the size, the GUID), and checked field by
 * field whenever it is restored. `function` names the FMI call in the messages; the state
 * pointers are the layer's fmi2FMUstate / fmi3FMUState, the bytes its fmi2Byte / fmi3Byte. */
#ifndef FMU_STATE_H
#define FMU_STATE_H

#include <stddef.h>

#include "instance.h"

/* A copy of the instance's data into *state (allocated when *state is NULL). */
fmi2Status layer_get_state(Instance *inst, const char *function, void **state);
/* The instance's data from `state`, if it is one the FMU can hold; else the instance keeps
 * its previous data and the call returns fmi2Error. */
fmi2Status layer_set_state(Instance *inst, const char *function, const void *state);
fmi2Status layer_free_state(Instance *inst, void **state);
fmi2Status layer_serialized_state_size(Instance *inst, const char *function, size_t *size);
fmi2Status layer_serialize_state(Instance *inst, const char *function, const void *state, void *bytes,
                                 size_t size);
/* A state from bytes serialized by this FMU, checked as layer_set_state checks it. */
fmi2Status layer_deserialize_state(Instance *inst, const char *function, const void *bytes, size_t size,
                                   void **state);

#endif
