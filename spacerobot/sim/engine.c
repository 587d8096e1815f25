/* Compiled closed loop; see engine.h.  Equation numbers refer to docs/theory.md. */
#include <math.h>
#include <string.h>

#include "engine.h"
#include "vmath.h"

#define SR_CAT_(a, b) a##b
#define SR_CAT(a, b) SR_CAT_(a, b)

/* sgn(x) in {-1, 0, 1}; NaN stays NaN, so a broken state is never hidden as zero. */
static inline double sgn(double x) { return isnan(x) ? x : (double)((x > 0) - (x < 0)); }

/* sat(x) = clamp(x, -1, 1); NaN stays NaN. */
static inline double sat1(double x) { return x > 1.0 ? 1.0 : (x < -1.0 ? -1.0 : x); }

/* max(a, b) that propagates NaN (fmax would drop it). */
static inline double max_nan(double a, double b) { return (a > b || isnan(a)) ? a : b; }

/* ------------------------------------------------------------ the law's powers
 * x^y = exp(y ln x) for the NFTSM law's |e|^(g1-1), |ed|^(g2-1), |s|^r1 and |s|^r2 (theory.md eqs. (23),
 * (30)): one log and one exp per power are cheaper than libm's pow (which carries ln x in double-double),
 * and |s|^r1, |s|^r2 share one logarithm.  The controller takes the logs and exps of all joints four a
 * call (sr_log_n, sr_exp_n, vmath.h).  The price is the rounding of y ln x, about 2^-53 |y ln x|, which
 * carries into the result, and exp's and log's own (libmvec's within 1-2 ulp of libm's): a relative
 * difference to pow below (|y ln x| + 2) 2^-52 (about 20 ulp at the paper case's |s| ~ 1e-6;
 * tests/test_law_pow.py holds it for libm and libmvec).  Zero, NaN and infinity behave as pow for y > 0: ln 0 = -inf gives
 * exp(-inf) = 0, NaN stays NaN, exp(+inf) = +inf. */

/* In place, lx[k] = exp(y lx[k]) for k < n: the powers x^y of the bases whose logarithms are lx, with the
 * exponent y = y1 for k < m, y = y2 beyond (the controller's two exponents of one call). */
static inline void law_pow_from_log_n(double *lx, int m, double y1, int n, double y2)
{
    for (int k = 0; k < n; ++k) lx[k] = (k < m ? y1 : y2) * lx[k];
    sr_exp_n(lx, lx, n);
}

/* x^y elementwise for x >= 0 (or NaN), y > 0 (see above), as the controller computes it. */
void sr_law_pow(const double *x, double y, double *out, long n)
{
    for (long k = 0; k < n; k += 4) {
        const int m = n - k < 4 ? (int)(n - k) : 4;
        sr_log_n(x + k, out + k, m);
        law_pow_from_log_n(out + k, m, y, m, y);
    }
}

/* The primitives of vmath.h over n values (tests): op 0 y = exp(x), 1 y = log(x), 2 y = sin(x), y2 = cos(x). */
void sr_vmath(int op, const double *x, double *y, double *y2, long n)
{
    for (long k = 0; k < n; k += 4) {
        const int m = n - k < 4 ? (int)(n - k) : 4;
        if (op == 2)
            sr_sincos_n(x + k, y + k, y2 + k, m);
        else
            sr_exp_log_n(op, x + k, y + k, m);
    }
}

#ifndef SR_LIBMVEC_TRIED
#define SR_LIBMVEC_TRIED 0
#endif
int sr_libmvec(void) { return SR_LIBMVEC ? 1 : SR_LIBMVEC_TRIED ? 0 : -1; }

#ifdef __AVX2__
int sr_avx2_build(void) { return 1; }
#else
int sr_avx2_build(void) { return 0; }
#endif

/* ----------------------------------------------------------- trigonometry
 * Kernels take sc = [cos th0, sin th0, ..., cos th3, sin th3].  sc is computed
 * with sr_sincos_n (vmath.h) at each step's start point; RK4 stage points differ from it by
 * small increments d, for which sc is rotated by cos d, sin d from their Taylor
 * series (|d| <= 0.05 rad: truncation < 3e-20, below rounding). */
#define SMALL_ANGLE 0.05

/* cos d, sin d of small increments (|d| <= SMALL_ANGLE), four lanes at once, from their Taylor series:
 * cos d = sum (-1)^k d^2k / (2k)!,  sin d = sum (-1)^k d^(2k+1) / (2k+1)!,  k <= 4 (Horner).  No branch, so
 * rotate_cos_sin takes a chain's angles four a vector. */
static inline void increment_series4(sr_v4d d, sr_v4d *c, sr_v4d *s)
{
    static const double C2 = -1.0 / 2.0, C4 = 1.0 / 24.0, C6 = -1.0 / 720.0, C8 = 1.0 / 40320.0;
    static const double S3 = -1.0 / 6.0, S5 = 1.0 / 120.0, S7 = -1.0 / 5040.0, S9 = 1.0 / 362880.0;
    const sr_v4d d2 = d * d;
    *c = 1.0 + d2 * (C2 + d2 * (C4 + d2 * (C6 + d2 * C8)));
    *s = d * (1.0 + d2 * (S3 + d2 * (S5 + d2 * (S7 + d2 * S9))));
}

