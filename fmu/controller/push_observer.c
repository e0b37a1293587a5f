/* The push estimated and compensated inside the cycle (docs/learning.md#online).
 *
 * Observer. The controller's nominal model sees the arm as rigid from the motors,
 *   (M0(q) + B0) q'' + C0(q, q') q' + G0(q) + F0(q') = tau + d,
 * d everything else in the sense of the motor torque: the push J^T F_e through the
 * springs, the torque error, the inertial error, the springs' dynamics. Over each step
 * the residual
 *   d_raw,k = M0(q_k) (q'_k - q'_k-1) / h_k-1 + C0 q'_k + G0(q_k) + F0(q'_k) - tau_k-1
 * (the applied torque held over the step, the acceleration as the change of the measured
 * rate) is low-passed at the observer bandwidth omega_o, exactly for a held input:
 *   d_hat <- d_hat + (1 - exp(-omega_o h)) (d_raw - d_hat),
 * stable at any step (a first-order torque-residual observer; its momentum form has the
 * same transfer function 1 / (1 + s / omega_o)).
 *
 * Force. The tool force that deflects the tool as d_hat would, by damped least squares
 * weighted by the joint compliance K^-1,
 *   F_obs = (J K^-1 J^T + mu^2 I)^-1 J K^-1 d_hat,  mu^2 = push_damping trace(J K^-1 J^T),
 * J = J(q_ref) the contact point's Jacobian (3 x n). A pure push d = J^T F gives F_obs = F
 * (mu = 0); any other load on the links gives the force whose deflection moves the tool
 * the same way, J K^-1 J^T F_obs = J K^-1 d_hat, which is what the pre-deflection cancels.
 * Near a singular pose mu bounds the gain. Where the push's direction u is known
 * (push_direction not zero), only its magnitude is estimated, by the same weighted least
 * squares along J^T u: what of d does not lie along J^T u (most of a motor-side torque
 * error) is left out.
 *
 * Filter. F_in (F_obs, or the force sensor's reading low-passed at omega_o) drives a critically damped
 * second-order low-pass at omega_f, advanced exactly for the held input:
 *   F_hat'' = omega_f^2 (F_in - F_hat) - 2 omega_f F_hat',
 * so F_hat, F_hat' and F_hat'' exist and are consistent.
 *
 * Compensation. The reference is pre-deflected at once,
 *   q_d = q_ref - K^-1 J^T F_hat
 *   q_d' = q_ref' - K^-1 (J'^T F_hat + J^T F_hat')
 *   q_d'' = q_ref'' - K^-1 (J''^T F_hat + 2 J'^T F_hat' + J^T F_hat'')
 * with J', J'' central differences of J along the reference's own Taylor path
 * q_ref(t +- TAYLOR_DT) (second order in TAYLOR_DT).
 */
#include <math.h>
#include <string.h>

#include "law.h"

/* Time step of the Jacobian's differences along the reference: the reference moves
 * smoothly on this scale, and the differences' round-off (1e-16 / TAYLOR_DT^2) stays
 * far below the curvature they measure. */
#define TAYLOR_DT 1e-2

void push_observer_derive(Instance *inst)
{
    PushObserver *p = &inst->d.m.push;
    memset(p, 0, sizeof *p);
    p->compensation = I(VR_push_compensation);
    p->contact_link = I(VR_contact_link);
    for (int i = 0; i < NDOF; ++i)
        p->inv_stiffness[i] = 1.0 / R(VR_stiffness + i);
    for (int k = 0; k < 3; ++k)
        p->contact_point[k] = R(VR_contact_point + k);
    if (I(VR_dh_modified)) /* given in Craig's frame contact_link, as the plant reads it */
        arm_point_from_modified_dh(&inst->d.m.arm, p->contact_link, &R(VR_contact_point),
                                   p->contact_point);
    p->bandwidth = R(VR_push_observer_bandwidth);
    p->filter_omega = R(VR_push_filter_bandwidth);
    p->damping = R(VR_push_damping);
    const double norm = sqrt(R(VR_push_direction) * R(VR_push_direction)
                             + R(VR_push_direction + 1) * R(VR_push_direction + 1)
                             + R(VR_push_direction + 2) * R(VR_push_direction + 2));
    p->has_direction = norm > 0.0;
    for (int k = 0; k < 3; ++k)
        p->direction[k] = p->has_direction ? R(VR_push_direction + k) / norm : 0.0;
}

/* out = -K^-1 J^T f, J (3 x NDOF, row-major). */
static void deflection(const PushObserver *p, const double J[3 * NDOF], const double f[3],
                       double out[NDOF])
{
    for (int i = 0; i < NDOF; ++i)
        out[i] = -p->inv_stiffness[i] * (J[i] * f[0] + J[NDOF + i] * f[1] + J[2 * NDOF + i] * f[2]);
}

