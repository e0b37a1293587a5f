/* Files of the FMU's resources/ folder, for the models that read one (the player's table,
 * the controller's warm state). */
#ifndef RESOURCES_H
#define RESOURCES_H

#include <stddef.h>

#include "instance.h"

/* The bytes of resources/<name>, NUL-terminated, in memory from inst->cb.allocateMemory
 * (the caller frees them with inst->cb.freeMemory), and their count in *size. NULL after
 * logging why (no resource location, a name outside resources/, a file that cannot be read).
 * `what` names the file in the messages, e.g. "table". */
char *read_resource(Instance *inst, const char *what, const char *name, size_t *size);

#endif
