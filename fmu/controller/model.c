/* Trajectory controller FMU: what the laws share.
 *
 * Each law is its own file under laws/ (SMC, STSMC, FASTSMC, the MPC
 * baseline, ...) behind the LawOps interface of law.h, found by its code in
 * the generated LAW_TABLE. Here: the shared parameter checks, the nominal
 * model at q (M0 = link mass matrix + motor inertias on the diagonal, C0 q' +
 * G0, F0 the nominal motor friction; the controller sees the arm as rigid
 * from the motor side), the computed-torque map most laws end in
 *
 *   e = q - q_d,  theta = e' + lambda e                       (eq. 11)
 *   tau = M0(q) acc + C0 q' + G0 + F0,  acc = the law's joint acceleration
 *
 * and the doStep protocol: doStep(t, h) reads the inputs at t, has the law
 * compute tau(t) and the logged signals from them and from its states at t,
 * then advances the law's states over [t, t + h] with tau held (zero-order
 * hold, the way a sampled controller runs). A step longer than the active
 * law's max_step is refused with fmi2Error. The states are never reset: they
 * carry over from one assembly cycle to the next as on a running line.
 */
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "arm_variables.h"
#include "law.h"
#include "resources.h"

/* The law of a law code; NULL for a code outside the table. */
static const LawOps *law_of(int code)
{
    return (code >= 1 && code <= LAW_COUNT) ? LAW_TABLE[code] : NULL;
}

static void log_unknown_law(Instance *inst, int code)
{
    char allowed[256] = "";
    size_t used = 0;
    for (int k = 1; k <= LAW_COUNT && used < sizeof allowed; ++k) {
        int n = snprintf(allowed + used, sizeof allowed - used, "%s%d (%s)",
                         k == 1 ? "" : (k == LAW_COUNT ? " or " : ", "), k, LAW_TABLE[k]->name);
        if (n < 0)
            break;
        used += (size_t)n;
    }
    log_error(inst, "parameter law = %d is invalid: must be %s", code, allowed);
}

/* Bounds and relations of every parameter are checked by the FMI layer, from the
 * generated table, before this runs; the law code is checked again here because
 * the dispatch table is indexed by it. */
static int validate(Instance *inst)
{
    if (law_of(I(VR_law)) == NULL) {
        log_unknown_law(inst, I(VR_law));
        return 0;
    }
    return 1;
}

/* ---------------------------------------------------------------------- */
/* Shared constants; the law derives its own. */

static void derive(Instance *inst)
{
    ModelData *m = &inst->d.m;
    memset(m, 0, sizeof *m);
    arm_read_variables(&m->arm, inst->d.r, inst->d.i);
    for (int i = 0; i < NDOF; ++i) {
        m->motor_inertia[i] = R(VR_motor_inertia + i);
        m->motor_viscous[i] = R(VR_motor_viscous + i);
        m->motor_coulomb[i] = R(VR_motor_coulomb + i);
    }
    m->law = I(VR_law);
    m->started = 0;
    m->inv_coulomb_velocity = 1.0 / R(VR_coulomb_velocity);
    m->lambda = R(VR_lambda);
    m->psi = R(VR_psi);
    m->inv_psi = 1.0 / m->psi;
    m->filter_tau = R(VR_filter_tau);
    push_observer_derive(inst);
    LAW_TABLE[m->law]->derive(inst);
}

/* ---------------------------------------------------------------------- */
/* The command at the current inputs and states. */

double nominal_friction(const ModelData *m, int i, double dq)
{
    return m->motor_viscous[i] * dq + m->motor_coulomb[i] * tanh(dq * m->inv_coulomb_velocity);
}

void computed_torque(const ModelData *m, const Signals *s, const double acc[NDOF],
                     const double dacc[NDOF], Command *out)
{
    for (int i = 0; i < NDOF; ++i) {
        const double dq = s->dq[i];
        double t = s->cg[i] + m->motor_viscous[i] * dq
                 + m->motor_coulomb[i] * tanh(dq * m->inv_coulomb_velocity);
        double d = 0.0;
        for (int j = 0; j < NDOF; ++j) {
            t += s->M0[NDOF * i + j] * acc[j];
            if (dacc != NULL)
                d -= s->M0[NDOF * i + j] * dacc[j];
        }
        out->tau[i] = t;
        out->disturbance[i] = d;
    }
}