void push_observer_reference(Instance *inst, const double q_ref[NDOF], const double dq_ref[NDOF],
                             const double ddq_ref[NDOF], double q_d[NDOF], double dq_d[NDOF],
                             double ddq_d[NDOF])
{
    ModelData *m = &inst->d.m;
    PushObserver *p = &m->push;
    arm_point_jacobian(&m->arm, q_ref, p->contact_link, p->contact_point, p->JT_now);
    for (int i = 0; i < NDOF; ++i) {
        q_d[i] = q_ref[i];
        dq_d[i] = dq_ref[i];
        ddq_d[i] = ddq_ref[i];
    }
    if (p->compensation == PUSH_COMPENSATION_NONE)
        return;
    const double w = p->filter_omega, dt = TAYLOR_DT;
    double qp[NDOF], qm[NDOF], Jp[3 * NDOF], Jm[3 * NDOF], dJ[3 * NDOF], ddJ[3 * NDOF];
    double ddF[3], a[NDOF], b[NDOF], c[NDOF], d1[NDOF], d2[NDOF], e[NDOF];
    for (int i = 0; i < NDOF; ++i) {
        const double curve = 0.5 * dt * dt * ddq_ref[i];
        qp[i] = q_ref[i] + dt * dq_ref[i] + curve;
        qm[i] = q_ref[i] - dt * dq_ref[i] + curve;
    }
    arm_point_jacobian(&m->arm, qp, p->contact_link, p->contact_point, Jp);
    arm_point_jacobian(&m->arm, qm, p->contact_link, p->contact_point, Jm);
    for (int k = 0; k < 3 * NDOF; ++k) {
        dJ[k] = (Jp[k] - Jm[k]) / (2.0 * dt);
        ddJ[k] = (Jp[k] - 2.0 * p->JT_now[k] + Jm[k]) / (dt * dt);
    }
    for (int k = 0; k < 3; ++k)
        ddF[k] = w * w * (p->F_in[k] - p->F[k]) - 2.0 * w * p->dF[k];
    deflection(p, p->JT_now, p->F, a);  /* -K^-1 J^T F */
    deflection(p, dJ, p->F, b);         /* -K^-1 J'^T F */
    deflection(p, p->JT_now, p->dF, c); /* -K^-1 J^T F' */
    deflection(p, ddJ, p->F, d1);       /* -K^-1 J''^T F */
    deflection(p, dJ, p->dF, d2);       /* -K^-1 J'^T F' */
    deflection(p, p->JT_now, ddF, e);   /* -K^-1 J^T F'' */
    for (int i = 0; i < NDOF; ++i) {
        q_d[i] += a[i];
        dq_d[i] += b[i] + c[i];
        ddq_d[i] += d1[i] + 2.0 * d2[i] + e[i];
    }
}

void push_observer_measure(Instance *inst, const Signals *s, const double tau[NDOF])
{
    ModelData *m = &inst->d.m;
    PushObserver *p = &m->push;
    for (int i = 0; i < NDOF; ++i) {
        p->dq_now[i] = s->dq[i];
        p->tau_now[i] = clamp(tau[i], -R(VR_tau_max + i), R(VR_tau_max + i)); /* what the motor applies */
        p->d_raw[i] = 0.0;
    }
    for (int k = 0; k < 3; ++k)
        p->F_sensor[k] = R(VR_F_sensor + k);
    if (!p->has_previous)
        return;
    const double inv_h = 1.0 / p->h_prev;
    for (int i = 0; i < NDOF; ++i) {
        double r = s->cg[i] + nominal_friction(m, i, s->dq[i]) - p->tau_prev[i];
        for (int j = 0; j < NDOF; ++j)
            r += s->M0[NDOF * i + j] * (s->dq[j] - p->dq_prev[j]) * inv_h;
        p->d_raw[i] = r;
    }
}

/* F = (J K^-1 J^T + mu^2 I)^-1 J K^-1 d, mu^2 = damping trace(J K^-1 J^T) (3 x 3, Cholesky);
 * with a known direction u: F = u (u^T J K^-1 d) / (u^T J K^-1 J^T u (1 + damping)). */