/* The series of one increment: increment_series4's lane 0 (one copy of the series, the same numbers). */
static inline void increment_series(double d, double *c, double *s)
{
    sr_v4d cv, sv;
    increment_series4((sr_v4d){d, d, d, d}, &cv, &sv);
    *c = cv[0];
    *s = sv[0];
}

/* cos d, sin d of an increment: the series for |d| <= SMALL_ANGLE (and NaN), libm beyond. */
static inline void increment_cos_sin(double d, double *c, double *s)
{
    if (fabs(d) > SMALL_ANGLE) {
        *c = cos(d);
        *s = sin(d);
        return;
    }
    increment_series(d, c, s);
}

/* In-place Cholesky A = L L^T of an n x n row-major SPD matrix (lower part);
 * the diagonal is stored inverted, 1 / L_jj, so solves multiply instead of divide. */
static inline void chol_factor(double *A, int n)
{
#pragma GCC unroll 6
    for (int j = 0; j < n; ++j) {
        double d = A[j * n + j];
#pragma GCC unroll 6
        for (int k = 0; k < j; ++k) d -= A[j * n + k] * A[j * n + k];
        const double inv = 1.0 / sqrt(d);
        A[j * n + j] = inv;
#pragma GCC unroll 6
        for (int i = j + 1; i < n; ++i) {
            double s = A[i * n + j];
#pragma GCC unroll 6
            for (int k = 0; k < j; ++k) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s * inv;
        }
    }
}

/* The diagonal of a mass matrix's translational block: rows 0 and 1 of D are [m, 0, ...] and
 * [0, m, ...] (m the total mass), so L_00 = L_11 = 1 / sqrt(m) in D = L L^T.  A run keeps one
 * per model and reuses 1 / sqrt(m) for as long as D[0] equals m (m = NaN: none yet). */
typedef struct {
    double m, inv_sqrt_m; /* chol_factor_mass */
    double m_ldl, inv_m;  /* ldl_factor_mass: D_00 = D_11 = m are its first two pivots (0: none yet) */
} mass_diag_t;

/* chol_factor of a mass matrix (or its base block), the same numbers bit for bit: when rows 0, 1
 * have the structure of mass_diag_t, the first two pivots 1 / sqrt(d) are md's (d = A_00 = m at j = 0,
 * d = A_11 - L_10^2 = m - 0 at j = 1), which takes two square roots and divisions off the
 * factorization's critical path.  Any other matrix is factored as chol_factor does. */
static inline void chol_factor_mass(double *A, int n, mass_diag_t *md)
{
    const int fast = A[0] > 0.0 && A[n] == 0.0 && A[n + 1] == A[0];
    if (fast && A[0] != md->m) {
        md->m = A[0];
        md->inv_sqrt_m = 1.0 / sqrt(A[0]);
    }
#pragma GCC unroll 6
    for (int j = 0; j < n; ++j) {
        double d = A[j * n + j];
#pragma GCC unroll 6
        for (int k = 0; k < j; ++k) d -= A[j * n + k] * A[j * n + k];
        const double inv = fast && j < 2 ? md->inv_sqrt_m : 1.0 / sqrt(d);
        A[j * n + j] = inv;
#pragma GCC unroll 6
        for (int i = j + 1; i < n; ++i) {
            double s = A[i * n + j];
#pragma GCC unroll 6
            for (int k = 0; k < j; ++k) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s * inv;
        }
    }
}

/* Solve L L^T x = b in place (b overwritten by x), L from chol_factor. */
static inline void chol_solve(const double *L, int n, double *b)
{
#pragma GCC unroll 6
    for (int i = 0; i < n; ++i) {
        double s = b[i];
#pragma GCC unroll 6
        for (int k = 0; k < i; ++k) s -= L[i * n + k] * b[k];
        b[i] = s * L[i * n + i];
    }
#pragma GCC unroll 6
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i];
#pragma GCC unroll 6
        for (int k = i + 1; k < n; ++k) s -= L[k * n + i] * b[k];
        b[i] = s * L[i * n + i];
    }
}

/* Columns j0..n-1 of ldl_factor_mass (columns < j0 done); j0 a constant at each call, so the loops unroll. */
static inline void ldl_columns(double *A, int n, double *d, int j0)
{
#pragma GCC unroll 16
    for (int j = j0; j < n; ++j) {
        double w[16];
        double dj = A[j * n + j];
#pragma GCC unroll 16
        for (int k = 0; k < j; ++k) {
            w[k] = A[j * n + k] * d[k];
            dj -= A[j * n + k] * w[k];
        }
        const double inv = 1.0 / dj;
        d[j] = dj;
        A[j * n + j] = inv;
#pragma GCC unroll 16
        for (int i = j + 1; i < n; ++i) {
            double s = A[i * n + j];
#pragma GCC unroll 16
            for (int k = 0; k < j; ++k) s -= A[i * n + k] * w[k];
            A[i * n + j] = s * inv;
        }
    }
}

