/* The plant: elastic-joint serial arm (Spong 1987) with contact force, torque
 * error, friction and saturation, integrated with fixed-step RK4.
 *
 * Elastic (rigid = false), with x = [q_l, q_l', q_m, q_m']:
 *   M(q_l) q_l'' + C q_l' + G + F_l(q_l') = K (q_m - q_l) + D_k (q_m' - q_l') + J_c^T F_e
 *   B q_m'' + F_m(q_m') + K (q_m - q_l) + D_k (q_m' - q_l') = sat(tau) + tau_d
 * Rigid (rigid = true), q_m = q_l = q:
 *   (M + B) q'' + C q' + G + F_l(q') + F_m(q') = sat(tau) + tau_d + J_c^T F_e
 * Friction F(v) = viscous v + coulomb tanh(v / coulomb_velocity).
 * The inputs tau and F_contact, and tau_d, are held over a communication step.
 * The force sensor's output F_sensor is the F_contact held over the last step plus a bias
 * and white noise (its own seeded generator), as a sensor at the contact point reads it.
 * The link accelerations are the articulated-body algorithm's (O(NDOF) per evaluation).
 *
 * A communication step of any length h is split into n = max(substeps,
 * ceil(h / internal_step)) RK4 steps, internal_step = min(max_internal_step,
 * STEP_RATE / fastest_rate): fastest_rate bounds the spectral radius of the arm's
 * linearised motion at q0 (fastest_rate_bound), so the internal step stays well
 * inside RK4's stability region (2.8 / rate) for the springs and dampers of any arm
 * the bounds allow. A step whose energy rises beyond the work its inputs did, or whose
 * state is not finite, is refused with fmi2Error: the integration diverged.
 *
 * Model Exchange (the same binary): the states are x, the derivatives dx = f(x, u, F_e)
 * with the present inputs and tau_d(t) (no torque noise, which is drawn per step), for
 * the importer's own solver.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "arm_variables.h"
#include "instance.h"

#define PI 3.14159265358979323846264338327950
#define TWO_PI (2.0 * PI)

/* internal step * fastest_rate <= STEP_RATE: RK4 damps a mode at 1 rad per step by 0.6 %
 * per step and is stable to 2.8, which leaves room for the mode to speed up as the arm
 * moves away from q0 (the paper arm's from 1.9e3 to 2.1e3 rad/s over its workspace). */
#define STEP_RATE 1.0
/* A communication step needing more internal steps than this is refused (it would run
 * for seconds): the importer should take shorter steps. */
#define MAX_INTERNAL_STEPS 1000000
/* Over a step the energy may rise by the work of the inputs only (damping and friction
 * dissipate); a rise beyond it by more than this fraction of the energy in play is a
 * diverging integration. RK4's own error is ~1e-10 of it at the default step. */
#define RUNAWAY_TOLERANCE 1e-2

/* ---- torque disturbance ---- */

/* splitmix64 (Steele, Lea, Flood 2014): a tiny, well-mixed 64-bit generator. */
static uint64_t splitmix64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* Standard normal by Box-Muller: r = sqrt(-2 ln u1), (r cos 2 pi u2, r sin 2 pi u2),
 * from generator state *s (the second of each pair kept in *spare). */
static double normal_from(uint64_t *s, int *has_spare, double *spare)
{
    double u1, u2, r;
    if (*has_spare) {
        *has_spare = 0;
        return *spare;
    }
    u1 = ((double)(splitmix64(s) >> 11) + 1.0) * 0x1.0p-53; /* (0, 1] */
    u2 = (double)(splitmix64(s) >> 11) * 0x1.0p-53;         /* [0, 1) */
    r = sqrt(-2.0 * log(u1));
    *spare = r * sin(TWO_PI * u2);
    *has_spare = 1;
    return r * cos(TWO_PI * u2);
}

static double normal(ModelData *m)
{
    return normal_from(&m->rng, &m->has_spare, &m->spare);
}

/* The force sensor's generator starts from the seed mixed with a constant, so its stream
 * is not the torque noise's. */
#define SENSOR_SEED_MIX 0xD1B54A32D192ED03ULL

