/* What an instance holds in both FMI layers, included by each layer's instance.h before its
 * Instance: the data an FMU state copies (InstanceData) and the model states, as bits, for
 * the per-function masks (fmu/common/layer.h). */
#ifndef INSTANCE_DATA_H
#define INSTANCE_DATA_H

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

/* Model states, as bits, for the per-function masks. */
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

#endif