/* In-place LDL^T factorization A = L diag(d) L^T of an n x n row-major SPD mass matrix, L unit lower
 * triangular: no square root on the pivots' serial chain (chol_factor_mass has one per pivot).  On exit the
 * strict lower part holds L, the diagonal holds 1 / d_j and d[] the pivots d_j.  Column j:
 *   w_k = L_jk d_k (k < j),  d_j = A_jj - sum_k L_jk w_k,  L_ij = (A_ij - sum_k L_ik w_k) / d_j  (i > j).
 * With the translational structure of mass_diag_t (rows 0, 1 = [m, 0, ...], [0, m, ...]) the first two
 * pivots are m exactly (d_1 = m - L_10 w_0 = m - 0), and 1 / m is md's. */
static inline void ldl_factor_mass(double *A, int n, double *d, mass_diag_t *md)
{
    const int fast = A[0] > 0.0 && A[n] == 0.0 && A[n + 1] == A[0];
    if (!fast) {
        ldl_columns(A, n, d, 0);
        return;
    }
    if (A[0] != md->m_ldl) {
        md->m_ldl = A[0];
        md->inv_m = 1.0 / A[0];
    }
    /* columns 0 and 1 without their zero products: L_i0 = A_i0 / m; column 1's w_0 = L_10 d_0 = 0, so
     * d_1 = A_11 = m and L_i1 = A_i1 / m: the general loop's numbers (A_i1 - L_i0 0 = A_i1 for a finite L_i0
     * up to the sign of a zero A_i1; a NaN L_i0 makes row i's later columns and every solve NaN either way) */
    const double inv = md->inv_m;
    d[0] = d[1] = A[0];
    A[0] = A[n + 1] = inv;
#pragma GCC unroll 16
    for (int i = 1; i < n; ++i) A[i * n] *= inv;
#pragma GCC unroll 16
    for (int i = 2; i < n; ++i) A[i * n + 1] *= inv;
    ldl_columns(A, n, d, 2);
}

/* Solve L diag(d) L^T x = b in place from ldl_factor_mass (diagonal of L: 1 / d). */
static inline void ldl_solve(const double *L, int n, double *b)
{
#pragma GCC unroll 16
    for (int i = 0; i < n; ++i) {
        double s = b[i];
#pragma GCC unroll 16
        for (int k = 0; k < i; ++k) s -= L[i * n + k] * b[k];
        b[i] = s;
    }
#pragma GCC unroll 16
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i] * L[i * n + i];
#pragma GCC unroll 16
        for (int k = i + 1; k < n; ++k) s -= L[k * n + i] * b[k];
        b[i] = s;
    }
}

/* In-place LU factorization with partial pivoting of an n x n row-major matrix
 * (the KKT systems of the capture planner, n <= SR_MAX_NJ + 3).  Returns 0, or
 * -1 if a pivot is exactly zero (then the solve yields non-finite values). */
static int lu_factor(double *A, int n, int *piv)
{
    int bad = 0;
    for (int j = 0; j < n; ++j) {
        int p = j;
        for (int i = j + 1; i < n; ++i)
            if (fabs(A[i * n + j]) > fabs(A[p * n + j])) p = i;
        piv[j] = p;
        if (p != j)
            for (int k = 0; k < n; ++k) { double t = A[j * n + k]; A[j * n + k] = A[p * n + k]; A[p * n + k] = t; }
        if (A[j * n + j] == 0.0) { bad = -1; continue; }
        for (int i = j + 1; i < n; ++i) {
            double f = A[i * n + j] / A[j * n + j];
            A[i * n + j] = f;
            for (int k = j + 1; k < n; ++k) A[i * n + k] -= f * A[j * n + k];
        }
    }
    return bad;
}

/* Solve A x = b in place from lu_factor's output. */
static void lu_solve(const double *LU, int n, const int *piv, double *b)
{
    for (int j = 0; j < n; ++j)
        if (piv[j] != j) { double t = b[j]; b[j] = b[piv[j]]; b[piv[j]] = t; }
    for (int i = 0; i < n; ++i)
        for (int k = 0; k < i; ++k) b[i] -= LU[i * n + k] * b[k];
    for (int i = n - 1; i >= 0; --i) {
        for (int k = i + 1; k < n; ++k) b[i] -= LU[i * n + k] * b[k];
        b[i] /= LU[i * n + i];
    }
}

/* Smallest eigenvalue and its unit eigenvector of a symmetric k x k matrix M (row-major, k <= 6): cyclic
 * Jacobi rotations, A' = P^T A P, Numerical Recipes' tan rule (the capture planners' row-normalised
 * A_n A_n^T: 3 x 3 planar, 6 x 6 spatial). */
