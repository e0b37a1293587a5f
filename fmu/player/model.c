/* The reference player: plays one assembly cycle's inputs, the controller's reference
 * q_ref, dq_ref, ddq_ref and the plant's contact force F_contact, from a table.
 *
 * The table is resources/<table>, a CSV file: a header line
 *   time,q_ref[1],..,q_ref[n],dq_ref[1],..,ddq_ref[n],F_contact[1],F_contact[2],F_contact[3]
 * then one row per sample, times uniformly spaced (t_k = t_0 + k dt). At time t the
 * outputs are row k where t is within 1e-6 dt of t_k (so an importer stepping on the
 * table's grid gets the rows exactly), else linear interpolation between the rows
 * around t. Periodic (parameter `periodic`): the table repeats with period rows * dt
 * (a closed cycle: the row after the last is the first); one-shot: before t_0 the
 * first row, after the last row the last row. The outputs depend on time only, so
 * they are ready in initialization mode and after every step, with no inputs.
 */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "resources.h"

/* model_memory: a header of three doubles (rows, t0, dt), then rows x PLAYER_COLUMNS values. */
#define HEADER 3
#define ON_ROW 1e-6

/* The next line of text from *cursor (without its end of line), or NULL at the end. */
static char *next_line(char **cursor)
{
    char *line = *cursor, *end;
    if (!line || !*line) return NULL;
    end = strchr(line, '\n');
    if (end) {
        *end = '\0';
        *cursor = end + 1;
    } else {
        *cursor = line + strlen(line);
    }
    if (end && end > line && end[-1] == '\r') end[-1] = '\0';
    else if (!end && *line && line[strlen(line) - 1] == '\r') line[strlen(line) - 1] = '\0';
    return line;
}

static int blank(const char *s)
{
    while (*s && isspace((unsigned char)*s)) s++;
    return *s == '\0';
}

/* The header the table must have: time, then the outputs' names in value-reference order. */
static int header_matches(const char *line)
{
    char expected[64 * (PLAYER_COLUMNS + 1)];
    size_t n = 0;
    int j;
    n += (size_t)snprintf(expected, sizeof expected, "time");
    for (j = 0; j < PLAYER_COLUMNS; j++)
        n += (size_t)snprintf(expected + n, sizeof expected - n, ",%s", REAL_NAME[VR_q_ref + j]);
    return strcmp(line, expected) == 0;
}

/* Parse the table text into a new model_memory block; 0 (after logging why) if it is bad. */
static int parse_table(Instance *inst, const char *name, char *text)
{
    char *cursor = text, *line, *scan;
    int rows = 0, lineno = 1, k, j;
    double *mem, *data, t0 = 0.0, dt = 0.0;
    line = next_line(&cursor);
    if (!line || !header_matches(line)) {
        log_error(inst, "table %s line 1: the header must be time,%s,...,%s (the %d outputs in order)",
                  name, REAL_NAME[VR_q_ref], REAL_NAME[VR_q_ref + PLAYER_COLUMNS - 1], PLAYER_COLUMNS);
        return 0;
    }
    for (scan = cursor; *scan; scan++)
        if (*scan == '\n') rows++;
    if (*cursor && cursor[strlen(cursor) - 1] != '\n') rows++;
    if (rows == 0) {
        log_error(inst, "table %s has no rows after its header", name);
        return 0;
    }
    mem = (double *)model_alloc(inst, (size_t)(HEADER + (size_t)rows * PLAYER_COLUMNS), sizeof(double));
    if (!mem) {
        log_error(inst, "table %s: out of memory for %d rows", name, rows);
        return 0;
    }
    data = mem + HEADER;
    k = 0;
    while ((line = next_line(&cursor)) != NULL) {
        char *p = line, *end;
        double t;
        lineno++;
        if (blank(line)) continue;
        t = strtod(p, &end);
        if (end == p || !isfinite(t)) goto bad_number;
        p = end;
        for (j = 0; j < PLAYER_COLUMNS; j++) {
            while (*p == ' ' || *p == '\t') p++;
            if (*p != ',') {
                log_error(inst, "table %s line %d: %d values, %d expected (time and %d columns)",
                          name, lineno, j + 1, PLAYER_COLUMNS + 1, PLAYER_COLUMNS);
                goto fail;
            }
            p++;
            data[(size_t)k * PLAYER_COLUMNS + j] = strtod(p, &end);
            if (end == p || !isfinite(data[(size_t)k * PLAYER_COLUMNS + j])) goto bad_number;
            p = end;
        }
        while (*p == ' ' || *p == '\t') p++;
        if (*p) {
            log_error(inst, "table %s line %d: more than %d values", name, lineno, PLAYER_COLUMNS + 1);
            goto fail;
        }
        if (k == 0) t0 = t;
        else if (k == 1) {
            dt = t - t0;
            if (!(dt > 0.0)) {
                log_error(inst, "table %s line %d: time %g does not increase (previous %g)", name, lineno, t, t0);
                goto fail;
            }
        }
        if (k >= 2 && !(fabs(t - (t0 + k * dt)) <= 1e-9 * (1.0 + fabs(t)))) {
            log_error(inst, "table %s line %d: time %.17g is off the uniform grid %g + %d * %g",
                      name, lineno, t, t0, k, dt);
            goto fail;
        }
        k++;
    }
    if (k == 0) {
        log_error(inst, "table %s has no rows after its header", name);
        goto fail;
    }
    mem[0] = (double)k;
    mem[1] = t0;
    mem[2] = dt;
    if (inst->model_memory) model_free(inst, inst->model_memory);
    inst->model_memory = mem;
    inst->d.m.rows = k;
    inst->d.m.t0 = t0;
    inst->d.m.dt = dt;
    strncpy(inst->d.m.loaded, name, PLAYER_NAME_MAX - 1);
    inst->d.m.loaded[PLAYER_NAME_MAX - 1] = '\0';
    log_event(inst, "table %s: %d rows from t = %g s every %g s", name, k, t0, dt);
    return 1;
bad_number:
    log_error(inst, "table %s line %d: a value is not a finite number", name, lineno);
fail:
    model_free(inst, mem);
    return 0;
}

