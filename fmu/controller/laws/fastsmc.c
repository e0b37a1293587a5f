/* FASTSMC, the fuzzy adaptive super-twisting sliding-mode controller with an
 * arctangent surface, per joint:
 *
 *   sigma = psi_i (theta - theta(0) exp(-beta t))      (eq. 10: sigma(0) = 0, no reaching phase;
 *                                                        psi = diag(psi_1 .. psi_n), fastsmc_psi)
 *   phi(s) = (2/pi) atan(s / eps_phi)                  (arctangent switching, never tanh)
 *   v = -l1 |sigma|^(1/2) phi(sigma) + w + P,  w' = -l2 phi(sigma),  l1 = 1.5 sqrt(L), l2 = 1.1 L
 *   acc = q_d'' - lambda e' - c(t) + psi_i^-1 v,  c(t) = beta theta(0) exp(-beta t)
 *
 * so that sigma' = v + psi D in the computed-torque form. t counts from the
 * first doStep, where theta(0) is captured.
 *
 * Adaptive gain (dual layer): u_eq is the low-pass (time constant filter_tau)
 * of the switching term l2 phi(sigma) (= -w'), so that losing sliding raises
 * |u_eq| towards l2 and with it L:
 *   s = L - |u_eq| / (mu beta0) - eps,  L' = -(r0 + r) atan(s),  r' = gamma |s|,
 *   L kept in [L_min, L_max], r <= r_max.
 * r' = gamma |s| is a reading of eq. 21, printed r = gamma |s|: read literally, q = r0 + gamma |s|
 * would be a fixed function of s and the second adaptive layer would not exist
 * (docs/control-laws.md#fastsmc-adaptive-gain). eq. 17 needs 0 < mu < 1/beta0 < 1, so beta0 > 1
 * (beta0's bound) and mu beta0 < 1 (a relation) are checked at initialisation (cycle_runner/laws.py).
 *
 * Fuzzy compensation P: inputs sigma and an estimate of sigma' that needs no
 * differentiation (-l1 |sigma|^(1/2) phi(sigma) + P of the previous step),
 * scaled and clamped to [-6, 6]; five Gaussian sets each, the 25 rules of the
 * rule table, product inference and centre-average defuzzification:
 * P = rule_weights^T fuzzy_consequents, adapted by
 * fuzzy_consequents' = -delta rule_weights sigma, each kept in [-max, max].
 *
 * Disturbance estimate: w + P (-> -psi D); in joint torque -M0 psi^-1 (w + P).
 *
 * State update over [t, t + h] with the switching terms held: w and the
 * consequents have constant right-hand sides, so the Euler update is exact
 * (the consequents are then projected); u_eq uses the exact exponential of a
 * first-order lag; L and r use explicit Euler. Step bound: near s = 0,
 * ds/dL = 1 gives s_{k+1} = (1 - h (r0 + r_k)) s_k, stable for
 * h (r0 + r_k) <= 2 (away from 0, atan(s)/s < 1 only helps); r rises to r_max,
 * so the law needs (r0 + r_max) h <= 2.
 */
#include <math.h>

#include "law.h"

#define TWO_OVER_PI 0.63661977236758134308
#define FUZZY_INPUT_LIMIT 6.0 /* fuzzy inputs clamped to [-6, 6] */