static void sym_min_eig(int k, const double *M, double *lmin, double *e)
{
    double a[6][6], V[6][6];
    for (int i = 0; i < k; ++i)
        for (int j = 0; j < k; ++j) { a[i][j] = M[i * k + j]; V[i][j] = i == j ? 1.0 : 0.0; }
    for (int sweep = 0; sweep < 50; ++sweep) {
        double off = 0.0, diag = 0.0;
        for (int i = 0; i < k; ++i) {
            diag += a[i][i] * a[i][i];
            for (int j = i + 1; j < k; ++j) off += a[i][j] * a[i][j];
        }
        if (!(off > 1e-34 * diag)) break;
        for (int p = 0; p < k - 1; ++p)
            for (int q = p + 1; q < k; ++q) {
                if (a[p][q] == 0.0) continue;
                double theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                double t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double cs = 1.0 / sqrt(t * t + 1.0), sn = t * cs;
                for (int r = 0; r < k; ++r) {
                    double arp = a[r][p], arq = a[r][q];
                    a[r][p] = cs * arp - sn * arq;
                    a[r][q] = sn * arp + cs * arq;
                }
                for (int r = 0; r < k; ++r) {
                    double apr = a[p][r], aqr = a[q][r];
                    a[p][r] = cs * apr - sn * aqr;
                    a[q][r] = sn * apr + cs * aqr;
                }
                for (int r = 0; r < k; ++r) {
                    double vrp = V[r][p], vrq = V[r][q];
                    V[r][p] = cs * vrp - sn * vrq;
                    V[r][q] = sn * vrp + cs * vrq;
                }
            }
    }
    int m = 0;
    for (int i = 1; i < k; ++i)
        if (a[i][i] < a[m][m]) m = i;
    *lmin = a[m][m];
    for (int r = 0; r < k; ++r) e[r] = V[r][m];
}

/* s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = min(t / T_c, 1), and its time derivatives (theory.md eq. (52));
 * sd = sdd = 0 at and after T_c. */
static inline void quintic_blend(double t, double T_c, double *s, double *sd, double *sdd)
{
    double tau = t / T_c;
    *sd = *sdd = 0.0;
    if (tau >= 1.0) {
        tau = 1.0;
    } else {
        *sd = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / T_c;
        *sdd = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * tau * tau) / (T_c * T_c);
    }
    *s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
}

/* The 3-D target and closing path (theory.md eq. (71), eq. (52) in 3-D): R(t) = exp(t [w_t]x) R_t0,
 * p_g = c0 + v_t t + R(t) r_g, pd_g = v_t + w_t x R r_g, pdd_g = w_t x (w_t x R r_g); p_d = p_g + (1 - s) d0,
 * pd_d = pd_g - sd d0, pdd_d = pdd_g - sdd d0 with the quintic s(t / T_c) of capture_path. */
static void capture_path3(const sr_case_t *c, double t, double pd[3], double vd[3], double ad[3])
{
    const double *w = c->cap_w;
    double wt[3] = {t * w[0], t * w[1], t * w[2]}, E[3][3], R[3][3], r[3], wr[3], wwr[3];
    const double a = sqrt(wt[0] * wt[0] + wt[1] * wt[1] + wt[2] * wt[2]);
    const double W[3][3] = {{0.0, -wt[2], wt[1]}, {wt[2], 0.0, -wt[0]}, {-wt[1], wt[0], 0.0}};
    double c1, c2; /* Rodrigues: exp([a]x) = I + sin a / a [a]x + (1 - cos a) / a^2 [a]x^2 */
    if (a < 1e-8) {
        c1 = 1.0;
        c2 = 0.5;
    } else {
        c1 = sin(a) / a;
        c2 = (1.0 - cos(a)) / (a * a);
    }
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            double ww = 0.0;
            for (int k = 0; k < 3; ++k) ww += W[i][k] * W[k][j];
            E[i][j] = (i == j ? 1.0 : 0.0) + c1 * W[i][j] + c2 * ww;
        }
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            double v = 0.0;
            for (int k = 0; k < 3; ++k) v += E[i][k] * c->cap_Rt0[3 * k + j];
            R[i][j] = v;
        }
    for (int i = 0; i < 3; ++i) r[i] = R[i][0] * c->cap_rg[0] + R[i][1] * c->cap_rg[1] + R[i][2] * c->cap_rg[2];
    wr[0] = w[1] * r[2] - w[2] * r[1], wr[1] = w[2] * r[0] - w[0] * r[2], wr[2] = w[0] * r[1] - w[1] * r[0];
    wwr[0] = w[1] * wr[2] - w[2] * wr[1], wwr[1] = w[2] * wr[0] - w[0] * wr[2], wwr[2] = w[0] * wr[1] - w[1] * wr[0];
    double s, sd, sdd;
    quintic_blend(t, c->capture_time, &s, &sd, &sdd);
    for (int i = 0; i < 3; ++i) {
        pd[i] = c->cap_c0[i] + t * c->cap_v[i] + r[i] + (1.0 - s) * c->cap_d0[i];
        vd[i] = c->cap_v[i] + wr[i] - sd * c->cap_d0[i];
        ad[i] = wwr[i] - sdd * c->cap_d0[i];
    }
}

/* Closing path of the capture planner (docs/theory.md eqs. (51)-(52)):
 * p_g = c0 + v_t t + R(w t) r_g, p_d = p_g + (1 - s) d0, s = 10 tau^3 - 15 tau^4 + 6 tau^5,
 * tau = min(t / T_c, 1); writes p_d, pd_d, pdd_d. */