static void seed_noise(ModelData *m, int seed)
{
    m->noise_seed = seed;
    m->rng = (uint64_t)(int64_t)seed; /* a pending spare normal is kept, as before */
    m->sensor_rng = (uint64_t)(int64_t)seed ^ SENSOR_SEED_MIX;
    m->sensor_has_spare = 0;
}

/* The force sensor's reading F_sensor = F + bias + noise (base frame); `draw_noise` is 0
 * at initialization. */
static void force_sensor(Instance *inst, const double F[3], int draw_noise)
{
    ModelData *m = &inst->d.m;
    int k;
    for (k = 0; k < 3; k++) {
        double f = F[k] + m->sensor_bias[k];
        if (draw_noise && m->sensor_noise > 0.0)
            f += m->sensor_noise * normal_from(&m->sensor_rng, &m->sensor_has_spare, &m->sensor_spare);
        R(VR_F_sensor + k) = f;
    }
}

/* p(t): 1 sin(2 pi t / T); 2 sin^2(pi (t mod T) / w) while (t mod T) < w, else 0. */
static double torque_error_profile(const ModelData *m, double t)
{
    double phase;
    switch (m->torque_error_shape) {
    case TORQUE_ERROR_SINE:
        return sin(TWO_PI * t / m->te_period);
    case TORQUE_ERROR_SIN2_PULSE:
        phase = fmod(t, m->te_period);
        if (phase < 0.0)
            phase += m->te_period;
        if (phase >= m->te_width)
            return 0.0;
        phase = sin(PI * phase / m->te_width);
        return phase * phase;
    default:
        return 0.0;
    }
}

/* sat(tau) = clamp(tau, -tau_max, tau_max). */
static double saturate(double tau, double tau_max)
{
    return tau > tau_max ? tau_max : (tau < -tau_max ? -tau_max : tau);
}

/* ---- dynamics ---- */

/* F(v) = viscous v + coulomb tanh(v / v_c); no tanh for a joint without Coulomb friction
 * (most link sides), which the dynamics evaluate 16 times a step. */
static double friction(double viscous, double coulomb, double inv_vc, double v)
{
    return coulomb != 0.0 ? viscous * v + coulomb * tanh(v * inv_vc) : viscous * v;
}

/* Joint torque of the contact force, J_c(q_l)^T F_e; zero when F_e = 0. */
static void contact_torque(const ModelData *m, const double q[NDOF], const double F[3],
                           double tau_c[NDOF])
{
    double J[3 * NDOF];
    int i;
    if (F[0] == 0.0 && F[1] == 0.0 && F[2] == 0.0) {
        for (i = 0; i < NDOF; i++)
            tau_c[i] = 0.0;
        return;
    }
    arm_point_jacobian(&m->arm, q, m->contact_link, m->contact_point, J);
    for (i = 0; i < NDOF; i++)
        tau_c[i] = J[i] * F[0] + J[NDOF + i] * F[1] + J[2 * NDOF + i] * F[2];
}

/* The contact impedance of eq. 6 (docs/model.md#contact-impedance), read as the human's
 * hand: a spring K_h and damper D_h between the hand and the contact point, the hand aimed
 * F_contact / K_h beyond where the point would be without the push. The push then falls
 * as the arm yields: F_e = F_contact - K_h dX - D_h dX', dX = J_c(q_l) dq the contact
 * point's displacement by the joint springs' push-induced deflection
 * dq = q_l - q_m + K^-1 G(q_l) (the gravity part, which the reference pre-deflects for,
 * left out), dX' = J_c (q_l' - q_m'). Evaluated at the start of the step and held over it,
 * like F_contact; only while F_contact != 0 (the hand touches) and on elastic joints. */