static void fastsmc_derive(Instance *inst)
{
    FastsmcData *c = &inst->d.m.fastsmc;
    c->beta = R(VR_beta);
    for (int i = 0; i < NDOF; ++i) {
        c->psi[i] = R(VR_fastsmc_psi + i);
        c->inv_psi[i] = 1.0 / c->psi[i];
    }
    c->inv_eps_phi = 1.0 / R(VR_eps_phi);
    c->inv_mu_beta0 = 1.0 / (R(VR_mu) * R(VR_beta0));
    c->r0 = R(VR_r0);
    c->gamma = R(VR_gamma);
    c->eps = R(VR_eps);
    c->L_min = R(VR_L_min);
    c->L_max = R(VR_L_max);
    c->r_max = R(VR_r_max);
    c->scale_sigma = R(VR_fuzzy_scale_sigma);
    c->scale_dsigma = R(VR_fuzzy_scale_dsigma);
    for (int k = 0; k < FUZZY_SETS; ++k)
        c->centre[k] = (k - FUZZY_SETS / 2) * R(VR_fuzzy_alpha);
    c->inv_rho = 1.0 / R(VR_fuzzy_rho);
    /* [-6, 6] = the outer centres at the default alpha = 3; for a smaller alpha
     * the inputs stop at the outer centres so that no input lies far outside
     * every set (underflow, 0/0). */
    c->input_limit = fmin(FUZZY_INPUT_LIMIT, 2.0 * R(VR_fuzzy_alpha));
    c->delta = R(VR_fuzzy_delta);
    c->consequent_max = R(VR_fuzzy_psi_max);
    c->cached_h = -1.0;
    c->lp_keep = 0.0;
    c->decay_step = 1.0;

    /* The rule table, rows = fuzzy set of sigma (NL..PL), columns = fuzzy set
     * of sigma' (NL..PL). Its consequents are restoring actions (PL where
     * sigma is NL), with levels NL..PL = -1, -1/2, 0, 1/2, 1 as the start of
     * the consequents. */
    static const double rule_table[FUZZY_SETS][FUZZY_SETS] = {
        /* sigma NL */ {1.0, 1.0, 1.0, 0.5, 0.0},
        /* sigma NM */ {1.0, 0.5, 0.5, 0.0, -0.5},
        /* sigma ZO */ {0.5, 0.5, 0.0, -0.5, -0.5},
        /* sigma PM */ {0.5, 0.0, -0.5, -0.5, -0.5},
        /* sigma PL */ {0.0, -0.5, -1.0, -1.0, -1.0},
    };

    c->decay = 1.0;
    for (int i = 0; i < NDOF; ++i) {
        c->theta0[i] = 0.0;
        c->w[i] = 0.0;
        c->L[i] = R(VR_k0);
        c->r[i] = 0.0;
        c->u_eq[i] = 0.0;
        c->P_prev[i] = 0.0;
        c->sigma[i] = c->phi[i] = c->P[i] = 0.0;
        for (int j = 0; j < FUZZY_SETS; ++j)
            for (int k = 0; k < FUZZY_SETS; ++k) {
                c->fuzzy_consequents[i][FUZZY_SETS * j + k] =
                    clamp(rule_table[j][k], -c->consequent_max, c->consequent_max);
                c->rule_weights[i][FUZZY_SETS * j + k] = 0.0;
            }
    }
}

/* Normalised memberships of one input to the five Gaussian sets (eq. 25). */
static void memberships(const FastsmcData *c, double x, double g[FUZZY_SETS])
{
    double sum = 0.0;
    for (int k = 0; k < FUZZY_SETS; ++k) {
        double z = (x - c->centre[k]) * c->inv_rho;
        g[k] = exp(-z * z);
        sum += g[k];
    }
    /* x is clamped to the span of the centres, so the nearest centre is within
     * alpha/2 and sum >= exp(-(alpha/(2 rho))^2) > 0 unless rho << alpha; then
     * the nearest set alone fires rather than 0/0. */
    if (!(sum > 0.0)) {
        int best = 0;
        for (int k = 1; k < FUZZY_SETS; ++k)
            if (fabs(x - c->centre[k]) < fabs(x - c->centre[best]))
                best = k;
        for (int k = 0; k < FUZZY_SETS; ++k)
            g[k] = (k == best);
        return;
    }
    for (int k = 0; k < FUZZY_SETS; ++k)
        g[k] /= sum;
}

/* Before the first doStep the surface uses the current theta as theta(0) (so
 * sigma = 0) without storing it; `capture` stores it (first doStep). */
