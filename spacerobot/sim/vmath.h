/* Four-lane exp, log and sincos for the engine's closed loop: the NFTSM law's powers and the
 * chain's cos/sin of the joint angles, four values per call.
 *
 * With SR_LIBMVEC (setup.py defines it when a probe compiles and links against glibc's vector math library,
 * libmvec, on an AVX2 build) the primitives are libmvec's 4-lane AVX2 functions _ZGVdN4v_exp, _ZGVdN4v_log and
 * _ZGVdN4vvv_sincos: one call for four values, within a few ulp of scalar libm (glibc documents <= 4 ulp;
 * tests/test_vmath.py measures <= 1 ulp on a sweep of arguments, and the same special values: log 0 = -inf,
 * log of a negative = NaN, exp(-inf) = 0, exp(+inf) = +inf, NaN stays NaN; sincos of +-inf = NaN).  Each lane's
 * result depends on that lane's argument alone (the vector algorithm is the same in every lane, and libmvec's
 * out-of-range fallback is per lane), so a value is the same number whichever lane and call computes it: the
 * plant's pose and the planner's cos/sin may be mixed (ee_range_row vs sr_planned_ee_speed_n).  libmvec picks
 * its code by the CPU's features at load time (AVX2 + FMA here; an SSE4 pair of calls without them), as libm's
 * own ifuncs do (__sincos_fma, __ieee754_log_fma): on one machine a run gives the same bits every time.
 *
 * Without it every primitive is a loop over the lanes with scalar libm (exp, log, cos, sin), the engine's
 * results before libmvec bit for bit; the callers are the same code either way. */
#ifndef SR_VMATH_H
#define SR_VMATH_H

#include <math.h>

/* Four doubles in one vector (GCC/Clang vector extension: AVX2 with -mavx2, else the compiler's narrower code),
 * for loops that the compiler does not vectorize by itself; every lane does IEEE double operations, so a lane's
 * result is the scalar code's bit for bit (-ffp-contract=off: no fused multiply-add). */
typedef double sr_v4d __attribute__((vector_size(4 * sizeof(double))));
typedef long long sr_v4i __attribute__((vector_size(4 * sizeof(long long)))); /* sr_v4d comparisons: 0 or -1 */

/* Every function that takes or returns an sr_v4d by value (here and in engine.c) is static inline, so no such
 * call crosses an ABI boundary; setup.py builds with -Wno-psabi, the compiler's note that a 32-byte vector is
 * passed differently without AVX not concerning this code. */

#ifndef SR_LIBMVEC
#define SR_LIBMVEC 0
#endif

#if SR_LIBMVEC
#include <immintrin.h>

/* glibc libmvec, x86-64 vector ABI 'd' (AVX2, 4 lanes): exp, log, and sincos with a vector of sin pointers and
 * one of cos pointers (the 'vvv' variant GCC's OpenMP SIMD calls) */
__m256d _ZGVdN4v_exp(__m256d x);
__m256d _ZGVdN4v_log(__m256d x);
void _ZGVdN4vvv_sincos(__m256d x, __m256i sin_ptrs, __m256i cos_ptrs);

/* exp of each lane */
static inline sr_v4d sr_exp4(sr_v4d x) { return (sr_v4d)_ZGVdN4v_exp((__m256d)x); }

/* natural logarithm of each lane */
static inline sr_v4d sr_log4(sr_v4d x) { return (sr_v4d)_ZGVdN4v_log((__m256d)x); }

/* sin and cos of each lane [rad] */
static inline void sr_sincos4(sr_v4d x, sr_v4d *s, sr_v4d *c)
{
    double sv[4], cv[4];
    const sr_v4i sp = {(long long)&sv[0], (long long)&sv[1], (long long)&sv[2], (long long)&sv[3]};
    const sr_v4i cp = {(long long)&cv[0], (long long)&cv[1], (long long)&cv[2], (long long)&cv[3]};
    _ZGVdN4vvv_sincos((__m256d)x, (__m256i)sp, (__m256i)cp);
    __builtin_memcpy(s, sv, sizeof sv);
    __builtin_memcpy(c, cv, sizeof cv);
}
#else
static inline sr_v4d sr_exp4(sr_v4d x) { return (sr_v4d){exp(x[0]), exp(x[1]), exp(x[2]), exp(x[3])}; }

static inline sr_v4d sr_log4(sr_v4d x) { return (sr_v4d){log(x[0]), log(x[1]), log(x[2]), log(x[3])}; }

static inline void sr_sincos4(sr_v4d x, sr_v4d *s, sr_v4d *c)
{
    for (int l = 0; l < 4; ++l) {
        (*c)[l] = cos(x[l]);
        (*s)[l] = sin(x[l]);
    }
}
#endif

/* y[k] = exp(x[k]) (op 0) or log(x[k]) (op 1) for k < n, four a call; the idle lanes of the last call take 0
 * (exp) or 1 (log), whose results are dropped.  x and y may be the same array. */
static inline void sr_exp_log_n(int op, const double *x, double *y, int n)
{
    for (int k = 0; k < n; k += 4) {
        sr_v4d v = op ? (sr_v4d){1.0, 1.0, 1.0, 1.0} : (sr_v4d){0.0, 0.0, 0.0, 0.0};
        for (int l = 0; l < 4 && k + l < n; ++l) v[l] = x[k + l];
        const sr_v4d r = op ? sr_log4(v) : sr_exp4(v);
        for (int l = 0; l < 4 && k + l < n; ++l) y[k + l] = r[l];
    }
}

/* y = exp(x), elementwise over n values (sr_exp_log_n). */
static inline void sr_exp_n(const double *x, double *y, int n) { sr_exp_log_n(0, x, y, n); }

/* y = log(x), elementwise over n values (sr_exp_log_n). */
static inline void sr_log_n(const double *x, double *y, int n) { sr_exp_log_n(1, x, y, n); }

/* s[k] = sin(th[k]), c[k] = cos(th[k]) for k < n [rad], four a call (idle lanes take 0). */
static inline void sr_sincos_n(const double *th, double *s, double *c, int n)
{
    for (int k = 0; k < n; k += 4) {
        sr_v4d v = {0.0, 0.0, 0.0, 0.0}, sv, cv;
        for (int l = 0; l < 4 && k + l < n; ++l) v[l] = th[k + l];
        sr_sincos4(v, &sv, &cv);
        for (int l = 0; l < 4 && k + l < n; ++l) {
            s[k + l] = sv[l];
            c[k + l] = cv[l];
        }
    }
}

#endif