static void capture_path(const sr_case_t *c, const double d0[2], double t, double pd[2], double vd[2],
                         double ad[2])
{
    const double a = c->target_spin * t, ca = cos(a), sa = sin(a), w = c->target_spin;
    const double rx = ca * c->target_rg[0] - sa * c->target_rg[1], ry = sa * c->target_rg[0] + ca * c->target_rg[1];
    double s, sd, sdd;
    quintic_blend(t, c->capture_time, &s, &sd, &sdd);
    pd[0] = c->target_c0[0] + c->target_v[0] * t + rx + (1.0 - s) * d0[0];
    pd[1] = c->target_c0[1] + c->target_v[1] * t + ry + (1.0 - s) * d0[1];
    vd[0] = c->target_v[0] - w * ry - sd * d0[0];
    vd[1] = c->target_v[1] + w * rx - sd * d0[1];
    ad[0] = -w * w * rx - sdd * d0[0];
    ad[1] = -w * w * ry - sdd * d0[1];
}

/* lambda^2 = lambda_max^2 (1 - s/s0)^2 for s < s0, else 0, and d(lambda^2)/ds (docs/theory.md eq. (54)). */
static void capture_damping(const sr_case_t *c, double sigma, double *lam2, double *dlam2)
{
    *lam2 = *dlam2 = 0.0;
    if (!(sigma < c->damping_threshold)) return;
    const double r = 1.0 - sigma / c->damping_threshold, l2 = c->damping_max * c->damping_max;
    *lam2 = l2 * r * r;
    *dlam2 = -2.0 * l2 * r / c->damping_threshold;
}

/* Classical RK4 tableau, as spacerobot/sim/rk4.py. */
static const double RK4_C[4] = {0.0, 0.5, 0.5, 1.0};
static const double RK4_W[4] = {1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0};

/* First bad entry of an n-vector: non-finite, or |v| > limit when limit > 0.
 * Fills *f (channel, index, value) and returns 1; 0 if all entries are good. */
static int check_channel(int channel, const double *v, int n, double limit, sr_fault_t *f)
{
    for (int i = 0; i < n; ++i) {
        if (!isfinite(v[i]) || (limit > 0.0 && fabs(v[i]) > limit)) {
            f->channel = channel;
            f->index = i;
            f->value = v[i];
            return 1;
        }
    }
    return 0;
}

/* acc + v_0 + ... + v_{n-1}: the one-sum screen of the divergence checks.  A sum of finite entries is
 * finite unless it overflows; an infinite or NaN entry makes it infinite or NaN.  So a finite screen over
 * some channels proves every entry of them finite, and a non-finite one (a bad entry, or good entries
 * whose sum overflows) sends the caller to check_channel's per-entry scan, which names the first bad
 * entry (channel, index, value) or finds none. */
static inline double screen_sum(double acc, const double *v, int n)
{
    for (int i = 0; i < n; ++i) acc += v[i];
    return acc;
}

/* check_channel(channel, v, n, limit, f) for limit > 0, from one comparison per entry: !(|v_i| <= limit)
 * holds exactly when v_i is NaN, infinite or beyond the limit.  The scan runs only on a hit. */
static inline int check_channel_limited(int channel, const double *v, int n, double limit, sr_fault_t *f)
{
    int bad = 0;
    for (int i = 0; i < n; ++i) bad |= !(fabs(v[i]) <= limit);
    return bad ? check_channel(channel, v, n, limit, f) : 0;
}


/* ------------------------------------------------------------- Lie group
 * The spatial base (docs/theory.md §10.1): q = [r0, quat (x, y, z, w) scalar last, th], v = [v_b, w_b (both
 * base frame), dth]; the same maps as spacerobot/model/spatial_robot.py (integrate, se3_exp,
 * motion_cross), operation for operation. */

/* out = ad_x y for twists [lin; ang]: [w_x x v_y + v_x x w_y; w_x x w_y]. */
static void motion_cross(const double x[6], const double y[6], double out[6])
{
    const double *vx = x, *wx = x + 3, *vy = y, *wy = y + 3;
    out[0] = (wx[1] * vy[2] - wx[2] * vy[1]) + (vx[1] * wy[2] - vx[2] * wy[1]);
    out[1] = (wx[2] * vy[0] - wx[0] * vy[2]) + (vx[2] * wy[0] - vx[0] * wy[2]);
    out[2] = (wx[0] * vy[1] - wx[1] * vy[0]) + (vx[0] * wy[1] - vx[1] * wy[0]);
    out[3] = wx[1] * wy[2] - wx[2] * wy[1];
    out[4] = wx[2] * wy[0] - wx[0] * wy[2];
    out[5] = wx[0] * wy[1] - wx[1] * wy[0];
}

/* out = integrate(q, dv) (SpatialRobot.integrate with dt = 1): the base pose composed with exp of the
 * body twist (u, w) = dv[0:6], i.e. r0 += R(quat) V(w) u, quat = quat (x) (sin(a/2) w/a, cos(a/2)),
 * renormalised, with V = I + (1 - cos a)/a^2 [w]x + (a - sin a)/a^3 [w]x^2, a = |w|; th += dv[6:]. */
