/* State of the reference-player FMU: it plays q_ref, dq_ref, ddq_ref and F_contact
 * from a CSV table in its resources/ folder (file named by the parameter `table`).
 *
 * Plain data, no pointers: the FMU state is a byte copy of it. The table itself is
 * read once, in initialization, into Instance.model_memory (not part of the FMU
 * state, as it never changes afterwards); this holds what the lookup needs.
 */
#ifndef MODEL_H
#define MODEL_H

/* Columns played, after the time column: q_ref, dq_ref, ddq_ref (NDOF each), F_contact (3). */
#define PLAYER_COLUMNS (3 * NDOF + 3)
#define PLAYER_NAME_MAX 256

typedef struct {
    int rows;                      /* table rows (samples), >= 1 */
    int periodic;                  /* 1: after the last row the table starts again */
    double t0;                     /* time of the first row, s */
    double dt;                     /* uniform sample spacing, s (0 for one row) */
    char loaded[PLAYER_NAME_MAX];  /* the table file read into model_memory */
} ModelData;

#endif
