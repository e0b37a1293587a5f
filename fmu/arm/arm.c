/* Serial arm of NDOF revolute joints: kinematics, Jacobian, inverse dynamics
 * (RNEA), forward dynamics (articulated-body algorithm), mass matrix, energies and
 * Cholesky solves. See arm.h for the
 * conventions. Everything is computed in the base frame: with few joints this
 * is as cheap as the body-frame recursion and far easier to check.
 *
 * References: Spong, Hutchinson, Vidyasagar, "Robot Modeling and Control"
 * (DH, Jacobian, Euler-Lagrange); Craig / Luh-Walker-Paul (Newton-Euler).
 */
#include "arm.h"

#include <math.h>

/* Fully unroll the short (3- and 6-element) loops of the forward dynamics, which the
 * plant runs 16 times a step per joint: at -O2 GCC keeps them as loops, and unrolled the
 * recursion takes ~20 % less time, with the same arithmetic (the same results, bit for bit). */
#if defined(__GNUC__) && __GNUC__ >= 8 && !defined(__clang__)
#define UNROLL _Pragma("GCC unroll 9")
#else
#define UNROLL
#endif

/* ---- small 3-vector helpers ---- */

static void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* y = R x, R the rotation block of a 4x4 transform. */
static void rotate(const double T[4][4], const double x[3], double y[3])
{
    int r;
    for (r = 0; r < 3; r++)
        y[r] = T[r][0] * x[0] + T[r][1] * x[1] + T[r][2] * x[2];
}

/* y = T x for a point x. */
static void transform_point(const double T[4][4], const double x[3], double y[3])
{
    rotate(T, x, y);
    y[0] += T[0][3];
    y[1] += T[1][3];
    y[2] += T[2][3];
}

/* Symmetric inertia tensor of link i from (Ixx Iyy Izz Ixy Ixz Iyz). */
static void inertia_tensor(const double v[6], double I[3][3])
{
    I[0][0] = v[0]; I[1][1] = v[1]; I[2][2] = v[2];
    I[0][1] = I[1][0] = v[3];
    I[0][2] = I[2][0] = v[4];
    I[1][2] = I[2][1] = v[5];
}

/* Inertia about the com in the base frame: I_0 = R I_i R^T, element (r, c) = R_r . (I_i R_c)
 * with R_r row r of the rotation block (symmetric: the upper triangle, mirrored). */
static void inertia_in_base(const double T[4][4], const double v[6], double I0[3][3])
{
    double P[3][3];
    int r, c;
    for (c = 0; c < 3; c++) {
        const double *x = T[c];
        P[c][0] = v[0] * x[0] + v[3] * x[1] + v[4] * x[2];
        P[c][1] = v[3] * x[0] + v[1] * x[1] + v[5] * x[2];
        P[c][2] = v[4] * x[0] + v[5] * x[1] + v[2] * x[2];
    }
    for (r = 0; r < 3; r++)
        for (c = r; c < 3; c++)
            I0[r][c] = I0[c][r] = T[r][0] * P[c][0] + T[r][1] * P[c][1] + T[r][2] * P[c][2];
}

static void mat3_vec(const double A[3][3], const double x[3], double y[3])
{
    int r;
    for (r = 0; r < 3; r++)
        y[r] = A[r][0] * x[0] + A[r][1] * x[1] + A[r][2] * x[2];
}

/* Axis z_{i-1} and origin o_{i-1} of the frame joint i turns about (base frame):
 * joint 1 turns about the base z axis through the base origin. */
static void joint_axis(const double T[NDOF][4][4], int i, double z[3], double o[3])
{
    if (i == 0) {
        z[0] = 0.0; z[1] = 0.0; z[2] = 1.0;
        o[0] = 0.0; o[1] = 0.0; o[2] = 0.0;
        return;
    }
    z[0] = T[i - 1][0][2]; z[1] = T[i - 1][1][2]; z[2] = T[i - 1][2][2];
    o[0] = T[i - 1][0][3]; o[1] = T[i - 1][1][3]; o[2] = T[i - 1][2][3];
}

/* ---- kinematics ---- */

/* One DH transform: T_i = Rz(theta) Tz(d) Tx(a) Rx(alpha), theta = q_i + offset_i:
 *   [ c  -s ca   s sa   a c ]
 *   [ s   c ca  -c sa   a s ]
 *   [ 0    sa     ca     d  ]                                              */
