/* State of the trajectory-controller FMU: what every law shares, then one
 * block per law (fmu/controller/laws/).
 *
 * Plain data, no pointers: the FMU state is a byte copy of it. Everything
 * derived from the (fixed) parameters is computed once in model_initialize
 * and kept here so the step loop does no parameter decoding. Every block
 * below the two ints holds doubles only (model_check_state relies on it).
 */
#ifndef MODEL_H
#define MODEL_H

#include "arm.h"
#include "push_observer.h"

#define FUZZY_SETS 5                          /* NL NM ZO PM PL per input */
#define FUZZY_RULES (FUZZY_SETS * FUZZY_SETS) /* the 25 rules of the rule table */

/* Classical SMC (laws/smc.c). */
typedef struct {
    double k, phi, inv_phi;       /* switching gain, boundary layer, 1 / phi */
    double cached_h, lp_keep;     /* step of the last advance, exp(-h / filter_tau) */
    double v[NDOF];               /* switching term of the last evaluation */
    double v_filt[NDOF];          /* low-pass of v (time constant filter_tau): the estimate */
} SmcData;

/* Conventional super-twisting SMC (laws/stsmc.c). */
typedef struct {
    double l1, l2;                /* 1.5 sqrt(omega0), 1.1 omega0 */
    double w[NDOF];               /* super-twisting integral */
    double sgn_sigma[NDOF];       /* sgn(sigma) of the last evaluation */
} StsmcData;

/* FASTSMC, the fuzzy adaptive super-twisting SMC (laws/fastsmc.c). */
typedef struct {
    double beta, inv_eps_phi;     /* surface decay rate, 1 / arctangent width */
    double psi[NDOF], inv_psi[NDOF]; /* eq. 10's diagonal psi (fastsmc_psi) and its inverse */
    double inv_mu_beta0, r0, gamma, eps, L_min, L_max, r_max;
    double scale_sigma, scale_dsigma;
    double centre[FUZZY_SETS];    /* -2a, -a, 0, a, 2a */
    double inv_rho;
    double input_limit;           /* fuzzy inputs clamped to [-limit, limit] */
    double delta, consequent_max; /* adaptation rate, bound of |fuzzy_consequents| */
    double cached_h, lp_keep, decay_step; /* h of the last advance, exp(-h / filter_tau), exp(-beta h) */
    /* states, carried over across every doStep */
    double theta0[NDOF];          /* theta(0), captured at the first doStep */
    double decay;                 /* exp(-beta (t - t_first)) */
    double w[NDOF];               /* super-twisting integral */
    double L[NDOF];               /* adaptive gain */
    double r[NDOF];               /* adaptive rate of L */
    double u_eq[NDOF];            /* low-pass of l2 phi(sigma) */
    double P_prev[NDOF];          /* fuzzy output of the previous step (sigma' estimate) */
    double fuzzy_consequents[NDOF][FUZZY_RULES]; /* row = sigma set, column = sigma' set */
    /* values of the last evaluation, consumed by the state update */
    double sigma[NDOF];
    double phi[NDOF];             /* phi(sigma), the arctangent switching function */
    double P[NDOF];
    double rule_weights[NDOF][FUZZY_RULES]; /* normalised product memberships */
} FastsmcData;

/* MPC baseline (laws/mpc.c). */
typedef struct {
    double kp[NDOF], kd[NDOF];
    double tau_max[NDOF];
} MpcData;

typedef struct {
    int law;                      /* law code, index into LAW_TABLE */
    int started;                  /* set at the first doStep */

    /* ---- the nominal model and the shared gains ---- */
    ArmParams arm;                /* nominal link model */
    double motor_inertia[NDOF];   /* B0, added to the diagonal of M0 */
    double motor_viscous[NDOF];
    double motor_coulomb[NDOF];
    double inv_coulomb_velocity;
    double lambda, psi, inv_psi, filter_tau;

    /* ---- each law's constants and states ---- */
    SmcData smc;
    StsmcData stsmc;
    FastsmcData fastsmc;
    MpcData mpc;

    /* ---- the push observer and its compensation, whatever the law ---- */
    PushObserver push;
} ModelData;

#endif
