/* Task-space impedance MPC, the paper's eqs. 35-36 (docs/control-laws.md#tsmpc), beside
 * the joint-space MPC baseline (mpc.c).
 *
 * The sliding vector's rate is the impedance error of eq. 6 at the tool point (the
 * origin of the last frame), inertia normalised, the contact force not measured
 * (F_e = 0 in the prediction):
 *
 *   sigma' = eps'' + d eps' + k eps,   eps = x_r - x,  x = p(q),  x_r = p(q_d)
 *
 * and v, the joint acceleration, minimises sum_{j=0}^{d} |sigma'_{k+j}|^2 over the horizon
 * (eq. 35). Unconstrained, its first move puts the task-space acceleration at
 *
 *   x'' = J v + J' q' = x_r'' + kx eps + dx eps'
 *
 * with (kx, dx) computed in Python from (k, d, horizon) at the step
 * (cycle_runner/mpc.py: impedance_mpc_gains) and passed as tsmpc_kx, tsmpc_dx (the task
 * axes use joint 1's entry). With J 3 x n, v = J+ (x_r'' + kx eps + dx eps' - J' q')
 * + (I - J+ J) w in the limit rho -> 0, w = q_d'' - kx e - dx e' the joint reference's
 * acceleration; for rho > 0 (tsmpc_rho, m^2) v minimises |J v + J' q' - x''|^2 + rho |v - w|^2:
 *   v = w + J^T (J J^T + rho I)^-1 (x_r'' + kx eps + dx eps' - J' q' - J w),
 * the joint reference as the regulariser of eq. 35's least squares. It takes the null space
 * (the 4-DOF arm's tool pitch) and the badly conditioned directions near a singularity,
 * where the tool error cannot tell the elbow's branches apart (a planar arm's J has a zero
 * row; the 2-link reference passes through the stretched arm). J' q' is a central difference of J along q' (5 us of
 * motion). Then tau = M0 v + C0 q' + G0 + F0 (the computed-torque frame).
 *
 * No states, no disturbance estimate (the learners use the torque residual). Step bound:
 * the task error is then the double integrator of pd.c with (kx, dx) <= (k, d): h <= 0.8
 * min(2 / d, 2 d / k), the same number as cycle_runner.laws. sigma = psi theta is logged.
 */
#include <math.h>

#include "arm.h"
#include "law.h"

#define TSMPC_DT 5e-6         /* s: the central difference of J along q' */

static const double TOOL_ORIGIN[3] = {0.0, 0.0, 0.0};

static void tsmpc_derive(Instance *inst)
{
    (void)inst; /* no states; the gains are read from the parameters */
}

/* J'(q, q') q' by a central difference of J along q'. */
static void jacobian_rate(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
                          double out[3])
{
    double qa[NDOF], qb[NDOF], Ja[3 * NDOF], Jb[3 * NDOF];
    for (int i = 0; i < NDOF; ++i) {
        qa[i] = q[i] + TSMPC_DT * dq[i];
        qb[i] = q[i] - TSMPC_DT * dq[i];
    }
    arm_point_jacobian(arm, qa, NDOF, TOOL_ORIGIN, Ja);
    arm_point_jacobian(arm, qb, NDOF, TOOL_ORIGIN, Jb);
    for (int r = 0; r < 3; ++r) {
        double sum = 0.0;
        for (int j = 0; j < NDOF; ++j)
            sum += (Ja[NDOF * r + j] - Jb[NDOF * r + j]) * dq[j];
        out[r] = sum / (2.0 * TSMPC_DT);
    }
}