static void contact_impedance(const ModelData *m, const double x[PLANT_NX], double F[3])
{
    double J[3 * NDOF], G[NDOF], dq[NDOF], rate[NDOF];
    int i, r;
    if (m->rigid || (m->contact_stiffness == 0.0 && m->contact_damping == 0.0)
        || (F[0] == 0.0 && F[1] == 0.0 && F[2] == 0.0))
        return;
    arm_gravity(&m->arm, x, G);
    arm_point_jacobian(&m->arm, x, m->contact_link, m->contact_point, J);
    for (i = 0; i < NDOF; i++) {
        dq[i] = x[i] - x[2 * NDOF + i] + G[i] / m->stiffness[i];
        rate[i] = x[NDOF + i] - x[3 * NDOF + i];
    }
    for (r = 0; r < 3; r++) {
        double d = 0.0, v = 0.0;
        for (i = 0; i < NDOF; i++) {
            d += J[NDOF * r + i] * dq[i];
            v += J[NDOF * r + i] * rate[i];
        }
        F[r] -= m->contact_stiffness * d + m->contact_damping * v;
    }
}

/* dx = f(x, u, F_e), u = sat(tau) + tau_d. The link accelerations come from the
 * articulated-body algorithm (arm_forward_dynamics, O(NDOF)): elastic, the link chain
 * driven by the spring torque; rigid, the same chain with the motor inertia B as each
 * joint's armature, which is (M + B) q'' = ... Returns -1 if the (link or, when rigid,
 * link + motor) mass matrix is not positive definite at x. */
static int derivative(const ModelData *m, const double x[PLANT_NX], const double u[NDOF],
                      const double F[3], double dx[PLANT_NX])
{
    const double *ql = x, *dql = x + NDOF, *qm = x + 2 * NDOF, *dqm = x + 3 * NDOF;
    const double *force = F[0] != 0.0 || F[1] != 0.0 || F[2] != 0.0 ? F : NULL;
    double tau[NDOF];
    int i;

    if (m->rigid) {
        /* (M + B) q'' = u + J^T F - C q' - G - F_l - F_m */
        for (i = 0; i < NDOF; i++)
            tau[i] = u[i]
                - friction(m->link_viscous[i], m->link_coulomb[i], m->inv_coulomb_velocity, dql[i])
                - friction(m->motor_viscous[i], m->motor_coulomb[i], m->inv_coulomb_velocity, dql[i]);
        if (arm_forward_dynamics(&m->arm, ql, dql, tau, m->motor_inertia, 1.0, m->contact_link,
                                 m->contact_point, force, dx + NDOF) != 0)
            return -1;
        for (i = 0; i < NDOF; i++) {
            dx[i] = dql[i];
            dx[2 * NDOF + i] = dql[i];
            dx[3 * NDOF + i] = dx[NDOF + i];
        }
        return 0;
    }

    /* M q_l'' = tau_s - F_l + J^T F - C q_l' - G, with the torque through the joint
     * tau_s = K (q_m - q_l) + D_k (q_m' - q_l') */
    for (i = 0; i < NDOF; i++) {
        const double tau_s = m->stiffness[i] * (qm[i] - ql[i])
            + m->spring_damping[i] * (dqm[i] - dql[i]);
        tau[i] = tau_s
            - friction(m->link_viscous[i], m->link_coulomb[i], m->inv_coulomb_velocity, dql[i]);
        dx[i] = dql[i];
        dx[2 * NDOF + i] = dqm[i];
        dx[3 * NDOF + i] = (u[i] - tau_s
            - friction(m->motor_viscous[i], m->motor_coulomb[i], m->inv_coulomb_velocity, dqm[i]))
            / m->motor_inertia[i];
    }
    return arm_forward_dynamics(&m->arm, ql, dql, tau, NULL, 1.0, m->contact_link, m->contact_point,
                                force, dx + NDOF) != 0 ? -1 : 0;
}

/* One classical RK4 step of size h: x <- x + h/6 (k1 + 2 k2 + 2 k3 + k4). */
static int rk4_step(const ModelData *m, double x[PLANT_NX], const double u[NDOF],
                    const double F[3], double h)
{
    double k[4][PLANT_NX], y[PLANT_NX];
    const double c[3] = {0.5, 0.5, 1.0};
    int s, j;
    if (derivative(m, x, u, F, k[0]) != 0)
        return -1;
    for (s = 0; s < 3; s++) {
        for (j = 0; j < PLANT_NX; j++)
            y[j] = x[j] + c[s] * h * k[s][j];
        if (derivative(m, y, u, F, k[s + 1]) != 0)
            return -1;
    }
    for (j = 0; j < PLANT_NX; j++)
        x[j] += h / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
    return 0;
}