static void dh_transform(double a, double ca, double sa, double d, double theta, double A[4][4])
{
    const double c = cos(theta), s = sin(theta);
    A[0][0] = c;   A[0][1] = -s * ca; A[0][2] = s * sa;  A[0][3] = a * c;
    A[1][0] = s;   A[1][1] = c * ca;  A[1][2] = -c * sa; A[1][3] = a * s;
    A[2][0] = 0.0; A[2][1] = sa;      A[2][2] = ca;      A[2][3] = d;
    A[3][0] = 0.0; A[3][1] = 0.0;     A[3][2] = 0.0;     A[3][3] = 1.0;
}

void arm_prepare(ArmParams *arm)
{
    int i;
    for (i = 0; i < NDOF; i++) {
        arm->cos_alpha[i] = cos(arm->alpha[i]);
        arm->sin_alpha[i] = sin(arm->alpha[i]);
    }
}

/* ---- modified (Craig) DH, rewritten as the standard chain (see arm.h) ---- */

/* out = Rx(-alpha) p - (a, 0, 0). */
static void from_craig_point(double a, double alpha, const double p[3], double out[3])
{
    const double ca = cos(alpha), sa = sin(alpha);
    out[0] = p[0] - a;
    out[1] = ca * p[1] + sa * p[2];
    out[2] = -sa * p[1] + ca * p[2];
}

void arm_from_modified_dh(ArmParams *arm)
{
    int i, r, c, k;
    for (i = 0; i < NDOF; i++) {
        /* the next row's fixed part; frame n keeps Craig's frame n */
        const double a = i + 1 < NDOF ? arm->a[i + 1] : 0.0;
        const double alpha = i + 1 < NDOF ? arm->alpha[i + 1] : 0.0;
        const double ca = cos(alpha), sa = sin(alpha);
        const double Rx[3][3] = {{1.0, 0.0, 0.0}, {0.0, ca, -sa}, {0.0, sa, ca}};
        double I[3][3], RtI[3][3], I2[3][3], com[3];
        inertia_tensor(arm->inertia[i], I);
        for (r = 0; r < 3; r++)
            for (c = 0; c < 3; c++) {
                RtI[r][c] = 0.0;
                for (k = 0; k < 3; k++)
                    RtI[r][c] += Rx[k][r] * I[k][c];
            }
        for (r = 0; r < 3; r++)
            for (c = 0; c < 3; c++) {
                I2[r][c] = 0.0;
                for (k = 0; k < 3; k++)
                    I2[r][c] += RtI[r][k] * Rx[k][c];
            }
        arm->inertia[i][0] = I2[0][0]; arm->inertia[i][1] = I2[1][1]; arm->inertia[i][2] = I2[2][2];
        arm->inertia[i][3] = I2[0][1]; arm->inertia[i][4] = I2[0][2]; arm->inertia[i][5] = I2[1][2];
        from_craig_point(a, alpha, arm->com[i], com);
        for (k = 0; k < 3; k++)
            arm->com[i][k] = com[k];
    }
    /* row i takes the next row's a, alpha (Craig's first row is a = alpha = 0) */
    for (i = 0; i < NDOF; i++) {
        arm->a[i] = i + 1 < NDOF ? arm->a[i + 1] : 0.0;
        arm->alpha[i] = i + 1 < NDOF ? arm->alpha[i + 1] : 0.0;
    }
    arm_prepare(arm);
}

void arm_point_from_modified_dh(const ArmParams *arm, int link, const double p[3],
                                double out[3])
{
    from_craig_point(arm->a[link - 1], arm->alpha[link - 1], p, out);
}

/* T[i] = T[i-1] A_{i+1}(q_{i+1}), T[-1] = identity. */
void arm_forward_kinematics(const ArmParams *arm, const double q[NDOF],
                            double T[NDOF][4][4])
{
    int i, r, c;
    for (i = 0; i < NDOF; i++) {
        double A[4][4];
        dh_transform(arm->a[i], arm->cos_alpha[i], arm->sin_alpha[i], arm->d[i], q[i] + arm->offset[i], A);
        if (i == 0) {
            for (r = 0; r < 4; r++)
                for (c = 0; c < 4; c++)
                    T[0][r][c] = A[r][c];
            continue;
        }
        /* both are rigid transforms (bottom row 0 0 0 1): form the top 3 x 4 only */
        for (r = 0; r < 3; r++) {
            const double *P = T[i - 1][r];
            for (c = 0; c < 4; c++)
                T[i][r][c] = P[0] * A[0][c] + P[1] * A[1][c] + P[2] * A[2][c];
            T[i][r][3] += P[3];
        }
        T[i][3][0] = T[i][3][1] = T[i][3][2] = 0.0;
        T[i][3][3] = 1.0;
    }
}

