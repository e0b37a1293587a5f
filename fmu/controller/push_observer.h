/* The push estimated and compensated inside the cycle (push_observer.c).
 *
 * A torque-residual observer on the controller's nominal rigid model gives the joint
 * disturbance d_hat; damped least squares through J^T turns it into a tool force; a
 * critically damped second-order filter gives F_hat with consistent F_hat', F_hat''; the
 * reference is pre-deflected at once by -K^-1 J^T F_hat with its two derivatives
 * (docs/learning.md#online). The force-sensor variant feeds the plant's F_sensor
 * into the same filter instead of the observer's force.
 */
#ifndef PUSH_OBSERVER_H
#define PUSH_OBSERVER_H

#include "arm.h"

/* push_compensation: what the reference is pre-deflected by. */
enum { PUSH_COMPENSATION_NONE = 0, PUSH_COMPENSATION_OBSERVER = 1, PUSH_COMPENSATION_SENSOR = 2 };

typedef struct {
    int compensation;             /* PUSH_COMPENSATION_* */
    int contact_link;             /* 1..NDOF, the link the push acts on */
    int has_previous;             /* a step was taken since initialisation */
    int has_direction;            /* the push's direction is known (push_direction != 0) */
    /* ---- constants ---- */
    double inv_stiffness[NDOF];   /* K^-1 of the nominal joints (0: rigid, no deflection) */
    double contact_point[3];      /* in the standard DH frame contact_link */
    double bandwidth;             /* observer bandwidth omega_o, rad/s */
    double filter_omega;          /* filter bandwidth omega_f, rad/s */
    double damping;               /* mu^2 / trace(J K^-1 J^T) of the damped least squares */
    double direction[3];          /* unit push direction (has_direction), base frame */
    /* ---- states ---- */
    double d_hat[NDOF];           /* joint disturbance estimate, N m (sense of the motor torque) */
    double F_in[3];               /* force fed to the filter over the current step, N */
    double F_pre[3];              /* the force sensor's reading, low-passed at omega_o */
    double F[3], dF[3];           /* F_hat, F_hat' (filter states) */
    double dq_prev[NDOF];         /* measured q' at the previous evaluation */
    double tau_prev[NDOF];        /* torque commanded over the previous step */
    double h_prev;                /* length of the previous step, s */
    /* ---- values of the last evaluation, consumed by the state update ---- */
    double d_raw[NDOF];           /* residual over the previous step */
    double JT_now[3 * NDOF];      /* J(q_ref) at this evaluation (3 x NDOF, row-major) */
    double F_sensor[3];           /* the force sensor's reading */
    double tau_now[NDOF];
    double dq_now[NDOF];
} PushObserver;

#endif