static void lie_integrate(const double *q, const double *dv, int nj, double *out)
{
    const double *u = dv, *w = dv + 3, *qv = q + 3;
    const double a = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double c1, c2, half;
    if (a < 1e-6) { /* series, error < a^4 */
        c1 = 0.5 - a * a / 24.0;
        c2 = 1.0 / 6.0 - a * a / 120.0;
        half = 0.5 - a * a / 48.0;
    } else {
        c1 = (1.0 - cos(a)) / (a * a);
        c2 = (a - sin(a)) / (a * a * a);
        half = sin(a / 2) / a;
    }
    const double W[3][3] = {{0.0, -w[2], w[1]}, {w[2], 0.0, -w[0]}, {-w[1], w[0], 0.0}};
    double V[3][3], p[3], R[3][3], dq[4];
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            double ww = 0.0;
            for (int k = 0; k < 3; ++k) ww += W[i][k] * W[k][j];
            V[i][j] = (i == j ? 1.0 : 0.0) + c1 * W[i][j] + c2 * ww;
        }
    for (int i = 0; i < 3; ++i) p[i] = V[i][0] * u[0] + V[i][1] * u[1] + V[i][2] * u[2];
    dq[0] = half * w[0], dq[1] = half * w[1], dq[2] = half * w[2], dq[3] = cos(a / 2);
    {   /* R(quat), quat = (x, y, z, w) */
        const double x = qv[0], y = qv[1], z = qv[2], s = qv[3];
        R[0][0] = 1 - 2 * (y * y + z * z), R[0][1] = 2 * (x * y - s * z), R[0][2] = 2 * (x * z + s * y);
        R[1][0] = 2 * (x * y + s * z), R[1][1] = 1 - 2 * (x * x + z * z), R[1][2] = 2 * (y * z - s * x);
        R[2][0] = 2 * (x * z - s * y), R[2][1] = 2 * (y * z + s * x), R[2][2] = 1 - 2 * (x * x + y * y);
    }
    for (int i = 0; i < 3; ++i) out[i] = q[i] + (R[i][0] * p[0] + R[i][1] * p[1] + R[i][2] * p[2]);
    /* Hamilton product quat (x) dq, scalar last: [a_w b_v + b_w a_v + a_v x b_v, a_w b_w - a_v . b_v] */
    const double aw = qv[3], bw = dq[3];
    double qn[4];
    qn[0] = aw * dq[0] + bw * qv[0] + (qv[1] * dq[2] - qv[2] * dq[1]);
    qn[1] = aw * dq[1] + bw * qv[1] + (qv[2] * dq[0] - qv[0] * dq[2]);
    qn[2] = aw * dq[2] + bw * qv[2] + (qv[0] * dq[1] - qv[1] * dq[0]);
    qn[3] = aw * bw - (qv[0] * dq[0] + qv[1] * dq[1] + qv[2] * dq[2]);
    const double nrm = sqrt(qn[0] * qn[0] + qn[1] * qn[1] + qn[2] * qn[2] + qn[3] * qn[3]);
    for (int i = 0; i < 4; ++i) out[3 + i] = qn[i] / nrm;
    for (int i = 0; i < nj; ++i) out[7 + i] = q[7 + i] + dv[6 + i];
}

/* ------------------------------------------------------- one engine per n */
/* KERNEL(name) is the generated kernel of the chain being instantiated, e.g. sr3_mass_bias_sc.
 * Chains up to SR_MAX_LINKS (generated/sr_kernel_table.h; `make derive N_MAX=...`) are built;
 * each instance is listed once in the table of engines below. */
#define KERNEL(name) SR_CAT(SR_CAT(sr, SR_CHAIN_N), SR_CAT(_, name))
#define ENGINE_ENTRY(n) {sr_run_n##n, sr_capture_eval_n##n, sr_control_law_n##n, sr_planned_ee_speed_n##n, \
                        sr_plant_run_n##n, sr_bench_mass_bias_n##n, sr_rns_eval_n##n}
/* A spatial chain's engine (no planned end-effector speed in the spatial engine). */
#define SPATIAL_ENTRY(n) {sr_run_ns##n, sr_capture_eval_ns##n, sr_control_law_ns##n, NULL, sr_plant_run_ns##n, \
                          sr_bench_mass_bias_ns##n, sr_rns_eval_ns##n}

/* The entry points of one chain length (signatures of engine_chain.h). */
typedef struct {
    long (*run)(const sr_case_t *, const double *, const double *, sr_record_t *, sr_fault_t *);
    int (*capture_eval)(const sr_case_t *, const double *, double, const double *, double *, double *, double *);
    void (*control_law)(const sr_case_t *, const double *, const double *, const double *, const double *,
                        const double *, const double *, double *, double *);
    void (*planned_ee_speed)(const double *, long, const double *, long, const double *, const double *, double *,
                             double *);
    void (*plant_run)(const double *, const double *, const double *, double, long, double *);
    double (*bench_mass_bias)(const double *, const double *, const double *, long);
    void (*rns_eval)(const sr_case_t *, const double *, double *, double *);
} engine_entry_t;

#define SR_SPATIAL 0