/* x = T_link p. */
void arm_point_position(const ArmParams *arm, const double q[NDOF], int link,
                        const double p[3], double x[3])
{
    double T[NDOF][4][4];
    arm_forward_kinematics(arm, q, T);
    transform_point(T[link - 1], p, x);
}

/* Column j of a revolute joint: J_j = z_{j-1} x (x - o_{j-1}) for j <= link. */
static void point_jacobian_fk(const double T[NDOF][4][4], int link,
                              const double p[3], double J[3 * NDOF])
{
    double x[3], z[3], o[3], r[3], col[3];
    int j, k;
    transform_point(T[link - 1], p, x);
    for (j = 0; j < NDOF; j++) {
        if (j >= link) {
            J[0 * NDOF + j] = J[1 * NDOF + j] = J[2 * NDOF + j] = 0.0;
            continue;
        }
        joint_axis(T, j, z, o);
        for (k = 0; k < 3; k++)
            r[k] = x[k] - o[k];
        cross3(z, r, col);
        for (k = 0; k < 3; k++)
            J[k * NDOF + j] = col[k];
    }
}

void arm_point_jacobian(const ArmParams *arm, const double q[NDOF], int link,
                        const double p[3], double J[3 * NDOF])
{
    double T[NDOF][4][4];
    arm_forward_kinematics(arm, q, T);
    point_jacobian_fk(T, link, p, J);
}

/* ---- dynamics ---- */

/* Newton-Euler in the base frame (all vectors in frame 0).
 * Forward pass, link i turning about z_{i-1} through o_{i-1}:
 *   w_i   = w_{i-1} + z dq_i
 *   dw_i  = dw_{i-1} + z ddq_i + w_{i-1} x z dq_i
 *   a_i   = a_{i-1} + dw_i x (o_i - o_{i-1}) + w_i x (w_i x (o_i - o_{i-1}))   (origin o_i)
 *   ac_i  = a_i + dw_i x r_i + w_i x (w_i x r_i),   r_i = c_i - o_i           (com c_i)
 * with a_0 = -g_scale g, so gravity enters as a base acceleration.
 *   f_i = m_i ac_i,   n_i = I_i dw_i + w_i x I_i w_i   (about the com)
 * Backward pass, force F_i and moment N_i (about o_{i-1}) that link i-1 exerts on link i:
 *   F_i = f_i + F_{i+1}
 *   N_i = n_i + (c_i - o_{i-1}) x f_i + N_{i+1} + (o_i - o_{i-1}) x F_{i+1}
 *   tau_i = z_{i-1} . N_i                                                     */
void arm_rnea(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
              const double ddq[NDOF], double g_scale, double tau[NDOF])
{
    double T[NDOF][4][4];
    double f[NDOF][3], n[NDOF][3], c[NDOF][3];
    double w[3] = {0.0, 0.0, 0.0}, dw[3] = {0.0, 0.0, 0.0}, a[3];
    double F[3] = {0.0, 0.0, 0.0}, N[3] = {0.0, 0.0, 0.0};
    int i, k;

    arm_forward_kinematics(arm, q, T);
    for (k = 0; k < 3; k++)
        a[k] = -g_scale * arm->gravity[k];

    for (i = 0; i < NDOF; i++) {
        double z[3], o0[3], o1[3], l[3], r[3], t1[3], t2[3], wz[3];
        double I0[3][3], Iw[3], Idw[3];
        joint_axis(T, i, z, o0);
        for (k = 0; k < 3; k++)
            o1[k] = T[i][k][3];
        cross3(w, z, wz);
        for (k = 0; k < 3; k++) {
            w[k] += z[k] * dq[i];
            dw[k] += z[k] * ddq[i] + wz[k] * dq[i];
            l[k] = o1[k] - o0[k];
        }
        /* acceleration of the origin o_i */
        cross3(dw, l, t1);
        cross3(w, l, t2);
        cross3(w, t2, l);
        for (k = 0; k < 3; k++)
            a[k] += t1[k] + l[k];
        /* acceleration of the com and the inertial force */
        rotate(T[i], arm->com[i], r);
        cross3(dw, r, t1);
        cross3(w, r, t2);
        cross3(w, t2, l);
        for (k = 0; k < 3; k++) {
            f[i][k] = arm->mass[i] * (a[k] + t1[k] + l[k]);
            c[i][k] = o1[k] + r[k];
        }
        /* Euler's equation about the com */
        inertia_in_base(T[i], arm->inertia[i], I0);
        mat3_vec(I0, w, Iw);
        mat3_vec(I0, dw, Idw);
        cross3(w, Iw, t1);
        for (k = 0; k < 3; k++)
            n[i][k] = Idw[k] + t1[k];
    }

    for (i = NDOF - 1; i >= 0; i--) {
        double z[3], o0[3], l[3], r[3], t1[3], t2[3];
        joint_axis(T, i, z, o0);
        for (k = 0; k < 3; k++) {
            l[k] = T[i][k][3] - o0[k];
            r[k] = c[i][k] - o0[k];
        }
        cross3(l, F, t1);      /* F, N still hold link i+1's values */
        cross3(r, f[i], t2);
        for (k = 0; k < 3; k++) {
            N[k] += n[i][k] + t2[k] + t1[k];
            F[k] += f[i][k];
        }
        tau[i] = dot3(z, N);
    }
}