/* Computes tau and the logged outputs at time t (see law.h for `capture`). */
static fmi2Status evaluate(Instance *inst, int capture)
{
    ModelData *m = &inst->d.m;
    const LawOps *law = LAW_TABLE[m->law];
    Signals s;
    Command out;
    double chol[NDOF * NDOF], zero[NDOF], q_d[NDOF], dq_d[NDOF];

    /* the reference the law tracks: q_ref, pre-deflected for the estimated push */
    push_observer_reference(inst, &R(VR_q_ref), &R(VR_dq_ref), &R(VR_ddq_ref), q_d, dq_d, s.ddq_ref);
    for (int i = 0; i < NDOF; ++i) {
        s.q[i] = R(VR_q + i);
        s.dq[i] = R(VR_dq + i);
        zero[i] = 0.0;
        s.e[i] = s.q[i] - q_d[i];
        s.de[i] = s.dq[i] - dq_d[i];
        s.theta[i] = s.de[i] + m->lambda * s.e[i];
    }
    arm_mass_matrix(&m->arm, s.q, s.M0);
    for (int i = 0; i < NDOF; ++i)
        s.M0[NDOF * i + i] += m->motor_inertia[i];
    for (int k = 0; k < NDOF * NDOF; ++k)
        chol[k] = s.M0[k];
    if (arm_cholesky(chol, NDOF) != 0) {
        log_error(inst, "nominal mass matrix M0(q) is not positive definite at t = %g "
                        "(check mass, inertia, com, motor_inertia)", inst->d.time);
        return fmi2Error;
    }
    arm_rnea(&m->arm, s.q, s.dq, zero, 1.0, s.cg); /* C0(q, q') q' + G0(q) */

    memset(&out, 0, sizeof out);
    law->command(inst, &s, capture, &out);
    push_observer_measure(inst, &s, out.tau);

    const int estimates = LAW_ESTIMATES_DISTURBANCE[m->law];
    int finite = 1;
    for (int i = 0; i < NDOF; ++i) {
        const double d = estimates ? out.disturbance[i] : 0.0;
        R(VR_tau + i) = out.tau[i];
        R(VR_sigma + i) = out.sigma[i];
        R(VR_adaptive_gain + i) = out.adaptive_gain[i];
        R(VR_fuzzy + i) = out.fuzzy[i];
        R(VR_disturbance + i) = d;
        finite &= isfinite(out.tau[i]) && isfinite(d) && isfinite(out.sigma[i]);
    }
    for (int k = 0; k < 3; ++k) {
        R(VR_F_hat + k) = m->push.F[k];
        finite &= isfinite(m->push.F[k]);
    }
    if (!finite) {
        log_error(inst, "controller output is not finite at t = %g (inputs q, dq, q_ref, "
                        "dq_ref, ddq_ref or a state is not finite)", inst->d.time);
        return fmi2Error;
    }
    return fmi2OK;
}

/* ---------------------------------------------------------------------- */
/* Hooks of the FMI layer. */

/* An fmi2SerializeFMUstate of this FMU: the FMI layer's 48-byte header (magic, size, GUID),
 * then the InstanceData. */
#define SERIALIZED_HEADER 48
static int finite_doubles(const void *p, size_t bytes);
#define SERIALIZED_MAGIC 0x43524653u

/* Start warm from the serialized state in resources/<warm_state>: its law states and its
 * outputs (a master coupling Jacobi holds the controller's last tau over the first step),
 * with the constants just derived from the parameters. The state must be of a controller
 * with the same arm and shared gains (the GUID differs with the start values: not checked). */