#include "sr1_kernels.h"
#define SR_CHAIN_N 1
#include "engine_chain.h"
#undef SR_CHAIN_N
#if SR_MAX_LINKS >= 2
#include "sr2_kernels.h"
#define SR_CHAIN_N 2
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 3
#include "sr3_kernels.h"
#define SR_CHAIN_N 3
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 4
#include "sr4_kernels.h"
#define SR_CHAIN_N 4
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 5
#include "sr5_kernels.h"
#define SR_CHAIN_N 5
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 6
#include "sr6_kernels.h"
#define SR_CHAIN_N 6
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 7
#include "sr7_kernels.h"
#define SR_CHAIN_N 7
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 8
#include "sr8_kernels.h"
#define SR_CHAIN_N 8
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 9
#include "sr9_kernels.h"
#define SR_CHAIN_N 9
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SR_MAX_LINKS >= 10
#include "sr10_kernels.h"
#define SR_CHAIN_N 10
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#undef SR_SPATIAL
#undef KERNEL
#if SR_MAX_LINKS > 10
#error "engine.c instantiates chains up to 10 links; extend the list"
#endif

/* The spatial chains (docs/theory.md §10), n = 1..SS_MAX_JOINTS (generated/ss_kernel_table.h).  Their kernels are
 * compiled once, into spacerobot.model._spatial_kernels; the engine calls them through that module's table
 * ss_kernel_set(n), handed over at import (sr_use_spatial_kernels), so KERNEL(name) is the table's entry. */
static const ss_kernel_set_t *SS_SETS[SS_MAX_JOINTS + 1]; /* SS_SETS[n]: the set of n joints; NULL until handed over */
#define SR_SPATIAL 1
#define KERNEL(name) (SS_SETS[SR_CHAIN_N]->name)
#include "ss1_kernels.h"
_Static_assert(SS1_NP == 22 + 31 * 1 && SS1_NP <= SR_CASE_NP, "ss1: parameter count of derive/spatial.py");
#define SR_CHAIN_N 1
#include "engine_chain.h"
#undef SR_CHAIN_N
#if SS_MAX_JOINTS >= 2
#include "ss2_kernels.h"
_Static_assert(SS2_NP == 22 + 31 * 2 && SS2_NP <= SR_CASE_NP, "ss2: parameter count of derive/spatial.py");
#define SR_CHAIN_N 2
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 3
#include "ss3_kernels.h"
_Static_assert(SS3_NP == 22 + 31 * 3 && SS3_NP <= SR_CASE_NP, "ss3: parameter count of derive/spatial.py");
#define SR_CHAIN_N 3
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 4
#include "ss4_kernels.h"
_Static_assert(SS4_NP == 22 + 31 * 4 && SS4_NP <= SR_CASE_NP, "ss4: parameter count of derive/spatial.py");
#define SR_CHAIN_N 4
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 5
#include "ss5_kernels.h"
_Static_assert(SS5_NP == 22 + 31 * 5 && SS5_NP <= SR_CASE_NP, "ss5: parameter count of derive/spatial.py");
#define SR_CHAIN_N 5
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 6
#include "ss6_kernels.h"
_Static_assert(SS6_NP == 22 + 31 * 6 && SS6_NP <= SR_CASE_NP, "ss6: parameter count of derive/spatial.py");
#define SR_CHAIN_N 6
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 7
#include "ss7_kernels.h"
_Static_assert(SS7_NP == 22 + 31 * 7 && SS7_NP <= SR_CASE_NP, "ss7: parameter count of derive/spatial.py");
#define SR_CHAIN_N 7
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 8
#include "ss8_kernels.h"
_Static_assert(SS8_NP == 22 + 31 * 8 && SS8_NP <= SR_CASE_NP, "ss8: parameter count of derive/spatial.py");
#define SR_CHAIN_N 8
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 9
#include "ss9_kernels.h"
_Static_assert(SS9_NP == 22 + 31 * 9 && SS9_NP <= SR_CASE_NP, "ss9: parameter count of derive/spatial.py");
#define SR_CHAIN_N 9
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#if SS_MAX_JOINTS >= 10
#include "ss10_kernels.h"
_Static_assert(SS10_NP == 22 + 31 * 10 && SS10_NP <= SR_CASE_NP, "ss10: parameter count of derive/spatial.py");
#define SR_CHAIN_N 10
#include "engine_chain.h"
#undef SR_CHAIN_N
#endif
#undef SR_SPATIAL
#undef KERNEL
#if SS_MAX_JOINTS > 10
#error "engine.c instantiates spatial chains up to 10 joints; extend the list"
#endif

/* ENGINES[n - 1]: the engine of an n-link chain. */
static const engine_entry_t ENGINES[SR_MAX_LINKS] = {
    ENGINE_ENTRY(1),
#if SR_MAX_LINKS >= 2
    ENGINE_ENTRY(2),
#endif
#if SR_MAX_LINKS >= 3
    ENGINE_ENTRY(3),
#endif
#if SR_MAX_LINKS >= 4
    ENGINE_ENTRY(4),
#endif
#if SR_MAX_LINKS >= 5
    ENGINE_ENTRY(5),
#endif
#if SR_MAX_LINKS >= 6
    ENGINE_ENTRY(6),
#endif
#if SR_MAX_LINKS >= 7
    ENGINE_ENTRY(7),
#endif
#if SR_MAX_LINKS >= 8
    ENGINE_ENTRY(8),
#endif
#if SR_MAX_LINKS >= 9
    ENGINE_ENTRY(9),
#endif
#if SR_MAX_LINKS >= 10
    ENGINE_ENTRY(10),
#endif
};
/* SPATIAL_ENGINES[n - 1]: the engine of an n-joint spatial chain. */
static const engine_entry_t SPATIAL_ENGINES[SS_MAX_JOINTS] = {
    SPATIAL_ENTRY(1),
#if SS_MAX_JOINTS >= 2
    SPATIAL_ENTRY(2),
#endif
#if SS_MAX_JOINTS >= 3
    SPATIAL_ENTRY(3),
#endif
#if SS_MAX_JOINTS >= 4
    SPATIAL_ENTRY(4),
#endif
#if SS_MAX_JOINTS >= 5
    SPATIAL_ENTRY(5),
#endif
#if SS_MAX_JOINTS >= 6
    SPATIAL_ENTRY(6),
#endif
#if SS_MAX_JOINTS >= 7
    SPATIAL_ENTRY(7),
#endif
#if SS_MAX_JOINTS >= 8
    SPATIAL_ENTRY(8),
#endif
#if SS_MAX_JOINTS >= 9
    SPATIAL_ENTRY(9),
#endif
#if SS_MAX_JOINTS >= 10
    SPATIAL_ENTRY(10),
#endif
};
#undef SPATIAL_ENTRY
#undef ENGINE_ENTRY