/* ---- forward dynamics: the articulated-body algorithm ---- */

/* Spatial vectors (Featherstone, "Rigid Body Dynamics Algorithms", 2008) in Plucker
 * coordinates at the base origin, all in the base frame, so no transform between link
 * frames is needed: a motion (w, v) has v the velocity of the body point that passes
 * through the base origin; a force (n, f) has n the moment about the base origin.
 * Elements 0-2 are the angular part, 3-5 the linear part. */

/* Motion cross product (w, v) x (w2, v2) = (w x w2, w x v2 + v x w2), the rate of a motion
 * vector fixed in a body moving with (w, v); force cross product (w, v) x* (n, f) =
 * (w x n + v x f, w x f): the ABA below writes both out with cross3. */

static inline double dot6(const double a[6], const double b[6])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5];
}

/* y = S x, S symmetric 3x3 stored as (xx, yy, zz, xy, xz, yz) like the link inertias. */
static inline void sym3_vec(const double S[6], const double x[3], double y[3])
{
    y[0] = S[0] * x[0] + S[3] * x[1] + S[4] * x[2];
    y[1] = S[3] * x[0] + S[1] * x[1] + S[5] * x[2];
    y[2] = S[4] * x[0] + S[5] * x[1] + S[2] * x[2];
}

/* A symmetric spatial (rigid or articulated-body) inertia [A B; B^T C], with A and C
 * symmetric and stored as in sym3_vec: 21 numbers. */
typedef struct {
    double A[6], B[3][3], C[6];
} SpatialInertia;

/* y = I x = (A x_w + B x_v, B^T x_w + C x_v). */
static inline void inertia_apply(const SpatialInertia *I, const double x[6], double y[6])
{
    int r;
    sym3_vec(I->A, x, y);
    sym3_vec(I->C, x + 3, y + 3);
    for (r = 0; r < 3; r++) {
        y[r] += I->B[r][0] * x[3] + I->B[r][1] * x[4] + I->B[r][2] * x[5];
        y[r + 3] += I->B[0][r] * x[0] + I->B[1][r] * x[1] + I->B[2][r] * x[2];
    }
}

/* The rigid spatial inertia of link i (the comment below) in the base frame, its frame T:
 * centre of mass c = T com_i, Ic = R I_i R^T. */
static void rigid_inertia(const ArmParams *arm, int i, const double T[4][4], SpatialInertia *I)
{
    const double m = arm->mass[i];
    double I0[3][3], c[3], mc[3], mcc;
    int k;
    transform_point(T, arm->com[i], c);
    inertia_in_base(T, arm->inertia[i], I0);
    for (k = 0; k < 3; k++)
        mc[k] = m * c[k];
    mcc = dot3(mc, c);
    I->A[0] = I0[0][0] + mcc - mc[0] * c[0]; I->A[1] = I0[1][1] + mcc - mc[1] * c[1];
    I->A[2] = I0[2][2] + mcc - mc[2] * c[2]; I->A[3] = I0[0][1] - mc[0] * c[1];
    I->A[4] = I0[0][2] - mc[0] * c[2];       I->A[5] = I0[1][2] - mc[1] * c[2];
    I->B[0][0] = 0.0;    I->B[0][1] = -mc[2]; I->B[0][2] = mc[1];
    I->B[1][0] = mc[2];  I->B[1][1] = 0.0;    I->B[1][2] = -mc[0];
    I->B[2][0] = -mc[1]; I->B[2][1] = mc[0];  I->B[2][2] = 0.0;
    I->C[0] = I->C[1] = I->C[2] = m;
    I->C[3] = I->C[4] = I->C[5] = 0.0;
}

