/* State of the plant FMU: an elastic-joint serial arm (Spong's model), or the
 * rigid arm when the parameter `rigid` is set.
 *
 * Plain data, no pointers: the FMU state is a byte copy of it. Everything
 * derived from the (fixed) parameters is decoded once in model_initialize and
 * kept here, so the step loop reads only inputs from the variable arrays.
 */
#ifndef MODEL_H
#define MODEL_H

#include <stdint.h>

#include "arm.h"

/* The integrated state x = [q_l, q_l', q_m, q_m'] (rigid: q_m = q_l). */
#define PLANT_NX (4 * NDOF)

enum { TORQUE_ERROR_NONE = 0, TORQUE_ERROR_SINE = 1, TORQUE_ERROR_SIN2_PULSE = 2 };

typedef struct {
    /* ---- constants derived from the parameters (plant_constants): everything
     * before x, which model_check_state compares with a fresh derivation ---- */
    ArmParams arm;                 /* true link model */
    int rigid;                     /* 1: (M + B) q'' = ..., q_m = q_l */
    int substeps;                  /* fewest RK4 substeps per communication step */
    int contact_link;              /* 1..NDOF */
    int torque_error_shape;        /* TORQUE_ERROR_* */
    double stiffness[NDOF];        /* K */
    double spring_damping[NDOF];   /* D_k */
    double motor_inertia[NDOF];    /* B */
    double motor_viscous[NDOF], motor_coulomb[NDOF];
    double link_viscous[NDOF], link_coulomb[NDOF];
    double inv_coulomb_velocity;   /* 1 / v_c of tanh(v / v_c) */
    double tau_max[NDOF];
    double tool_point[3];          /* in the last link frame */
    double contact_point[3];       /* in frame contact_link */
    double contact_stiffness;      /* K_h of the contact impedance (eq. 6), N/m; 0: off */
    double contact_damping;        /* D_h, N s/m */
    double te_amplitude;           /* tau_d = amplitude sat(tau) p(t) */
    double te_period, te_width;
    double noise_std;              /* torque noise per step, N m */
    double sensor_noise;           /* force sensor noise per sample and axis, N */
    double sensor_bias[3];         /* force sensor bias, N */
    double encoder_scale;          /* counts / (2 pi); 0: exact angles */
    double fastest_rate;           /* bound of the linearised arm's fastest rate at q0, 1/s */
    double internal_step;          /* longest internal RK4 step, s */

    /* ---- state ---- */
    double x[PLANT_NX];            /* q_l, q_l', q_m, q_m' */
    double energy;                 /* total energy at x, J (the output) */
    double energy_gravity;         /* its gravitational part, J */
    uint64_t rng;                  /* splitmix64 state of the torque noise */
    int noise_seed;                /* the seed rng was last started from */
    int has_spare;                 /* Box-Muller makes normals in pairs */
    double spare;
    uint64_t sensor_rng;           /* splitmix64 state of the force sensor's noise */
    int sensor_has_spare;
    double sensor_spare;
    /* Internal steps of the last communication step size, recomputed only when h
     * changes: step_n steps of step_hs = step_h / step_n (step_h = 0: none yet). */
    double step_h, step_hs;
    int step_n;
} ModelData;

#endif