static void fastsmc_command(Instance *inst, const Signals *s, int capture, Command *out)
{
    ModelData *m = &inst->d.m;
    FastsmcData *c = &m->fastsmc;
    double acc[NDOF], dacc[NDOF];
    for (int i = 0; i < NDOF; ++i) {
        const double theta = s->theta[i];
        double sigma, cc, P = 0.0;
        if (!m->started) {
            if (capture)
                c->theta0[i] = theta;
            sigma = 0.0; /* theta(0) = theta at the first evaluation */
            cc = c->beta * theta;
        } else {
            sigma = c->psi[i] * (theta - c->theta0[i] * c->decay);
            cc = c->beta * c->theta0[i] * c->decay;
        }
        const double ph = TWO_OVER_PI * atan(sigma * c->inv_eps_phi);
        const double L = c->L[i];
        const double l1 = 1.5 * sqrt(L);
        const double st = -l1 * sqrt(fabs(sigma)) * ph;

        double g1[FUZZY_SETS], g2[FUZZY_SETS];
        const double lim = c->input_limit;
        const double x1 = clamp(sigma * c->scale_sigma, -lim, lim);
        const double x2 = clamp((st + c->P_prev[i]) * c->scale_dsigma, -lim, lim);
        memberships(c, x1, g1);
        memberships(c, x2, g2);
        /* The normaliser of the product memberships factorises. */
        for (int j = 0; j < FUZZY_SETS; ++j)
            for (int k = 0; k < FUZZY_SETS; ++k) {
                const double gjk = g1[j] * g2[k];
                c->rule_weights[i][FUZZY_SETS * j + k] = gjk;
                P += gjk * c->fuzzy_consequents[i][FUZZY_SETS * j + k];
            }

        const double v = st + c->w[i] + P;
        c->sigma[i] = sigma;
        c->phi[i] = ph;
        c->P[i] = P;
        out->sigma[i] = sigma;
        out->adaptive_gain[i] = L;
        out->fuzzy[i] = P;
        acc[i] = s->ddq_ref[i] - m->lambda * s->de[i] - cc + c->inv_psi[i] * v;
        dacc[i] = c->inv_psi[i] * (c->w[i] + P);
    }
    computed_torque(m, s, acc, dacc, out);
}

static void fastsmc_advance(ModelData *m, double h)
{
    FastsmcData *c = &m->fastsmc;
    if (h != c->cached_h) {
        c->cached_h = h;
        c->lp_keep = exp(-h / m->filter_tau);
        c->decay_step = exp(-c->beta * h);
    }
    const double keep = c->lp_keep;
    for (int i = 0; i < NDOF; ++i) {
        const double L = c->L[i];
        const double l2 = 1.1 * L;
        const double sw = l2 * c->phi[i]; /* switching term, = -w' */
        const double s = L - fabs(c->u_eq[i]) * c->inv_mu_beta0 - c->eps;
        c->w[i] -= h * sw;
        c->u_eq[i] = sw + keep * (c->u_eq[i] - sw);
        c->L[i] = clamp(L - h * (c->r0 + c->r[i]) * atan(s), c->L_min, c->L_max);
        /* eq. 21 read as a rate (r' = gamma |s|), not as printed (r = gamma |s|): see the header. */
        c->r[i] = fmin(c->r[i] + h * c->gamma * fabs(s), c->r_max);
        const double rate = h * c->delta * c->sigma[i];
        for (int k = 0; k < FUZZY_RULES; ++k)
            c->fuzzy_consequents[i][k] = clamp(c->fuzzy_consequents[i][k] - rate * c->rule_weights[i][k],
                                               -c->consequent_max, c->consequent_max);
        c->P_prev[i] = c->P[i];
    }
    c->decay *= c->decay_step;
}

/* h <= 2 / (r0 + r_max) (header comment); the same number as cycle_runner.laws. */
static double fastsmc_max_step(const Instance *inst)
{
    return 2.0 / (inst->d.m.fastsmc.r0 + inst->d.m.fastsmc.r_max);
}

const LawOps law_fastsmc = {
    .name = "fastsmc",
    .derive = fastsmc_derive,
    .command = fastsmc_command,
    .advance = fastsmc_advance,
    .max_step = fastsmc_max_step,
    .condition = "(r0 + r_max) h <= 2",
};