/* ---- outputs ---- */

/* E = 1/2 q_l'^T M q_l' + 1/2 B q_m'^2 + V_g(q_l) + 1/2 K (q_m - q_l)^2; *gravity = V_g. */
static double total_energy(const ModelData *m, const double x[PLANT_NX], double *gravity)
{
    const double *ql = x, *dql = x + NDOF, *qm = x + 2 * NDOF, *dqm = x + 3 * NDOF;
    double e, vg;
    int i;
    arm_energies(&m->arm, ql, dql, &e, &vg);
    e += vg;
    *gravity = vg;
    for (i = 0; i < NDOF; i++) {
        e += 0.5 * m->motor_inertia[i] * dqm[i] * dqm[i];
        if (!m->rigid)
            e += 0.5 * m->stiffness[i] * (qm[i] - ql[i]) * (qm[i] - ql[i]);
    }
    return e;
}

/* Encoder reading: the nearest of encoder_counts steps per revolution. */
static double encoder(const ModelData *m, double angle)
{
    if (m->encoder_scale == 0.0)
        return angle;
    return floor(angle * m->encoder_scale + 0.5) / m->encoder_scale;
}

/* The torque applied over the coming step: sat(tau) and tau_d = amplitude
 * sat(tau) p(t) + noise; also writes the outputs tau_applied, tau_error and
 * saturated. `draw_noise` is 0 at initialization (no step taken yet). */
static void actuator(Instance *inst, double t, int draw_noise, double u[NDOF])
{
    ModelData *m = &inst->d.m;
    const double p = torque_error_profile(m, t + R(VR_torque_error_phase));
    int i;
    for (i = 0; i < NDOF; i++) {
        const double tau = R(VR_tau + i);
        const double sat = saturate(tau, m->tau_max[i]);
        double err = m->te_amplitude * sat * p;
        if (draw_noise && m->noise_std > 0.0)
            err += m->noise_std * normal(m);
        u[i] = sat + err;
        R(VR_tau_applied + i) = sat;
        R(VR_tau_error + i) = err;
        R(VR_saturated + i) = fabs(tau) > m->tau_max[i] ? 1.0 : 0.0;
    }
}

static void write_outputs(Instance *inst)
{
    const ModelData *m = &inst->d.m;
    const double *x = m->x;
    double tool[3];
    int i;
    for (i = 0; i < NDOF; i++) {
        R(VR_q + i) = encoder(m, x[2 * NDOF + i]);
        R(VR_dq + i) = x[3 * NDOF + i];
        R(VR_q_link + i) = x[i];
        R(VR_dq_link + i) = x[NDOF + i];
        R(VR_q_motor + i) = x[2 * NDOF + i];
    }
    arm_point_position(&m->arm, x, NDOF, m->tool_point, tool);
    for (i = 0; i < 3; i++)
        R(VR_tool + i) = tool[i];
    R(VR_energy) = m->energy;
}

/* ---- constants ---- */

#define NZ (2 * NDOF) /* coordinates of the linearised elastic arm: q_l, q_m */

/* In-place Cholesky A = L L^T of an N x N matrix (row-major, lower triangle); -1 if not SPD. */
static int cholesky(double *A, int N)
{
    int i, j, k;
    for (i = 0; i < N; i++)
        for (j = 0; j <= i; j++) {
            double s = A[i * N + j];
            for (k = 0; k < j; k++)
                s -= A[i * N + k] * A[j * N + k];
            if (i == j) {
                if (!(s > 0.0))
                    return -1;
                A[i * N + i] = sqrt(s);
            } else {
                A[i * N + j] = s / A[j * N + j];
            }
        }
    return 0;
}

/* Gershgorin bound max_i sum_j |S_ij| of S = L^-1 A L^-T, A symmetric (N x N): bounds the
 * largest eigenvalue of the pencil (A, L L^T), i.e. of (L L^T)^-1 A. */
