/* Serial arm of NDOF revolute joints described by a standard (distal) DH table.
 *
 * Shared by the plant and the controller FMU. Pure functions of an ArmParams
 * value: no global state, no allocation. Units: m, rad, kg, kg m^2, N m.
 *
 * DH convention (standard, distal): the transform from frame i-1 to frame i is
 *   T_i(q_i) = Rz(q_i + offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i),
 * frame 0 is the world/base frame, frame i is fixed to link i. The centre of
 * mass and the inertia tensor of link i are expressed in frame i; the inertia
 * is about the centre of mass, stored as (Ixx, Iyy, Izz, Ixy, Ixz, Iyz).
 *
 * Modified (Craig) DH tables, T_i = Rx(alpha_i) Tx(a_i) Rz(theta_i) Tz(d_i) with joint i
 * turning about z_i, are rewritten once into this standard chain by
 * arm_from_modified_dh (arm_read_variables does it when dh_modified = 1), so every
 * algorithm here sees one convention.
 */
#ifndef ARM_H
#define ARM_H

#ifndef NDOF
/* Inside an FMU's sources the generated variables fix the number of joints, so
 * an importer can rebuild it (e.g. `fmpy compile`) without -DNDOF. */
#include "variables.h"
#endif

typedef struct {
    double a[NDOF];          /* DH link length (m) */
    double alpha[NDOF];      /* DH link twist (rad) */
    double d[NDOF];          /* DH link offset (m) */
    double offset[NDOF];     /* DH joint angle offset (rad) */
    double mass[NDOF];       /* link mass (kg) */
    double com[NDOF][3];     /* centre of mass of link i in frame i (m) */
    double inertia[NDOF][6]; /* Ixx Iyy Izz Ixy Ixz Iyz about the com, frame i (kg m^2) */
    double gravity[3];       /* gravity acceleration in the base frame (m/s^2) */
    /* derived by arm_prepare from alpha: every kinematic pass reads them */
    double cos_alpha[NDOF], sin_alpha[NDOF];
} ArmParams;

/* Derive the fields that follow from the table (cos_alpha, sin_alpha): call it after
 * setting or changing alpha (arm_read_variables and arm_from_modified_dh do). */
void arm_prepare(ArmParams *arm);

/* Rewrite an arm whose a, alpha, d, offset, com and inertia are a modified (Craig) DH
 * description, with Craig's rule for frame 0 (first row a = alpha = 0), into the
 * equivalent standard chain, in place. Standard frame i is Craig's frame i moved by
 * the constant part C_i = Rx(alpha_{i+1}) Tx(a_{i+1}) of the next row (C_n = I):
 * joint i+1 turns about its z axis through its origin, and
 *   F_{i-1}^-1 F_i = Rz(theta_i) Tz(d_i) Tx(a_{i+1}) Rx(alpha_{i+1})     (Tx, Rx commute)
 * is a standard DH row (a_{i+1}, alpha_{i+1}, d_i, offset_i). The com and inertia of
 * link i move to the new frame: c' = Rx(-alpha_{i+1}) c - (a_{i+1}, 0, 0),
 * I' = Rx(alpha_{i+1})^T I Rx(alpha_{i+1}). Frame n, and so the tool, is unchanged. */
void arm_from_modified_dh(ArmParams *arm);

/* A point p given in Craig's frame `link` of an arm rewritten by arm_from_modified_dh,
 * in the standard frame `link`: out = Rx(-alpha'_link) p - (a'_link, 0, 0) with the
 * rewritten row (a', alpha'). */
void arm_point_from_modified_dh(const ArmParams *arm, int link, const double p[3],
                                double out[3]);

/* Homogeneous transforms of every link frame in the base frame:
 * T[i] = T_1 ... T_{i+1}, i = 0..NDOF-1 (row-major 4x4). */
void arm_forward_kinematics(const ArmParams *arm, const double q[NDOF],
                            double T[NDOF][4][4]);

/* Position (base frame) of point p given in frame `link` (1..NDOF). */
void arm_point_position(const ArmParams *arm, const double q[NDOF], int link,
                        const double p[3], double x[3]);

/* Point Jacobian J (3 x NDOF, row-major): x' = J q' for point p fixed in
 * frame `link` (1..NDOF); columns of joints beyond `link` are zero. */
void arm_point_jacobian(const ArmParams *arm, const double q[NDOF], int link,
                        const double p[3], double J[3 * NDOF]);

/* Recursive Newton-Euler inverse dynamics:
 * tau = M(q) ddq + C(q, dq) dq + g_scale * G(q)   (N m). */
void arm_rnea(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
              const double ddq[NDOF], double g_scale, double tau[NDOF]);

/* Forward dynamics by the articulated-body algorithm, O(NDOF):
 *   (M(q) + diag(armature)) ddq = tau - C(q, dq) dq - g_scale G(q) + J_c(q)^T F
 * with J_c the point Jacobian of point p in frame `link` (1..NDOF) and F a force
 * (base frame, N) acting there; F = NULL: no external force (link and p unused).
 * armature = NULL: none (e.g. the rotor inertia of each joint's motor, felt on its
 * own joint only). Same conventions as arm_rnea, one forward-kinematics pass.
 * Returns 0, or -1 if an articulated-inertia pivot is not positive (M + diag(armature)
 * is not positive definite) or not finite. */
int arm_forward_dynamics(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
                         const double tau[NDOF], const double armature[NDOF], double g_scale,
                         int link, const double p[3], const double F[3], double ddq[NDOF]);

/* Joint-space mass matrix M(q) (NDOF x NDOF, row-major, symmetric), by the
 * composite-rigid-body algorithm, O(NDOF^2). */
void arm_mass_matrix(const ArmParams *arm, const double q[NDOF],
                     double M[NDOF * NDOF]);

/* Gravity torque G(q). */
void arm_gravity(const ArmParams *arm, const double q[NDOF], double G[NDOF]);

/* Coriolis and centrifugal torque C(q, dq) dq. */
void arm_coriolis(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
                  double c[NDOF]);

/* Kinetic energy 1/2 dq^T M dq plus gravitational potential energy of the
 * links (J), potential zero at base-frame height 0. */
double arm_kinetic_energy(const ArmParams *arm, const double q[NDOF], const double dq[NDOF]);
double arm_potential_energy(const ArmParams *arm, const double q[NDOF]);

/* Both energies in one forward-kinematics pass, O(NDOF) (arm_kinetic_energy forms M). */
void arm_energies(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
                  double *kinetic, double *potential);

/* In-place Cholesky factorisation A = L L^T of an n x n SPD matrix (row-major,
 * lower triangle overwritten by L). Returns 0 on success, -1 if not SPD. */
int arm_cholesky(double A[NDOF * NDOF], int n);

/* Solve L L^T x = b with the factor from arm_cholesky; b is overwritten by x. */
void arm_cholesky_solve(const double L[NDOF * NDOF], int n, double b[NDOF]);

#endif