/* Spatial inertia of a body of mass m, centre of mass c and rotational inertia Ic about
 * it (base frame), with [c] the cross-product matrix of c ([c] x = c x x):
 *   I = [ Ic + m [c][c]^T   m [c] ]      [c][c]^T = |c|^2 1 - c c^T
 *       [ m [c]^T           m 1   ]
 * so that I (w, v) = (Ic w + c x p, p), p = m (v + w x c), the body's momentum. */

/* Featherstone's articulated-body algorithm (ibid., table 7.1) in base coordinates.
 * Joint i has the motion subspace S_i = (z, o x z) (axis z through o).
 * Outward:  v_i = v_{i-1} + S_i dq_i,   c_i = v_i x S_i dq_i   (S_i turns with link i-1),
 *           IA_i = I_i,   pA_i = v_i x* I_i v_i - f_ext_i.
 * Inward:   U_i = IA_i S_i,   D_i = S_i . U_i + armature_i,   u_i = tau_i - S_i . pA_i,
 *           IA_{i-1} += IA_i - U_i U_i^T / D_i,
 *           pA_{i-1} += pA_i + (IA_i - U_i U_i^T / D_i) c_i + U_i u_i / D_i.
 * Outward:  a' = a_{i-1} + c_i,   ddq_i = (u_i - U_i . a') / D_i,   a_i = a' + S_i ddq_i,
 * with a_0 = (0, -g_scale g): gravity enters as an acceleration of the base. The D_i are
 * the pivots of a factorisation of M + diag(armature): all positive iff it is positive
 * definite.
 * Computed here with the c_i folded into the rigid bodies' bias forces: with a0_i =
 * a_0 + c_1 + ... + c_i (link i's acceleration were every ddq zero) and a_i = a0_i + da_i,
 * the same equations hold for da with c = 0, a_0 = 0 and pA_i = I_i a0_i + v_i x* I_i v_i
 * - f_ext_i (then u_i = tau_i - S_i . pA_i is the one above less U_i . a0_i): no IA c
 * product in the inward pass, a rigid body's I a0 (by momentum, as I v) instead.
 *
 * One pass per recursion, no stored transforms: the outward pass carries the frame of
 * link i-1 (R, o) and moves it by link i's DH row, R_i = R Rz(theta) Rx(alpha),
 * o_i = o + R (a cos theta, a sin theta, d); the rigid body's I_i v_i is its momentum
 * p = m (v + w x c) and (Ic w + c x p, p), without forming I_i times a vector. */