static double congruence_bound(const double *L, const double *A, int N)
{
    double Y[NZ * NZ], S[NZ * NZ], bound = 0.0;
    int i, j, k;
    for (j = 0; j < N; j++) /* Y = L^-1 A */
        for (i = 0; i < N; i++) {
            double s = A[i * N + j];
            for (k = 0; k < i; k++)
                s -= L[i * N + k] * Y[k * N + j];
            Y[i * N + j] = s / L[i * N + i];
        }
    for (j = 0; j < N; j++) /* S = L^-1 Y^T = L^-1 A L^-T */
        for (i = 0; i < N; i++) {
            double s = Y[j * N + i];
            for (k = 0; k < i; k++)
                s -= L[i * N + k] * S[k * N + j];
            S[i * N + j] = s / L[i * N + i];
        }
    for (i = 0; i < N; i++) {
        double row = 0.0;
        for (j = 0; j < N; j++)
            row += fabs(S[i * N + j]);
        bound = fmax(bound, row);
    }
    return bound;
}

/* Bound (1/s) of the spectral radius of the arm's motion linearised at rest at q0,
 * Mz z'' + Dz z' + Kz z = 0: sqrt(lambda_max(Mz^-1 Kz)) + lambda_max(Mz^-1 Dz), each by
 * congruence_bound. Elastic: z = (q_l, q_m), Mz = diag(M(q0), B), Kz = [K -K; -K K],
 * Dz = [D_k + F_l' -D_k; -D_k D_k + F_m']; rigid: z = q, Mz = M(q0) + B, Kz = 0,
 * Dz = F_l' + F_m'. F' = viscous + coulomb / v_c is the friction's steepest slope (at
 * v = 0); gravity's stiffness is left out (small beside the joint springs). -1 if Mz is
 * not positive definite. */
static double fastest_rate_bound(const ModelData *m, const double q0[NDOF])
{
    double M[NDOF * NDOF], Mz[NZ * NZ], Kz[NZ * NZ], Dz[NZ * NZ];
    const int N = m->rigid ? NDOF : NZ;
    double rate;
    int i, j;
    arm_mass_matrix(&m->arm, q0, M);
    for (i = 0; i < N * N; i++)
        Mz[i] = Kz[i] = Dz[i] = 0.0;
    for (i = 0; i < NDOF; i++) {
        const double fl = m->link_viscous[i] + m->link_coulomb[i] * m->inv_coulomb_velocity;
        const double fm = m->motor_viscous[i] + m->motor_coulomb[i] * m->inv_coulomb_velocity;
        for (j = 0; j < NDOF; j++)
            Mz[i * N + j] = M[i * NDOF + j];
        if (m->rigid) {
            Mz[i * N + i] += m->motor_inertia[i];
            Dz[i * N + i] = fl + fm;
        } else {
            const int p = NDOF + i; /* the motor coordinate of joint i */
            const double k = m->stiffness[i], d = m->spring_damping[i];
            Mz[p * N + p] = m->motor_inertia[i];
            Kz[i * N + i] = Kz[p * N + p] = k;
            Kz[i * N + p] = Kz[p * N + i] = -k;
            Dz[i * N + i] = d + fl;
            Dz[p * N + p] = d + fm;
            Dz[i * N + p] = Dz[p * N + i] = -d;
        }
    }
    if (cholesky(Mz, N) != 0)
        return -1.0;
    rate = congruence_bound(Mz, Dz, N);
    if (!m->rigid)
        rate += sqrt(congruence_bound(Mz, Kz, N));
    return rate;
}

/* Decode the parameters (already within their bounds and relations, checked by the FMI
 * layer) into the constants of m. Returns -1 if the (link + motor, when rigid) mass
 * matrix at q0 is not positive definite. A pure function of the parameters, so
 * model_check_state can compare a restored state's constants with a fresh derivation. */