static void force_of_disturbance(const PushObserver *p, const double d[NDOF], double F[3])
{
    const double *J = p->JT_now;
    double C[9], rhs[3], L[9];
    if (p->has_direction) {
        const double *u = p->direction;
        double num = 0.0, den = 0.0;
        for (int i = 0; i < NDOF; ++i) {
            const double ju = J[i] * u[0] + J[NDOF + i] * u[1] + J[2 * NDOF + i] * u[2];
            num += ju * p->inv_stiffness[i] * d[i];
            den += ju * p->inv_stiffness[i] * ju;
        }
        den *= 1.0 + p->damping;
        const double f = den > 0.0 ? num / den : 0.0;
        for (int k = 0; k < 3; ++k)
            F[k] = f * u[k];
        return;
    }
    for (int r = 0; r < 3; ++r) {
        rhs[r] = 0.0;
        for (int i = 0; i < NDOF; ++i)
            rhs[r] += J[NDOF * r + i] * p->inv_stiffness[i] * d[i];
        for (int c = 0; c <= r; ++c) {
            double sum = 0.0;
            for (int i = 0; i < NDOF; ++i)
                sum += J[NDOF * r + i] * p->inv_stiffness[i] * J[NDOF * c + i];
            C[3 * r + c] = C[3 * c + r] = sum;
        }
    }
    const double mu2 = p->damping * (C[0] + C[4] + C[8]);
    for (int r = 0; r < 3; ++r)
        C[4 * r] += mu2;
    /* Cholesky of the 3 x 3 (positive definite for mu2 > 0, or J of full rank) */
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c <= r; ++c) {
            double sum = C[3 * r + c];
            for (int k = 0; k < c; ++k)
                sum -= L[3 * r + k] * L[3 * c + k];
            if (r == c) {
                if (!(sum > 0.0)) { /* rank-deficient and undamped: no force is estimated */
                    F[0] = F[1] = F[2] = 0.0;
                    return;
                }
                L[3 * r + r] = sqrt(sum);
            } else {
                L[3 * r + c] = sum / L[3 * c + c];
            }
        }
    double y[3];
    for (int r = 0; r < 3; ++r) {
        double sum = rhs[r];
        for (int k = 0; k < r; ++k)
            sum -= L[3 * r + k] * y[k];
        y[r] = sum / L[3 * r + r];
    }
    for (int r = 2; r >= 0; --r) {
        double sum = y[r];
        for (int k = r + 1; k < 3; ++k)
            sum -= L[3 * k + r] * F[k];
        F[r] = sum / L[3 * r + r];
    }
}

void push_observer_advance(ModelData *m, double h)
{
    PushObserver *p = &m->push;
    if (p->has_previous) {
        const double gain = -expm1(-p->bandwidth * p->h_prev); /* 1 - exp(-omega_o h) */
        for (int i = 0; i < NDOF; ++i)
            p->d_hat[i] += gain * (p->d_raw[i] - p->d_hat[i]);
    }
    if (p->compensation == PUSH_COMPENSATION_SENSOR) {
        /* the reading low-passed as the observer's residual is (omega_o), so that F_hat''
         * carries no white noise into the reference's acceleration */
        const double gain = -expm1(-p->bandwidth * h);
        for (int k = 0; k < 3; ++k) {
            p->F_pre[k] += gain * (p->F_sensor[k] - p->F_pre[k]);
            p->F_in[k] = p->F_pre[k];
        }
    } else {
        force_of_disturbance(p, p->d_hat, p->F_in);
    }
    /* exact step of the critically damped filter, e = F - F_in:
     * e(h) = exp(-w h) ((1 + w h) e + h F'),  F'(h) = exp(-w h) (-w^2 h e + (1 - w h) F') */
    const double w = p->filter_omega, decay = exp(-w * h);
    for (int k = 0; k < 3; ++k) {
        const double e = p->F[k] - p->F_in[k], v = p->dF[k];
        p->F[k] = p->F_in[k] + decay * ((1.0 + w * h) * e + h * v);
        p->dF[k] = decay * (-w * w * h * e + (1.0 - w * h) * v);
    }
    for (int i = 0; i < NDOF; ++i) {
        p->dq_prev[i] = p->dq_now[i];
        p->tau_prev[i] = p->tau_now[i];
    }
    p->h_prev = h;
    p->has_previous = 1;
}

int push_observer_check_state(Instance *inst)
{
    const PushObserver *p = &inst->d.m.push;
    if (p->compensation != I(VR_push_compensation) || p->contact_link != I(VR_contact_link)
        || (p->has_previous != 0 && p->has_previous != 1)) {
        log_error(inst, "restored FMU state is invalid: push compensation %d, contact link %d, "
                        "has_previous %d do not match the parameters (%d, %d) or are not 0/1",
                  p->compensation, p->contact_link, p->has_previous, I(VR_push_compensation),
                  I(VR_contact_link));
        return 0;
    }
    if (p->has_previous && !(p->h_prev > 0.0)) {
        log_error(inst, "restored FMU state is invalid: the push observer's last step %g is not > 0",
                  p->h_prev);
        return 0;
    }
    return 1;
}