int arm_forward_dynamics(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
                         const double tau[NDOF], const double armature[NDOF], double g_scale,
                         int link, const double p[3], const double F[3], double ddq[NDOF])
{
    /* Link i's articulated inertia and bias force are at index i; the base, which would
     * receive link 1's, is left out. */
    SpatialInertia IA[NDOF];
    double pA[NDOF][6];
    double S[NDOF][6], U[NDOF][6], invD[NDOF], u[NDOF];
    double R[3][3] = {{1.0, 0.0, 0.0}, {0.0, 1.0, 0.0}, {0.0, 0.0, 1.0}}, o[3] = {0.0, 0.0, 0.0};
    double w[3] = {0.0, 0.0, 0.0}, vl[3] = {0.0, 0.0, 0.0}, a[6];
    int i, r, k;

    if (F && (link < 1 || link > NDOF))
        return -1;
    /* a: a0_i in the outward pass, da_i in the last */
    UNROLL
    for (k = 0; k < 3; k++) {
        a[k] = 0.0;
        a[k + 3] = -g_scale * arm->gravity[k];
    }
    for (i = 0; i < NDOF; i++) {
        const double th = q[i] + arm->offset[i], ct = cos(th), st = sin(th);
        const double ca = arm->cos_alpha[i], sa = arm->sin_alpha[i];
        const double qd = dq[i], m = arm->mass[i];
        const double *cl = arm->com[i];
        double *s = S[i], *h = pA[i];
        SpatialInertia *I = &IA[i];
        double ci[6], t[3], cb[3], mc[3], pl[3], ha[3], pa[3], P[3][3], mcc;

        /* S = (z, o x z), z the third column of R */
        s[0] = R[0][2]; s[1] = R[1][2]; s[2] = R[2][2];
        cross3(o, s, s + 3);
        /* c = v_{i-1} x S dq (= v_i x S dq): (w x z, w x (o x z) + v x z) dq */
        cross3(w, s, ci);
        cross3(w, s + 3, ci + 3);
        cross3(vl, s, t);
        UNROLL
        for (k = 0; k < 3; k++) {
            ci[k] *= qd;
            ci[k + 3] = (ci[k + 3] + t[k]) * qd;
            w[k] += s[k] * qd;
            vl[k] += s[k + 3] * qd;
            a[k] += ci[k];
            a[k + 3] += ci[k + 3];
        }
        /* frame i */
        UNROLL
        for (r = 0; r < 3; r++) {
            const double x = R[r][0] * ct + R[r][1] * st, y = R[r][1] * ct - R[r][0] * st;
            o[r] += arm->a[i] * x + arm->d[i] * R[r][2];
            R[r][0] = x;
            R[r][1] = ca * y + sa * R[r][2];
            R[r][2] = ca * R[r][2] - sa * y;
        }
        /* the link's centre of mass cb, rotational inertia Ic = R I R^T (into I->A) */
        UNROLL
        for (r = 0; r < 3; r++) {
            cb[r] = R[r][0] * cl[0] + R[r][1] * cl[1] + R[r][2] * cl[2] + o[r];
            mc[r] = m * cb[r];
            sym3_vec(arm->inertia[i], R[r], P[r]);
        }
        I->A[0] = dot3(P[0], R[0]); I->A[1] = dot3(P[1], R[1]); I->A[2] = dot3(P[2], R[2]);
        I->A[3] = dot3(P[0], R[1]); I->A[4] = dot3(P[0], R[2]); I->A[5] = dot3(P[1], R[2]);
        /* bias force v x* I v: momentum pl = m v + w x (m c), angular Ic w + c x pl */
        cross3(w, mc, pl);
        UNROLL
        for (k = 0; k < 3; k++)
            pl[k] += m * vl[k];
        sym3_vec(I->A, w, ha);
        cross3(cb, pl, t);
        UNROLL
        for (k = 0; k < 3; k++)
            ha[k] += t[k];
        cross3(w, ha, h);
        cross3(vl, pl, t);
        UNROLL
        for (k = 0; k < 3; k++)
            h[k] += t[k];
        cross3(w, pl, h + 3);
        /* plus I a0 = (Ic dw0 + c x pa, pa), pa = m a0_lin + dw0 x (m c) */
        cross3(a, mc, pa);
        UNROLL
        for (k = 0; k < 3; k++)
            pa[k] += m * a[k + 3];
        sym3_vec(I->A, a, ha);
        cross3(cb, pa, t);
        UNROLL
        for (k = 0; k < 3; k++) {
            h[k] += ha[k] + t[k];
            h[k + 3] += pa[k];
        }
        /* the spatial inertia: A = Ic + m (|c|^2 1 - c c^T), B = m [c], C = m 1 */
        mcc = dot3(mc, cb);
        I->A[0] += mcc - mc[0] * cb[0]; I->A[1] += mcc - mc[1] * cb[1]; I->A[2] += mcc - mc[2] * cb[2];
        I->A[3] -= mc[0] * cb[1]; I->A[4] -= mc[0] * cb[2]; I->A[5] -= mc[1] * cb[2];
        I->B[0][0] = 0.0;    I->B[0][1] = -mc[2]; I->B[0][2] = mc[1];
        I->B[1][0] = mc[2];  I->B[1][1] = 0.0;    I->B[1][2] = -mc[0];
        I->B[2][0] = -mc[1]; I->B[2][1] = mc[0];  I->B[2][2] = 0.0;
        I->C[0] = I->C[1] = I->C[2] = m;
        I->C[3] = I->C[4] = I->C[5] = 0.0;
        if (F && i == link - 1) {
            /* the force F at x is the spatial force (x x F, F) */
            double x[3], n[3];
            UNROLL
            for (r = 0; r < 3; r++)
                x[r] = R[r][0] * p[0] + R[r][1] * p[1] + R[r][2] * p[2] + o[r];
            cross3(x, F, n);
            UNROLL
            for (k = 0; k < 3; k++) {
                h[k] -= n[k];
                h[k + 3] -= F[k];
            }
        }
    }

    for (i = NDOF - 1; i >= 0; i--) {
        const SpatialInertia *Ia = &IA[i];
        const double *s = S[i];
        double *Ui = U[i], D, inv;
        sym3_vec(Ia->A, s, Ui);
        sym3_vec(Ia->C, s + 3, Ui + 3);
        UNROLL
        for (r = 0; r < 3; r++) {
            Ui[r] += Ia->B[r][0] * s[3] + Ia->B[r][1] * s[4] + Ia->B[r][2] * s[5];
            Ui[r + 3] += Ia->B[0][r] * s[0] + Ia->B[1][r] * s[1] + Ia->B[2][r] * s[2];
        }
        D = dot6(s, Ui) + (armature ? armature[i] : 0.0);
        u[i] = tau[i] - dot6(s, pA[i]);
        if (!(D > 0.0) || !isfinite(D))
            return -1;
        inv = 1.0 / D;
        invD[i] = inv;
        if (i > 0) {
            /* the parent feels IA - U U^T / D through joint i, and its bias */
            SpatialInertia *Ip = &IA[i - 1];
            const double g = u[i] * inv;
            double Us[6];
            UNROLL
            for (k = 0; k < 6; k++) {
                pA[i - 1][k] += pA[i][k] + Ui[k] * g;
                Us[k] = Ui[k] * inv;
            }
            Ip->A[0] += Ia->A[0] - Us[0] * Ui[0]; Ip->A[1] += Ia->A[1] - Us[1] * Ui[1];
            Ip->A[2] += Ia->A[2] - Us[2] * Ui[2]; Ip->A[3] += Ia->A[3] - Us[0] * Ui[1];
            Ip->A[4] += Ia->A[4] - Us[0] * Ui[2]; Ip->A[5] += Ia->A[5] - Us[1] * Ui[2];
            Ip->C[0] += Ia->C[0] - Us[3] * Ui[3]; Ip->C[1] += Ia->C[1] - Us[4] * Ui[4];
            Ip->C[2] += Ia->C[2] - Us[5] * Ui[5]; Ip->C[3] += Ia->C[3] - Us[3] * Ui[4];
            Ip->C[4] += Ia->C[4] - Us[3] * Ui[5]; Ip->C[5] += Ia->C[5] - Us[4] * Ui[5];
            UNROLL
            for (r = 0; r < 3; r++)
                UNROLL
                for (k = 0; k < 3; k++)
                    Ip->B[r][k] += Ia->B[r][k] - Us[r] * Ui[k + 3];
        }
    }

    UNROLL
    for (k = 0; k < 6; k++)
        a[k] = 0.0;
    for (i = 0; i < NDOF; i++) {
        ddq[i] = (u[i] - dot6(U[i], a)) * invD[i];
        UNROLL
        for (k = 0; k < 6; k++)
            a[k] += S[i][k] * ddq[i];
    }
    return 0;
}