static int plant_constants(const Instance *inst, ModelData *m)
{
    const double *r = inst->d.r;
    double q0[NDOF];
    int i, k;

    m->rigid = inst->d.b[VR_rigid] != 0;
    arm_read_variables(&m->arm, r, inst->d.i);
    for (i = 0; i < NDOF; i++) {
        m->stiffness[i] = r[VR_stiffness + i];
        m->spring_damping[i] = r[VR_spring_damping + i];
        m->motor_inertia[i] = r[VR_motor_inertia + i];
        m->motor_viscous[i] = r[VR_motor_viscous + i];
        m->motor_coulomb[i] = r[VR_motor_coulomb + i];
        m->link_viscous[i] = r[VR_link_viscous + i];
        m->link_coulomb[i] = r[VR_link_coulomb + i];
        m->tau_max[i] = r[VR_tau_max + i];
        q0[i] = r[VR_q0 + i];
    }
    for (k = 0; k < 3; k++) {
        m->tool_point[k] = r[VR_tool_point + k];
        m->contact_point[k] = r[VR_contact_point + k];
    }
    if (inst->d.i[VR_dh_modified]) /* given in Craig's frame contact_link */
        arm_point_from_modified_dh(&m->arm, inst->d.i[VR_contact_link], &r[VR_contact_point],
                                   m->contact_point);
    m->inv_coulomb_velocity = 1.0 / r[VR_coulomb_velocity];
    m->substeps = inst->d.i[VR_substeps];
    m->contact_stiffness = r[VR_contact_stiffness];
    m->contact_damping = r[VR_contact_damping];
    m->contact_link = inst->d.i[VR_contact_link];
    m->encoder_scale = inst->d.i[VR_encoder_counts] / TWO_PI;
    m->torque_error_shape = inst->d.i[VR_torque_error_shape];
    m->te_amplitude = r[VR_torque_error_amplitude];
    m->te_period = r[VR_torque_error_period];
    m->te_width = r[VR_torque_error_width];
    m->noise_std = r[VR_torque_noise];
    m->sensor_noise = r[VR_force_sensor_noise];
    for (k = 0; k < 3; k++)
        m->sensor_bias[k] = r[VR_force_sensor_bias + k];
    m->fastest_rate = fastest_rate_bound(m, q0);
    if (m->fastest_rate < 0.0)
        return -1;
    m->internal_step = r[VR_max_internal_step];
    if (m->fastest_rate * m->internal_step > STEP_RATE)
        m->internal_step = STEP_RATE / m->fastest_rate;
    return 0;
}

/* The internal steps of a communication step h: n = max(substeps, ceil(h / internal_step))
 * (a ratio within 1e-9 of an integer counts as that integer, so that 1 ms / 0.25 ms is 4).
 * Returns 0, or -1 if more than MAX_INTERNAL_STEPS are needed. */
static int internal_steps(const ModelData *m, double h, int *n)
{
    const double ratio = h / m->internal_step;
    if (!(ratio <= MAX_INTERNAL_STEPS))
        return -1;
    *n = (int)ceil(ratio - 1e-9);
    if (*n < m->substeps)
        *n = m->substeps;
    return 0;
}

/* Contact point in the base frame at link angles q (3). */
static void contact_position(const ModelData *m, const double q[NDOF], double p[3])
{
    arm_point_position(&m->arm, q, m->contact_link, m->contact_point, p);
}

/* ---- hooks ---- */

fmi2Status model_initialize(Instance *inst)
{
    ModelData *m = &inst->d.m;
    double G[NDOF], tau_c[NDOF], F[3], u[NDOF];
    int i;

    memset(m, 0, sizeof *m);
    if (plant_constants(inst, m) != 0) {
        log_error(inst, "the mass matrix at q0 is not positive definite: check mass, com, "
                  "inertia and motor_inertia");
        return fmi2Error;
    }
    log_event(inst, "internal RK4 steps <= %g s (max_internal_step %g s; the arm's fastest rate "
              "at q0 <= %g 1/s)", m->internal_step, R(VR_max_internal_step), m->fastest_rate);

    /* At rest in static equilibrium under gravity and the present contact
     * force: K (q_m - q_l) = G(q0) - J_c^T F_e, so q_m = q0 + K^-1 (G - J_c^T F_e). */
    for (i = 0; i < NDOF; i++)
        m->x[i] = R(VR_q0 + i);
    arm_gravity(&m->arm, m->x, G);
    for (i = 0; i < 3; i++)
        F[i] = R(VR_F_contact + i);
    contact_torque(m, m->x, F, tau_c);
    for (i = 0; i < NDOF; i++) {
        m->x[NDOF + i] = 0.0;
        m->x[2 * NDOF + i] = m->rigid ? m->x[i] : m->x[i] + (G[i] - tau_c[i]) / m->stiffness[i];
        m->x[3 * NDOF + i] = 0.0;
    }
    seed_noise(m, I(VR_noise_seed));
    m->energy = total_energy(m, m->x, &m->energy_gravity);

    actuator(inst, inst->d.time, 0, u);
    force_sensor(inst, F, 0);
    write_outputs(inst);
    return fmi2OK;
}