static int load_table(Instance *inst, const char *name)
{
    size_t size;
    int ok;
    char *text = read_resource(inst, "table", name, &size);
    if (!text) return 0;
    ok = parse_table(inst, name, text);
    model_free(inst, text);
    return ok;
}

/* Outputs at time t: the row on t, or the rows around it interpolated. */
static void play(Instance *inst, double t)
{
    const ModelData *m = &inst->d.m;
    const double *data = (const double *)inst->model_memory + HEADER;
    const double *a = data, *b = data;
    double w = 0.0;
    int j;
    if (m->rows > 1) {
        double x = (t - m->t0) / m->dt, near, below;
        if (m->periodic) {
            x = fmod(x, (double)m->rows);
            if (x < 0.0) x += m->rows;
        }
        near = floor(x + 0.5);
        if (fabs(x - near) <= ON_ROW) {
            int k = (int)near;
            if (m->periodic) k %= m->rows;
            else if (k < 0) k = 0;
            else if (k > m->rows - 1) k = m->rows - 1;
            a = b = data + (size_t)k * PLAYER_COLUMNS;
        } else if (!m->periodic && x < 0.0) {
            a = b = data;
        } else if (!m->periodic && x > m->rows - 1) {
            a = b = data + (size_t)(m->rows - 1) * PLAYER_COLUMNS;
        } else {
            int k;
            below = floor(x);
            k = (int)below;
            w = x - below;
            a = data + (size_t)k * PLAYER_COLUMNS;
            b = data + (size_t)((k + 1) % m->rows) * PLAYER_COLUMNS;
        }
    }
    if (w == 0.0)
        for (j = 0; j < PLAYER_COLUMNS; j++) R(VR_q_ref + j) = a[j];
    else
        for (j = 0; j < PLAYER_COLUMNS; j++) R(VR_q_ref + j) = a[j] + w * (b[j] - a[j]);
}

fmi2Status model_initialize(Instance *inst)
{
    const char *name = inst->d.s[VR_table];
    if (!inst->model_memory || strcmp(inst->d.m.loaded, name) != 0) {
        if (!load_table(inst, name)) return fmi2Error;
    }
    inst->d.m.periodic = B(VR_periodic);
    play(inst, inst->d.time);
    return fmi2OK;
}

fmi2Status model_do_step(Instance *inst, double t, double h)
{
    play(inst, t + h);
    return fmi2OK;
}

int model_check_state(Instance *inst)
{
    const ModelData *m = &inst->d.m;
    const double *mem = (const double *)inst->model_memory;
    if (!mem) {
        log_error(inst, "restored FMU state is invalid: this instance has not read its table");
        return 0;
    }
    if (m->rows != (int)mem[0] || m->t0 != mem[1] || m->dt != mem[2] || m->periodic != B(VR_periodic)
        || !memchr(m->loaded, '\0', PLAYER_NAME_MAX) || strcmp(m->loaded, inst->d.s[VR_table]) != 0) {
        log_error(inst, "restored FMU state is invalid: it was saved with another table than %s",
                  inst->d.s[VR_table]);
        return 0;
    }
    return 1;
}