/* y = (J J^T + rho I)^-1 b by a 3 x 3 Cholesky factorisation (SPD for rho > 0). */
static void damped_solve(const double J[3 * NDOF], double rho, const double b[3], double y[3])
{
    double A[3][3], L[3][3] = {{0.0}};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            double sum = (r == c) ? rho : 0.0;
            for (int j = 0; j < NDOF; ++j)
                sum += J[NDOF * r + j] * J[NDOF * c + j];
            A[r][c] = sum;
        }
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c <= r; ++c) {
            double sum = A[r][c];
            for (int k = 0; k < c; ++k)
                sum -= L[r][k] * L[c][k];
            L[r][c] = (r == c) ? sqrt(sum) : sum / L[c][c];
        }
    double z[3];
    for (int r = 0; r < 3; ++r) {
        double sum = b[r];
        for (int k = 0; k < r; ++k)
            sum -= L[r][k] * z[k];
        z[r] = sum / L[r][r];
    }
    for (int r = 2; r >= 0; --r) {
        double sum = z[r];
        for (int k = r + 1; k < 3; ++k)
            sum -= L[k][r] * y[k];
        y[r] = sum / L[r][r];
    }
}

static void tsmpc_command(Instance *inst, const Signals *s, int capture, Command *out)
{
    const ModelData *m = &inst->d.m;
    const double kx = R(VR_tsmpc_kx), dx = R(VR_tsmpc_dx);
    double q_r[NDOF], dq_r[NDOF], J[3 * NDOF], J_r[3 * NDOF];
    double x[3], x_r[3], rate[3], rate_r[3], u[3], y[3], w[NDOF], Jw[3], acc[NDOF];
    (void)capture;
    for (int i = 0; i < NDOF; ++i) {
        q_r[i] = s->q[i] - s->e[i];
        dq_r[i] = s->dq[i] - s->de[i];
        out->sigma[i] = m->psi * s->theta[i];
    }
    arm_point_position(&m->arm, s->q, NDOF, TOOL_ORIGIN, x);
    arm_point_position(&m->arm, q_r, NDOF, TOOL_ORIGIN, x_r);
    arm_point_jacobian(&m->arm, s->q, NDOF, TOOL_ORIGIN, J);
    arm_point_jacobian(&m->arm, q_r, NDOF, TOOL_ORIGIN, J_r);
    jacobian_rate(&m->arm, s->q, s->dq, rate);
    jacobian_rate(&m->arm, q_r, dq_r, rate_r);
    for (int r = 0; r < 3; ++r) {
        double v = 0.0, a = 0.0, dd = 0.0;
        for (int j = 0; j < NDOF; ++j) {
            v += J[NDOF * r + j] * s->dq[j];
            dd += J_r[NDOF * r + j] * dq_r[j];
            a += J_r[NDOF * r + j] * s->ddq_ref[j];
        }
        /* x_r'' + kx eps + dx eps' - J' q' */
        u[r] = a + rate_r[r] + kx * (x_r[r] - x[r]) + dx * (dd - v) - rate[r];
    }
    for (int i = 0; i < NDOF; ++i)
        w[i] = s->ddq_ref[i] - R(VR_tsmpc_kx + i) * s->e[i] - R(VR_tsmpc_dx + i) * s->de[i];
    for (int r = 0; r < 3; ++r) {
        double sum = 0.0;
        for (int j = 0; j < NDOF; ++j)
            sum += J[NDOF * r + j] * w[j];
        Jw[r] = u[r] - sum; /* v = w + J+ (u - J w): J+ u plus w's null-space part */
    }
    damped_solve(J, R(VR_tsmpc_rho), Jw, y);
    for (int i = 0; i < NDOF; ++i) {
        double sum = 0.0;
        for (int r = 0; r < 3; ++r)
            sum += J[NDOF * r + i] * y[r];
        acc[i] = w[i] + sum;
    }
    computed_torque(m, s, acc, NULL, out);
}

/* h <= 0.8 min(2 / d, 2 d / k) (header comment); the same number as cycle_runner.laws. */
static double tsmpc_max_step(const Instance *inst)
{
    const double k = R(VR_tsmpc_k), d = R(VR_tsmpc_d);
    return 0.8 * fmin(2.0 / d, 2.0 * d / k);
}

const LawOps law_tsmpc = {
    .name = "tsmpc",
    .derive = tsmpc_derive,
    .command = tsmpc_command,
    .advance = NULL,
    .max_step = tsmpc_max_step,
    .condition = "h <= 0.8 min(2 / tsmpc_d, 2 tsmpc_d / tsmpc_k)",
};