static const char *state_name(int j)
{
    return j < NDOF ? "q_link" : j < 2 * NDOF ? "dq_link" : j < 3 * NDOF ? "q" : "dq";
}

fmi2Status model_do_step(Instance *inst, double t, double h)
{
    ModelData *m = &inst->d.m;
    double x[PLANT_NX], u[NDOF], F[3], p0[3], p1[3];
    double energy, gravity, work, excess, in_play;
    int s, j, contact;

    if (h != m->step_h) {
        int n;
        if (internal_steps(m, h, &n) != 0) {
            log_error(inst, "t = %.9g: a step of %g s needs more than %d internal RK4 steps of <= %g s "
                      "(the arm's fastest rate is %g 1/s); take shorter communication steps",
                      t, h, MAX_INTERNAL_STEPS, m->internal_step, m->fastest_rate);
            return fmi2Error;
        }
        m->step_h = h;
        m->step_n = n;
        m->step_hs = h / n;
    }
    if (I(VR_noise_seed) != m->noise_seed) {
        /* noise_seed is tunable: the importer reseeds the noise, e.g. per assembly cycle
         * after restoring the start state, so the noise does not repeat. */
        seed_noise(m, I(VR_noise_seed));
    }
    for (j = 0; j < 3; j++)
        F[j] = R(VR_F_contact + j);
    contact_impedance(m, m->x, F);
    contact = F[0] != 0.0 || F[1] != 0.0 || F[2] != 0.0;
    actuator(inst, t, 1, u);

    memcpy(x, m->x, sizeof x);
    for (s = 0; s < m->step_n; s++) {
        if (rk4_step(m, x, u, F, m->step_hs) != 0) {
            log_error(inst, "t = %.9g: the mass matrix is not positive definite (or the state "
                      "is not finite) in internal step %d of %d of the step of %g s",
                      t + s * m->step_hs, s + 1, m->step_n, h);
            return fmi2Error;
        }
    }
    for (j = 0; j < PLANT_NX; j++)
        if (!isfinite(x[j])) {
            log_error(inst, "t = %.9g: the state became non-finite (%s[%d]) during the step of %g s",
                      t + h, state_name(j), j % NDOF + 1, h);
            return fmi2Error;
        }

    /* Energy balance: u and F are held, so their work is exactly u . (q_m1 - q_m0) +
     * F . (p_c1 - p_c0) (rigid: q_m = q_l); damping and friction only take energy out. */
    energy = total_energy(m, x, &gravity);
    work = 0.0;
    for (j = 0; j < NDOF; j++)
        work += u[j] * (x[2 * NDOF + j] - m->x[2 * NDOF + j]);
    if (contact) {
        contact_position(m, m->x, p0);
        contact_position(m, x, p1);
        for (j = 0; j < 3; j++)
            work += F[j] * (p1[j] - p0[j]);
    }
    excess = energy - m->energy - work;
    in_play = fabs(m->energy - m->energy_gravity) + fabs(energy - gravity)
        + fabs(gravity - m->energy_gravity) + fabs(work);
    if (!(excess <= RUNAWAY_TOLERANCE * in_play + 1e-9 * (fabs(gravity) + fabs(m->energy_gravity)))) {
        log_error(inst, "t = %.9g: the integration is diverging: over the step of %g s the energy "
                  "rose from %g J to %g J while the inputs did %g J of work (%d internal steps of %g s; "
                  "the arm's fastest rate at q0 is %g 1/s); lower max_internal_step",
                  t, h, m->energy, energy, work, m->step_n, m->step_hs, m->fastest_rate);
        return fmi2Error;
    }
    memcpy(m->x, x, sizeof x);
    m->energy = energy;
    m->energy_gravity = gravity;
    force_sensor(inst, F, 1);
    write_outputs(inst);
    return fmi2OK;
}

