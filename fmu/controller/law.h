/* The interface every control law of the controller FMU implements.
 *
 * A law is one file under laws/ defining `const LawOps law_<name>`; the table
 * LAW_TABLE (generated from cycle_runner/laws.py into variables.c, with the
 * enum LAW_<NAME> of law codes in variables.h) points to it by law code.
 * model.c does what all laws share: reads the inputs, evaluates the nominal
 * model at q, calls the active law, writes the outputs, refuses a step larger
 * than the law's max_step. computed_torque() is the computed-torque map most
 * laws end in.
 */
#ifndef LAW_H
#define LAW_H

#include "instance.h"

/* What a law sees at one evaluation: measurements, errors, the nominal model at q. */
typedef struct {
    double q[NDOF], dq[NDOF];     /* measured (motor side) */
    double e[NDOF], de[NDOF];     /* e = q - q_d, e' */
    double theta[NDOF];           /* e' + lambda e (eq. 11) */
    double ddq_ref[NDOF];         /* q_d'' */
    double M0[NDOF * NDOF];       /* nominal link mass matrix + motor inertias on the diagonal */
    double cg[NDOF];              /* C0(q, q') q' + G0(q) */
} Signals;

/* What a law computes at one evaluation (model.c zeroes it before the call). */
typedef struct {
    double tau[NDOF];             /* commanded torque */
    double disturbance[NDOF];     /* disturbance estimate in joint torque (laws that estimate one) */
    double sigma[NDOF];           /* sliding variable (logged) */
    double adaptive_gain[NDOF];   /* adaptive gain L (FASTSMC) */
    double fuzzy[NDOF];           /* fuzzy compensation P (FASTSMC) */
} Command;

typedef struct LawOps {
    const char *name;
    /* Derive its constants from the parameters and set its initial states (inst->d.m). */
    void (*derive)(Instance *inst);
    /* The command at the current inputs and states. `capture`: this evaluation is the
     * first doStep's (a law may capture initial values then). Keeps in inst->d.m what
     * advance needs. */
    void (*command)(Instance *inst, const Signals *s, int capture, Command *out);
    /* Advance the law's states over [t, t + h] with the command held; NULL: no states. */
    void (*advance)(ModelData *m, double h);
    /* Largest h the law's update carries at its gains; INFINITY where it imposes none.
     * `condition` is the rule, for the log. */
    double (*max_step)(const Instance *inst);
    const char *condition;
} LawOps;

/* A step passes while h <= max_step * (1 + STEP_ROUNDING): a master's t_{k+1} - t_k
 * differs from its nominal step by round-off (cycle_runner/laws.py has the same). */
#define STEP_ROUNDING 1e-9

/* tau = M0 acc + C0 q' + G0 + F0 and disturbance = -M0 dacc, the computed-torque map:
 * acc is the commanded joint acceleration, dacc the disturbance estimate at
 * acceleration level (NULL: none). */
void computed_torque(const ModelData *m, const Signals *s, const double acc[NDOF],
                     const double dacc[NDOF], Command *out);

/* F0(q'), the nominal motor friction of joint i. */
double nominal_friction(const ModelData *m, int i, double dq);

static inline double clamp(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* ---- the push observer and its compensation (push_observer.c) ---- */

/* Its constants from the parameters, its states zeroed (after the nominal arm is read). */
void push_observer_derive(Instance *inst);
/* The reference the law tracks: q_ref and its derivatives pre-deflected by -K^-1 J^T F_hat
 * (unchanged with push_compensation = 0); keeps J(q_ref) for the state update. */
void push_observer_reference(Instance *inst, const double q_ref[NDOF], const double dq_ref[NDOF],
                             const double ddq_ref[NDOF], double q_d[NDOF], double dq_d[NDOF],
                             double ddq_d[NDOF]);
/* Reads the measurements of this evaluation and the torque the law commands. */
void push_observer_measure(Instance *inst, const Signals *s, const double tau[NDOF]);
/* Advances the observer and the force filter over [t, t + h]. */
void push_observer_advance(ModelData *m, double h);
/* 1 if a restored state's observer block is consistent with the parameters, else logs, 0. */
int push_observer_check_state(Instance *inst);

/* Checks a restored FMU state (called by the FMI layer after fmi2SetFMUstate /
 * fmi2DeSerializeFMUstate): 1 if consistent, else log_error and 0. */
int model_check_state(Instance *inst);

#endif
