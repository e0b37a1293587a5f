/* The FMU state of both layers (fmu_state.h): get, set, free, serialize, deserialize. */
#include <stdio.h>
#include <string.h>

#include "instance.h"
#include "fmu_state.h"
#include "layer.h"
#include "layer_checks.h"

/* Serialized FMU state: a header that identifies the model, then the data. */
typedef struct {
    unsigned int magic;
    unsigned int size;
    char guid[40];
} StateHeader;

/* Is the instance data just restored into inst->d consistent? Checks it field by field:
 * a known model state, a finite time, terminated strings, inputs within their bounds,
 * parameters within theirs (finite before initialization ends), outputs finite (except in
 * the error state, which may hold the failed values), booleans 0 or 1; past
 * initialization also the relations and the model's own data (model_check_state).
 * Logs every problem found, prefixed by `function`. */
static int state_is_valid(Instance *inst, const char *function)
{
    const InstanceData *d = &inst->d;
    char prefix[64];
    snprintf(prefix, sizeof prefix, "%s: ", function);
    if (d->state != STATE_INSTANTIATED && d->state != STATE_INITIALIZATION && d->state != STATE_STEP_COMPLETE
        && d->state != STATE_TERMINATED && d->state != STATE_ERROR
        && !(N_STATES > 0 && inst->model_exchange && (d->state & ME_RUNNING))) {
        log_error(inst, "%smodel state %d is not one an FMU state can hold", prefix, d->state);
        return 0;
    }
    return layer_data_valid(inst, prefix,
                            d->state & (STATE_STEP_COMPLETE | STATE_TERMINATED | STATE_ERROR | ME_RUNNING));
}

fmi2Status layer_get_state(Instance *inst, const char *function, void **state)
{
    InstanceData *copy;
    if (!layer_allowed(inst, function, MASK_FMUState)) return fmi2Error;
    if (!state) {
        log_error(inst, "%s: null state pointer", function);
        return fmi2Error;
    }
    copy = (InstanceData *)*state;
    if (!copy) {
        copy = (InstanceData *)model_alloc(inst, 1, sizeof(InstanceData));
        if (!copy) {
            log_error(inst, "%s: out of memory", function);
            return fmi2Error;
        }
    }
    memcpy(copy, &inst->d, sizeof(InstanceData));
    *state = copy;
    return fmi2OK;
}

fmi2Status layer_set_state(Instance *inst, const char *function, const void *state)
{
    InstanceData previous;
    if (!layer_allowed(inst, function, MASK_FMUState)) return fmi2Error;
    if (!state) {
        log_error(inst, "%s: null state", function);
        return fmi2Error;
    }
    memcpy(&previous, &inst->d, sizeof previous);
    memcpy(&inst->d, state, sizeof(InstanceData));
    if (!state_is_valid(inst, function)) {
        memcpy(&inst->d, &previous, sizeof previous);
        log_error(inst, "%s: the state is refused; the instance keeps its previous state", function);
        return fmi2Error;
    }
    inst->stale = 1;
    return fmi2OK;
}

fmi2Status layer_free_state(Instance *inst, void **state)
{
    if (!inst) return fmi2Error;
    if (state && *state) {
        model_free(inst, *state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status layer_serialized_state_size(Instance *inst, const char *function, size_t *size)
{
    if (!layer_allowed(inst, function, MASK_FMUState)) return fmi2Error;
    *size = sizeof(StateHeader) + sizeof(InstanceData);
    return fmi2OK;
}

fmi2Status layer_serialize_state(Instance *inst, const char *function, const void *state, void *bytes,
                                 size_t size)
{
    StateHeader header;
    if (!layer_allowed(inst, function, MASK_FMUState)) return fmi2Error;
    if (!state || size < sizeof header + sizeof(InstanceData)) {
        log_error(inst, "%s: null state or buffer of %lu bytes, %lu needed", function,
                  (unsigned long)size, (unsigned long)(sizeof header + sizeof(InstanceData)));
        return fmi2Error;
    }
    memset(&header, 0, sizeof header);
    header.magic = FMU_STATE_MAGIC;
    header.size = (unsigned int)sizeof(InstanceData);
    strncpy(header.guid, MODEL_GUID, sizeof header.guid - 1);
    memcpy(bytes, &header, sizeof header);
    memcpy((char *)bytes + sizeof header, state, sizeof(InstanceData));
    return fmi2OK;
}

fmi2Status layer_deserialize_state(Instance *inst, const char *function, const void *bytes, size_t size,
                                   void **state)
{
    StateHeader header;
    InstanceData *copy, current;
    const char *data;
    int valid;
    if (!layer_allowed(inst, function, MASK_FMUState)) return fmi2Error;
    if (!bytes || !state || size != sizeof header + sizeof(InstanceData)) {
        log_error(inst, "%s: expected %lu bytes, got %lu", function,
                  (unsigned long)(sizeof header + sizeof(InstanceData)), (unsigned long)size);
        return fmi2Error;
    }
    memcpy(&header, bytes, sizeof header);
    header.guid[sizeof header.guid - 1] = '\0';
    if (header.magic != FMU_STATE_MAGIC || header.size != sizeof(InstanceData) ||
        strncmp(header.guid, MODEL_GUID, sizeof header.guid - 1) != 0) {
        log_error(inst, "%s: the bytes are not a state of this FMU", function);
        return fmi2Error;
    }
    data = (const char *)bytes + sizeof header;
    /* Validate the data in place of the instance's own, then put those back. */
    memcpy(&current, &inst->d, sizeof current);
    memcpy(&inst->d, data, sizeof(InstanceData));
    valid = state_is_valid(inst, function);
    memcpy(&inst->d, &current, sizeof current);
    if (!valid) {
        log_error(inst, "%s: the state is refused", function);
        return fmi2Error;
    }
    copy = (InstanceData *)*state;
    if (!copy) copy = (InstanceData *)model_alloc(inst, 1, sizeof(InstanceData));
    if (!copy) {
        log_error(inst, "%s: out of memory", function);
        return fmi2Error;
    }
    memcpy(copy, data, sizeof(InstanceData));
    *state = copy;
    return fmi2OK;
}