static int all_finite(const double *v, int count)
{
    int k;
    for (k = 0; k < count; k++)
        if (!isfinite(v[k]))
            return 0;
    return 1;
}

int model_check_state(Instance *inst)
{
    const ModelData *m = &inst->d.m;
    ModelData fresh;
    int n;

    memset(&fresh, 0, sizeof fresh);
    if (plant_constants(inst, &fresh) != 0) {
        log_error(inst, "restored state: the mass matrix at q0 is not positive definite");
        return 0;
    }
    if (m->substeps != fresh.substeps || m->contact_link != fresh.contact_link
        || m->torque_error_shape != fresh.torque_error_shape || m->rigid != fresh.rigid) {
        log_error(inst, "restored state: substeps = %d, contact_link = %d, torque_error_shape = %d, "
                  "rigid = %d do not match the parameters (%d, %d, %d, %d)", m->substeps,
                  m->contact_link, m->torque_error_shape, m->rigid, fresh.substeps,
                  fresh.contact_link, fresh.torque_error_shape, fresh.rigid);
        return 0;
    }
    if (memcmp(&fresh, m, offsetof(ModelData, x)) != 0) {
        log_error(inst, "restored state: the model's constants do not follow from its parameters");
        return 0;
    }
    if (!all_finite(m->x, PLANT_NX) || !isfinite(m->energy) || !isfinite(m->energy_gravity)
        || !isfinite(m->spare) || (m->has_spare != 0 && m->has_spare != 1)
        || !isfinite(m->sensor_spare) || (m->sensor_has_spare != 0 && m->sensor_has_spare != 1)) {
        log_error(inst, "restored state: the arm's state or energy is not finite");
        return 0;
    }
    if (!(m->step_h == 0.0 && m->step_n == 0)
        && !(m->step_h > 0.0 && internal_steps(m, m->step_h, &n) == 0 && n == m->step_n
             && m->step_hs == m->step_h / n)) {
        log_error(inst, "restored state: %d internal steps of %g s do not divide a step of %g s "
                  "by the internal step bound %g s", m->step_n, m->step_hs, m->step_h, m->internal_step);
        return 0;
    }
    return 1;
}

/* ---- Model Exchange ---- */

#if N_STATES != PLANT_NX
#error "the variable list's continuous states must be the plant's x = [q_l, q_l', q_m, q_m']"
#endif

void model_get_states(const Instance *inst, double x[N_STATES])
{
    memcpy(x, inst->d.m.x, sizeof inst->d.m.x);
}

void model_set_states(Instance *inst, const double x[N_STATES])
{
    memcpy(inst->d.m.x, x, sizeof inst->d.m.x);
}

fmi2Status model_evaluate(Instance *inst, int outputs)
{
    ModelData *m = &inst->d.m;
    double u[NDOF], F[3], dx[PLANT_NX];
    int i;
    for (i = 0; i < 3; i++)
        F[i] = R(VR_F_contact + i);
    if (outputs) {
        actuator(inst, inst->d.time, 0, u);
    } else {
        /* co-simulation: tau_applied, tau_error, saturated stay those of the last step */
        const double p = torque_error_profile(m, inst->d.time);
        for (i = 0; i < NDOF; i++) {
            const double sat = saturate(R(VR_tau + i), m->tau_max[i]);
            u[i] = sat + m->te_amplitude * sat * p;
        }
    }
    if (derivative(m, m->x, u, F, dx) != 0) {
        log_error(inst, "t = %.9g: the mass matrix is not positive definite (or the state is not "
                  "finite) at the present state", inst->d.time);
        return fmi2Error;
    }
    for (i = 0; i < NDOF; i++) {
        R(VR_ddq_link + i) = dx[NDOF + i];
        R(VR_ddq + i) = dx[3 * NDOF + i];
    }
    if (outputs) {
        m->energy = total_energy(m, m->x, &m->energy_gravity);
        write_outputs(inst);
    }
    return fmi2OK;
}