/* M(q) by the composite-rigid-body algorithm (Featherstone 2008, table 6.2) in base
 * coordinates, as the ABA above: link i's rigid spatial inertia I_i (rigid_inertia), the
 * composite IC_i = I_i + IC_{i+1} of links i..n, then with F = IC_i S_i
 *   M_ii = S_i . F,   M_ji = M_ij = S_j . F   (j < i),
 * O(NDOF^2) and one forward-kinematics pass. Independent of the RNEA, which the tests use
 * to cross-check. */
void arm_mass_matrix(const ArmParams *arm, const double q[NDOF],
                     double M[NDOF * NDOF])
{
    double T[NDOF][4][4], S[NDOF][6];
    SpatialInertia IC;
    int i, j, k;

    arm_forward_kinematics(arm, q, T);
    for (i = 0; i < NDOF; i++) {
        double o[3];
        joint_axis(T, i, S[i], o);
        cross3(o, S[i], S[i] + 3);
    }
    for (i = NDOF - 1; i >= 0; i--) {
        SpatialInertia I;
        double F[6];
        rigid_inertia(arm, i, T[i], &I);
        if (i == NDOF - 1) {
            IC = I;
        } else {
            for (k = 0; k < 6; k++) {
                IC.A[k] += I.A[k];
                IC.C[k] += I.C[k];
            }
            for (j = 0; j < 3; j++)
                for (k = 0; k < 3; k++)
                    IC.B[j][k] += I.B[j][k];
        }
        inertia_apply(&IC, S[i], F);
        for (j = 0; j <= i; j++)
            M[j * NDOF + i] = M[i * NDOF + j] = dot6(S[j], F);
    }
}

/* G(q) = rnea(q, 0, 0, g_scale = 1). */
void arm_gravity(const ArmParams *arm, const double q[NDOF], double G[NDOF])
{
    double zero[NDOF];
    int i;
    for (i = 0; i < NDOF; i++)
        zero[i] = 0.0;
    arm_rnea(arm, q, zero, zero, 1.0, G);
}

