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
 */
#include <math.h>
#include <string.h>

#include "arm_variables.h"
#include "instance.h"

#define PI 3.14159265358979323846264338327950
#define TWO_PI (2.0 * PI)

/* ---- torque disturbance ---- */

/* splitmix64 (Steele, Lea, Flood 2014): a tiny, well-mixed 64-bit generator. */
static uint64_t splitmix64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

/* Standard normal by Box-Muller: r = sqrt(-2 ln u1), (r cos 2 pi u2, r sin 2 pi u2). */
static double normal(ModelData *m)
{
    double u1, u2, r;
    if (m->has_spare) {
        m->has_spare = 0;
        return m->spare;
    }
    u1 = ((double)(splitmix64(&m->rng) >> 11) + 1.0) * 0x1.0p-53; /* (0, 1] */
    u2 = (double)(splitmix64(&m->rng) >> 11) * 0x1.0p-53;         /* [0, 1) */
    r = sqrt(-2.0 * log(u1));
    m->spare = r * sin(TWO_PI * u2);
    m->has_spare = 1;
    return r * cos(TWO_PI * u2);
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

/* F(v) = viscous v + coulomb tanh(v / v_c). */
static double friction(double viscous, double coulomb, double inv_vc, double v)
{
    return viscous * v + coulomb * tanh(v * inv_vc);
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

/* dx = f(x, u, F_e), u = sat(tau) + tau_d. Returns -1 if the (link or, when
 * rigid, link + motor) mass matrix is not positive definite at x. */
static int derivative(const ModelData *m, const double x[PLANT_NX], const double u[NDOF],
                      const double F[3], double dx[PLANT_NX])
{
    const double *ql = x, *dql = x + NDOF, *qm = x + 2 * NDOF, *dqm = x + 3 * NDOF;
    double M[NDOF * NDOF], bias[NDOF], tau_c[NDOF], zero[NDOF];
    int i;

    for (i = 0; i < NDOF; i++)
        zero[i] = 0.0;
    arm_mass_matrix(&m->arm, ql, M);
    arm_rnea(&m->arm, ql, dql, zero, 1.0, bias); /* C q_l' + G in one pass */
    contact_torque(m, ql, F, tau_c);

    if (m->rigid) {
        /* (M + B) q'' = u + J^T F - C q' - G - F_l - F_m */
        for (i = 0; i < NDOF; i++) {
            M[i * NDOF + i] += m->motor_inertia[i];
            dx[NDOF + i] = u[i] + tau_c[i] - bias[i]
                - friction(m->link_viscous[i], m->link_coulomb[i], m->inv_coulomb_velocity, dql[i])
                - friction(m->motor_viscous[i], m->motor_coulomb[i], m->inv_coulomb_velocity, dql[i]);
        }
        if (arm_cholesky(M, NDOF) != 0)
            return -1;
        arm_cholesky_solve(M, NDOF, dx + NDOF);
        for (i = 0; i < NDOF; i++) {
            dx[i] = dql[i];
            dx[2 * NDOF + i] = dql[i];
            dx[3 * NDOF + i] = dx[NDOF + i];
        }
        return 0;
    }

    /* tau_s = K (q_m - q_l) + D_k (q_m' - q_l'), the torque through the joint */
    for (i = 0; i < NDOF; i++) {
        const double tau_s = m->stiffness[i] * (qm[i] - ql[i])
            + m->spring_damping[i] * (dqm[i] - dql[i]);
        dx[i] = dql[i];
        dx[NDOF + i] = tau_s + tau_c[i] - bias[i]
            - friction(m->link_viscous[i], m->link_coulomb[i], m->inv_coulomb_velocity, dql[i]);
        dx[2 * NDOF + i] = dqm[i];
        dx[3 * NDOF + i] = (u[i] - tau_s
            - friction(m->motor_viscous[i], m->motor_coulomb[i], m->inv_coulomb_velocity, dqm[i]))
            / m->motor_inertia[i];
    }
    if (arm_cholesky(M, NDOF) != 0)
        return -1;
    arm_cholesky_solve(M, NDOF, dx + NDOF);
    return 0;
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

/* E = 1/2 q_l'^T M q_l' + 1/2 B q_m'^2 + V_g(q_l) + 1/2 K (q_m - q_l)^2. */
static double total_energy(const ModelData *m, const double x[PLANT_NX])
{
    const double *ql = x, *dql = x + NDOF, *qm = x + 2 * NDOF, *dqm = x + 3 * NDOF;
    double e = arm_kinetic_energy(&m->arm, ql, dql) + arm_potential_energy(&m->arm, ql);
    int i;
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
    const double p = torque_error_profile(m, t);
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
    }
    arm_point_position(&m->arm, x, NDOF, m->tool_point, tool);
    for (i = 0; i < 3; i++)
        R(VR_tool + i) = tool[i];
    R(VR_energy) = total_energy(m, x);
}

/* ---- parameter checks ---- */

/* Each returns 1 (after logging the parameter by its FMI name) if violated. */
static int need_positive(Instance *inst, int vr)
{
    if (R(vr) > 0.0)
        return 0;
    log_error(inst, "parameter %s = %g must be > 0", REAL_NAME[vr], R(vr));
    return 1;
}

static int need_nonnegative(Instance *inst, int vr)
{
    if (R(vr) >= 0.0)
        return 0;
    log_error(inst, "parameter %s = %g must be >= 0", REAL_NAME[vr], R(vr));
    return 1;
}

static int need_finite(Instance *inst, int vr)
{
    if (isfinite(R(vr)))
        return 0;
    log_error(inst, "parameter %s = %g must be finite", REAL_NAME[vr], R(vr));
    return 1;
}

/* The inertia tensor about the com must be positive semi-definite: all
 * principal minors >= 0 (a point mass, all zero, is allowed). */
static int need_inertia_psd(Instance *inst, int link)
{
    const double *v = inst->d.m.arm.inertia[link];
    const double xx = v[0], yy = v[1], zz = v[2], xy = v[3], xz = v[4], yz = v[5];
    const double det = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    const double tol = 1e-12 * (fabs(xx) + fabs(yy) + fabs(zz)) * (fabs(xx) + fabs(yy) + fabs(zz));
    if (xx >= 0.0 && yy >= 0.0 && zz >= 0.0 && xx * yy - xy * xy >= -tol && xx * zz - xz * xz >= -tol
        && yy * zz - yz * yz >= -tol && det >= -tol * (fabs(xx) + fabs(yy) + fabs(zz)))
        return 0;
    log_error(inst, "parameter inertia[%d,1..6] = (%g, %g, %g, %g, %g, %g) is not a positive "
              "semi-definite inertia tensor", link + 1, xx, yy, zz, xy, xz, yz);
    return 1;
}

/* Decode the parameters into ModelData; count the violations (each logged). */
static int load_parameters(Instance *inst)
{
    ModelData *m = &inst->d.m;
    int bad = 0, i, k, vr;

    for (vr = 0; vr < N_REAL; vr++)
        if (REAL_CAUSALITY[vr] == CAUSALITY_PARAMETER)
            bad += need_finite(inst, vr);
    if (bad)
        return bad;

    m->rigid = B(VR_rigid) != 0;
    arm_read_variables(&m->arm, inst->d.r);
    for (i = 0; i < NDOF; i++) {
        m->stiffness[i] = R(VR_stiffness + i);
        m->spring_damping[i] = R(VR_spring_damping + i);
        m->motor_inertia[i] = R(VR_motor_inertia + i);
        m->motor_viscous[i] = R(VR_motor_viscous + i);
        m->motor_coulomb[i] = R(VR_motor_coulomb + i);
        m->link_viscous[i] = R(VR_link_viscous + i);
        m->link_coulomb[i] = R(VR_link_coulomb + i);
        m->tau_max[i] = R(VR_tau_max + i);

        bad += need_positive(inst, VR_mass + i);
        bad += need_inertia_psd(inst, i);
        if (m->rigid) {
            bad += need_nonnegative(inst, VR_motor_inertia + i);
        } else {
            /* the motor equation divides by B; an elastic joint needs K > 0 */
            bad += need_positive(inst, VR_motor_inertia + i);
            bad += need_positive(inst, VR_stiffness + i);
            bad += need_nonnegative(inst, VR_spring_damping + i);
        }
        bad += need_nonnegative(inst, VR_motor_viscous + i);
        bad += need_nonnegative(inst, VR_motor_coulomb + i);
        bad += need_nonnegative(inst, VR_link_viscous + i);
        bad += need_nonnegative(inst, VR_link_coulomb + i);
        bad += need_positive(inst, VR_tau_max + i);
    }
    for (k = 0; k < 3; k++) {
        m->tool_point[k] = R(VR_tool_point + k);
        m->contact_point[k] = R(VR_contact_point + k);
    }
    bad += need_positive(inst, VR_coulomb_velocity);
    m->inv_coulomb_velocity = 1.0 / R(VR_coulomb_velocity);

    m->substeps = I(VR_substeps);
    if (m->substeps < 1) {
        log_error(inst, "parameter substeps = %d must be >= 1", m->substeps);
        bad++;
    }
    m->contact_link = I(VR_contact_link);
    if (m->contact_link < 1 || m->contact_link > NDOF) {
        log_error(inst, "parameter contact_link = %d must be in 1..%d", m->contact_link, NDOF);
        bad++;
    }
    if (I(VR_encoder_counts) < 0) {
        log_error(inst, "parameter encoder_counts = %d must be >= 0 (0: exact)", I(VR_encoder_counts));
        bad++;
    }
    m->encoder_scale = I(VR_encoder_counts) / TWO_PI;

    m->torque_error_shape = I(VR_torque_error_shape);
    m->te_amplitude = R(VR_torque_error_amplitude);
    m->te_period = R(VR_torque_error_period);
    m->te_width = R(VR_torque_error_width);
    if (m->torque_error_shape < TORQUE_ERROR_NONE || m->torque_error_shape > TORQUE_ERROR_SIN2_PULSE) {
        log_error(inst, "parameter torque_error_shape = %d must be 0 (none), 1 (sine) or "
                  "2 (sin2 pulse)", m->torque_error_shape);
        bad++;
    }
    if (m->torque_error_shape != TORQUE_ERROR_NONE)
        bad += need_positive(inst, VR_torque_error_period);
    if (m->torque_error_shape == TORQUE_ERROR_SIN2_PULSE
        && !(m->te_width > 0.0 && m->te_width <= m->te_period)) {
        log_error(inst, "parameter torque_error_width = %g must be in (0, torque_error_period = %g]",
                  m->te_width, m->te_period);
        bad++;
    }
    bad += need_nonnegative(inst, VR_torque_noise);
    m->noise_std = R(VR_torque_noise);
    m->noise_seed = I(VR_noise_seed);
    m->rng = (uint64_t)(int64_t)m->noise_seed;
    m->has_spare = 0;
    m->spare = 0.0;
    return bad;
}

/* ---- hooks ---- */

fmi2Status model_initialize(Instance *inst)
{
    ModelData *m = &inst->d.m;
    double M[NDOF * NDOF], G[NDOF], tau_c[NDOF], F[3], u[NDOF];
    int i;

    memset(m, 0, sizeof *m);
    if (load_parameters(inst) != 0)
        return fmi2Error;

    /* The (link + motor, when rigid) mass matrix at q0 must be SPD. */
    for (i = 0; i < NDOF; i++)
        m->x[i] = R(VR_q0 + i);
    arm_mass_matrix(&m->arm, m->x, M);
    if (m->rigid)
        for (i = 0; i < NDOF; i++)
            M[i * NDOF + i] += m->motor_inertia[i];
    if (arm_cholesky(M, NDOF) != 0) {
        log_error(inst, "the mass matrix at q0 is not positive definite: check mass, com, "
                  "inertia and motor_inertia");
        return fmi2Error;
    }

    /* At rest in static equilibrium under gravity and the present contact
     * force: K (q_m - q_l) = G(q0) - J_c^T F_e, so q_m = q0 + K^-1 (G - J_c^T F_e). */
    arm_gravity(&m->arm, m->x, G);
    for (i = 0; i < 3; i++)
        F[i] = R(VR_F_contact + i);
    contact_torque(m, m->x, F, tau_c);
    for (i = 0; i < NDOF; i++) {
        m->x[NDOF + i] = 0.0;
        m->x[2 * NDOF + i] = m->rigid ? m->x[i] : m->x[i] + (G[i] - tau_c[i]) / m->stiffness[i];
        m->x[3 * NDOF + i] = 0.0;
    }

    actuator(inst, inst->d.time, 0, u);
    write_outputs(inst);
    return fmi2OK;
}

fmi2Status model_do_step(Instance *inst, double t, double h)
{
    ModelData *m = &inst->d.m;
    double x[PLANT_NX], u[NDOF], F[3];
    const double hs = h / m->substeps;
    int s, j;

    if (I(VR_noise_seed) != m->noise_seed) {
        /* noise_seed is tunable: the importer reseeds the noise, e.g. per assembly cycle
         * after restoring the start state, so the noise does not repeat. */
        m->noise_seed = I(VR_noise_seed);
        m->rng = (uint64_t)(int64_t)m->noise_seed;
    }
    for (j = 0; j < 3; j++)
        F[j] = R(VR_F_contact + j);
    actuator(inst, t, 1, u);

    memcpy(x, m->x, sizeof x);
    for (s = 0; s < m->substeps; s++) {
        if (rk4_step(m, x, u, F, hs) != 0) {
            log_error(inst, "t = %.9g: the mass matrix is not positive definite (or the state "
                      "is not finite) in substep %d of the step of %g s; stiff joints may need "
                      "more substeps", t + s * hs, s + 1, h);
            return fmi2Error;
        }
    }
    for (j = 0; j < PLANT_NX; j++)
        if (!isfinite(x[j])) {
            log_error(inst, "t = %.9g: the state became non-finite (%s[%d]) during the step of %g s; "
                      "stiff joints may need more substeps", t + h,
                      j < NDOF ? "q_link" : j < 2 * NDOF ? "dq_link" : j < 3 * NDOF ? "q" : "dq",
                      j % NDOF + 1, h);
            return fmi2Error;
        }
    memcpy(m->x, x, sizeof x);
    write_outputs(inst);
    return fmi2OK;
}
