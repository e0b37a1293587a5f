/* State of the trajectory-controller FMU (SMC, STSMC, FASTSMC, MPC baseline).
 *
 * Plain data, no pointers: the FMU state is a byte copy of it. Everything
 * derived from the (fixed) parameters is computed once in model_initialize
 * and kept here so the step loop does no parameter decoding.
 */
#ifndef MODEL_H
#define MODEL_H

#include "arm.h"

#define FUZZY_SETS 5                          /* NL NM ZO PM PL per input */
#define FUZZY_RULES (FUZZY_SETS * FUZZY_SETS) /* 25 rules of Table 1 */

enum { LAW_SMC = 1, LAW_STSMC = 2, LAW_FASTSMC = 3, LAW_MPC = 4 };

typedef struct {
    /* ---- constants derived from the parameters (model_initialize) ---- */
    ArmParams arm;                /* nominal link model */
    int law;
    double motor_inertia[NDOF];   /* B0, added to the diagonal of M0 */
    double motor_viscous[NDOF];
    double motor_coulomb[NDOF];
    double inv_coulomb_velocity;
    double lambda, psi, inv_psi, beta;
    double inv_eps_phi;           /* 1 / eps_phi */
    double smc_k, inv_smc_phi;
    double st_l1, st_l2;          /* STSMC: 1.5 sqrt(omega0), 1.1 omega0 */
    double inv_mu_beta0, r0, gamma, eps, L_min, L_max, r_max;
    double filter_tau;
    double fz_scale_sigma, fz_scale_dsigma;
    double fz_centre[FUZZY_SETS]; /* -2a, -a, 0, a, 2a */
    double fz_inv_rho;
    double fz_input_limit;        /* inputs clamped to [-limit, limit] */
    double fz_delta, fz_psi_max;
    double mpc_kp[NDOF], mpc_kd[NDOF];
    double tau_max[NDOF];

    /* Step-size dependent factors, recomputed only when h changes. */
    double cached_h;
    double lp_keep;               /* exp(-h / filter_tau) */
    double decay_step;            /* exp(-beta h) */

    /* ---- controller states, carried over across every doStep ---- */
    int started;                  /* set at the first doStep */
    double theta0[NDOF];          /* theta(0) of the FASTSMC surface, captured at the first doStep */
    double decay;                 /* exp(-beta (t - t_first)) */
    double w[NDOF];               /* super-twisting integral (STSMC, FASTSMC) */
    double L[NDOF];               /* adaptive gain (FASTSMC) */
    double r[NDOF];               /* adaptive rate of L (FASTSMC) */
    double u_eq[NDOF];            /* low-pass of l2 phi(sigma) (FASTSMC) */
    double v_filt[NDOF];          /* low-pass of the SMC switching term */
    double P_prev[NDOF];          /* fuzzy output of the previous step (sigma' estimate) */
    double Psi[NDOF][FUZZY_RULES];/* fuzzy consequents, row = sigma set, column = sigma' set */

    /* ---- values of the last evaluation, consumed by the state update ---- */
    double sigma[NDOF];
    double phi[NDOF];             /* phi(sigma) (FASTSMC) or sgn(sigma) (STSMC) */
    double v[NDOF];               /* SMC switching term */
    double P[NDOF];
    double Gamma[NDOF][FUZZY_RULES];
} ModelData;

#endif