/* C(q, dq) dq = rnea(q, dq, 0, g_scale = 0). */
void arm_coriolis(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
                  double c[NDOF])
{
    double zero[NDOF];
    int i;
    for (i = 0; i < NDOF; i++)
        zero[i] = 0.0;
    arm_rnea(arm, q, dq, zero, 0.0, c);
}

/* T = 1/2 dq^T M(q) dq. */
double arm_kinetic_energy(const ArmParams *arm, const double q[NDOF], const double dq[NDOF])
{
    double M[NDOF * NDOF], e = 0.0;
    int i, j;
    arm_mass_matrix(arm, q, M);
    for (i = 0; i < NDOF; i++)
        for (j = 0; j < NDOF; j++)
            e += dq[i] * M[i * NDOF + j] * dq[j];
    return 0.5 * e;
}

/* V = -sum_i m_i g . c_i(q), with c_i the com of link i in the base frame. */
double arm_potential_energy(const ArmParams *arm, const double q[NDOF])
{
    double T[NDOF][4][4], c[3], e = 0.0;
    int i;
    arm_forward_kinematics(arm, q, T);
    for (i = 0; i < NDOF; i++) {
        transform_point(T[i], arm->com[i], c);
        e -= arm->mass[i] * dot3(arm->gravity, c);
    }
    return e;
}

/* Per link, with the spatial velocity (w, v) at the base origin (as in the ABA):
 * w_i = w_{i-1} + z dq_i,  v_i = v_{i-1} + (o x z) dq_i,  com velocity v_ci = v_i + w_i x c_i;
 * T += 1/2 (m_i |v_ci|^2 + w_b . I_i w_b), w_b = R_i^T w_i (link frame);  V -= m_i g . c_i. */
void arm_energies(const ArmParams *arm, const double q[NDOF], const double dq[NDOF],
                  double *kinetic, double *potential)
{
    double T[NDOF][4][4];
    double w[3] = {0.0, 0.0, 0.0}, v[3] = {0.0, 0.0, 0.0};
    double ek = 0.0, ep = 0.0;
    int i, k;
    arm_forward_kinematics(arm, q, T);
    for (i = 0; i < NDOF; i++) {
        double z[3], o[3], oz[3], c[3], vc[3], wb[3], Iw[3];
        joint_axis(T, i, z, o);
        cross3(o, z, oz);
        for (k = 0; k < 3; k++) {
            w[k] += z[k] * dq[i];
            v[k] += oz[k] * dq[i];
        }
        transform_point(T[i], arm->com[i], c);
        cross3(w, c, vc);
        for (k = 0; k < 3; k++) {
            vc[k] += v[k];
            wb[k] = T[i][0][k] * w[0] + T[i][1][k] * w[1] + T[i][2][k] * w[2];
        }
        sym3_vec(arm->inertia[i], wb, Iw);
        ek += arm->mass[i] * dot3(vc, vc) + dot3(wb, Iw);
        ep -= arm->mass[i] * dot3(arm->gravity, c);
    }
    *kinetic = 0.5 * ek;
    *potential = ep;
}

/* ---- linear algebra ---- */

/* Cholesky-Banachiewicz, row by row:
 *   L_jj = sqrt(A_jj - sum_k<j L_jk^2),  L_ij = (A_ij - sum_k<j L_ik L_jk) / L_jj.
 * A non-positive (or NaN) pivot means A is not SPD. */
int arm_cholesky(double A[NDOF * NDOF], int n)
{
    int i, j, k;
    if (n < 1 || n > NDOF)
        return -1;
    for (i = 0; i < n; i++)
        for (j = 0; j <= i; j++) {
            double s = A[i * n + j];
            for (k = 0; k < j; k++)
                s -= A[i * n + k] * A[j * n + k];
            if (i == j) {
                if (!(s > 0.0))
                    return -1;
                A[i * n + i] = sqrt(s);
            } else {
                A[i * n + j] = s / A[j * n + j];
            }
        }
    return 0;
}

/* Forward substitution L y = b, then back substitution L^T x = y. */
void arm_cholesky_solve(const double L[NDOF * NDOF], int n, double b[NDOF])
{
    int i, k;
    if (n < 1 || n > NDOF)
        return;
    for (i = 0; i < n; i++) {
        double s = b[i];
        for (k = 0; k < i; k++)
            s -= L[i * n + k] * b[k];
        b[i] = s / L[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (k = i + 1; k < n; k++)
            s -= L[k * n + i] * b[k];
        b[i] = s / L[i * n + i];
    }
}