/* ---------------------------------------------------------------- dispatch */
int sr_supported_links(int n_links) { return n_links >= 1 && n_links <= SR_MAX_LINKS; }

int sr_supported(int spatial, int n_joints)
{
    return spatial ? n_joints >= 1 && n_joints <= SS_MAX_JOINTS && SS_SETS[n_joints] != NULL
                   : sr_supported_links(n_joints);
}

int sr_use_spatial_kernels(const ss_kernel_set_t *(*lookup)(int n))
{
    const ss_kernel_set_t *sets[SS_MAX_JOINTS + 1] = {NULL};
    for (int n = 1; n <= SS_MAX_JOINTS; ++n) { /* the sizes this engine was compiled for (derive/spatial.py) */
        const ss_kernel_set_t *k = lookup(n);
        if (!k || k->n != n || k->nq != 7 + n || k->nv != 6 + n || k->np != 22 + 31 * n) return -1;
        sets[n] = k;
    }
    for (int n = 1; n <= SS_MAX_JOINTS; ++n) SS_SETS[n] = sets[n];
    return 0;
}

static const engine_entry_t *engine_of(int spatial, int n_joints)
{
    if (!sr_supported(spatial, n_joints)) return NULL;
    return spatial ? &SPATIAL_ENGINES[n_joints - 1] : &ENGINES[n_joints - 1];
}

static const engine_entry_t *engine_for(int n_links) { return engine_of(0, n_links); }

long sr_run(const sr_case_t *c, const double *q0, const double *qd0, sr_record_t *rec, sr_fault_t *fault)
{
    const engine_entry_t *e = engine_of(c->spatial, c->n_links);
    if (!e) {
        fault->channel = SR_CH_NONE;
        return -1;
    }
    return e->run(c, q0, qd0, rec, fault);
}

int sr_capture_eval(const sr_case_t *c, const double *q0, double t, const double *z, double *zdot, double *qdd,
                    double *info)
{
    const engine_entry_t *e = engine_of(c->spatial, c->n_links);
    return e && e->capture_eval ? e->capture_eval(c, q0, t, z, zdot, qdd, info) : -1;
}

int sr_control_law(const sr_case_t *c, const double *q, const double *qd, const double *q_md, const double *qd_md,
                   const double *qdd_md, const double *dhat, double *u, double *dhat_next)
{
    const engine_entry_t *e = engine_of(c->spatial, c->n_links);
    if (!e) return -1;
    e->control_law(c, q, qd, q_md, qd_md, qdd_md, dhat, u, dhat_next);
    return 0;
}

int sr_planned_ee_speed(int n_links, const double *p, long n, const double *q_b, long q_b_stride,
                        const double *q_md, const double *qd_md, double *speed, double *range)
{
    const engine_entry_t *e = engine_for(n_links);
    if (!e) return -1;
    e->planned_ee_speed(p, n, q_b, q_b_stride, q_md, qd_md, speed, range);
    return 0;
}

int sr_plant_run(int n_links, const double *p, const double *x0, const double *tau, double h, long n_steps,
                 double *x_final)
{
    const engine_entry_t *e = engine_for(n_links);
    if (!e) return -1;
    e->plant_run(p, x0, tau, h, n_steps, x_final);
    return 0;
}

double sr_bench_mass_bias(int n_links, const double *q0, const double *qd, const double *p, long n)
{
    const engine_entry_t *e = engine_for(n_links);
    return e ? e->bench_mass_bias(q0, qd, p, n) : 0.0;
}

int sr_rns_eval(const sr_case_t *c, const double *q_md, double *qd_md, double *qdd_md)
{
    const engine_entry_t *e = engine_of(c->spatial, c->n_links);
    if (!e || c->capture) return -1;
    e->rns_eval(c, q_md, qd_md, qdd_md);
    return 0;
}

int sr_spatial_plant_run(int n_joints, const double *p, const double *x0, const double *tau, double h, long n_steps,
                         double *x_final)
{
    const engine_entry_t *e = engine_of(1, n_joints);
    if (!e) return -1;
    e->plant_run(p, x0, tau, h, n_steps, x_final);
    return 0;
}