static fmi2Status warm_start(Instance *inst)
{
    const char *name = inst->d.s[VR_warm_state];
    ModelData fresh = inst->d.m;
    InstanceData *saved;
    unsigned int magic;
    size_t size, k;
    char *bytes = read_resource(inst, "warm state", name, &size);
    if (!bytes)
        return fmi2Error;
    memcpy(&magic, bytes, sizeof magic);
    if (size != SERIALIZED_HEADER + sizeof(InstanceData) || magic != SERIALIZED_MAGIC) {
        log_error(inst, "warm_state %s is not a serialized state of this controller (%lu bytes, %lu expected)",
                  name, (unsigned long)size, (unsigned long)(SERIALIZED_HEADER + sizeof(InstanceData)));
        model_free(inst, bytes);
        return fmi2Error;
    }
    saved = (InstanceData *)model_alloc(inst, 1, sizeof(InstanceData));
    if (!saved) {
        model_free(inst, bytes);
        log_error(inst, "warm_state %s: out of memory", name);
        return fmi2Error;
    }
    memcpy(saved, bytes + SERIALIZED_HEADER, sizeof(InstanceData));
    model_free(inst, bytes);
    if (saved->m.law != fresh.law || memcmp(&saved->m.arm, &fresh.arm, sizeof fresh.arm) != 0
        || memcmp(&saved->m.motor_inertia, &fresh.motor_inertia,
                  offsetof(ModelData, smc) - offsetof(ModelData, motor_inertia)) != 0) {
        log_error(inst, "warm_state %s was saved by a controller with another law, arm or shared gains", name);
        model_free(inst, saved);
        return fmi2Error;
    }
    inst->d.m = saved->m;
    for (k = 0; k < N_REAL; k++)
        if (REAL_CAUSALITY[k] == CAUSALITY_OUTPUT) inst->d.r[k] = saved->r[k];
    model_free(inst, saved);
    if (!model_check_state(inst) || !finite_doubles(inst->d.r, sizeof inst->d.r)) {
        log_error(inst, "warm_state %s holds values that are not finite", name);
        inst->d.m = fresh;
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status model_initialize(Instance *inst)
{
    if (!validate(inst))
        return fmi2Error;
    derive(inst);
    if (inst->d.s[VR_warm_state][0])
        return warm_start(inst);
    /* Outputs at the start time; a law's initial captures happen at the first doStep. */
    return evaluate(inst, 0);
}

fmi2Status model_do_step(Instance *inst, double t, double h)
{
    ModelData *m = &inst->d.m;
    const LawOps *law = law_of(m->law);
    (void)t; /* time enters only through the states (FASTSMC's decay counts steps since the first doStep) */
    if (law == NULL) { /* only a corrupted FMU state gets here: the law is checked at initialisation */
        log_error(inst, "law = %d is not a law code (1..%d)", m->law, LAW_COUNT);
        return fmi2Error;
    }
    if (!(h > 0.0) || !isfinite(h)) {
        log_error(inst, "communication step size h = %g must be > 0", h);
        return fmi2Error;
    }
    const double h_max = law->max_step(inst);
    if (h > h_max * (1.0 + STEP_ROUNDING)) {
        log_error(inst, "communication step size h = %g is larger than the %s law's update "
                        "carries: h <= %.17g (%s)", h, law->name, h_max, law->condition);
        return fmi2Error;
    }
    fmi2Status status = evaluate(inst, !m->started);
    if (status != fmi2OK)
        return status;
    m->started = 1;
    if (law->advance != NULL)
        law->advance(m, h);
    push_observer_advance(m, h);
    return fmi2OK;
}

/* Every double of `bytes` bytes of doubles at p is finite. */
static int finite_doubles(const void *p, size_t bytes)
{
    const unsigned char *b = p;
    for (size_t k = 0; k + sizeof(double) <= bytes; k += sizeof(double)) {
        double x;
        memcpy(&x, b + k, sizeof x);
        if (!isfinite(x))
            return 0;
    }
    return 1;
}

int model_check_state(Instance *inst)
{
    const ModelData *m = &inst->d.m;
    if (law_of(m->law) == NULL) {
        log_error(inst, "restored FMU state is invalid: law = %d is not a law code (1..%d)",
                  m->law, LAW_COUNT);
        return 0;
    }
    if (m->law != I(VR_law)) {
        log_error(inst, "restored FMU state is invalid: law = %d does not match the parameter law = %d",
                  m->law, I(VR_law));
        return 0;
    }
    if (m->started != 0 && m->started != 1) {
        log_error(inst, "restored FMU state is invalid: started = %d (0 or 1)", m->started);
        return 0;
    }
    static const struct { const char *name; size_t offset, size; } blocks[] = {
        {"arm", offsetof(ModelData, arm), sizeof(ArmParams)},
        {"nominal model", offsetof(ModelData, motor_inertia),
         offsetof(ModelData, smc) - offsetof(ModelData, motor_inertia)},
        {"smc", offsetof(ModelData, smc), sizeof(SmcData)},
        {"stsmc", offsetof(ModelData, stsmc), sizeof(StsmcData)},
        {"fastsmc", offsetof(ModelData, fastsmc), sizeof(FastsmcData)},
        {"mpc", offsetof(ModelData, mpc), sizeof(MpcData)},
        {"push observer", offsetof(ModelData, push) + offsetof(PushObserver, inv_stiffness),
         sizeof(PushObserver) - offsetof(PushObserver, inv_stiffness)},
    };
    for (size_t k = 0; k < sizeof blocks / sizeof blocks[0]; ++k) {
        if (!finite_doubles((const unsigned char *)m + blocks[k].offset, blocks[k].size)) {
            log_error(inst, "restored FMU state is invalid: a value of the %s block is not finite",
                      blocks[k].name);
            return 0;
        }
    }
    return push_observer_check_state(inst);
}
