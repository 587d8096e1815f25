# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The reductions of :func:`spacerobot.study.metrics.summarize` in one C pass over a planar run's records.

Private: :func:`spacerobot.study.metrics.summarize` calls :func:`reductions`
and falls back to its NumPy expressions when this returns ``None`` (a
non-finite value anywhere in the rows it reads).  Every sum is taken in
NumPy's order, so the numbers are NumPy's bit for bit (tests/test_summary_c.py
holds the two paths together on every case of the tests): a sum down the rows
of an ``(m, n)`` array is sequential, row after row, for ``n >= 2``; for
``n = 1`` NumPy reduces a contiguous column, which it sums pairwise
(:c:func:`pairwise_sum`, NumPy's ``pairwise_sum`` of ``loops_utils.h``).
The GIL is released for the pass.
"""
import numpy as np

from libc.math cimport fabs, isfinite
from libc.stdlib cimport free, malloc

DEF PW_BLOCKSIZE = 128


cdef double pairwise_sum(const double *a, Py_ssize_t n) noexcept nogil:
    """NumPy's pairwise summation of ``a[0:n]`` (numpy/_core/src/umath/loops_utils.h.src)."""
    cdef Py_ssize_t i, n2
    cdef double res
    cdef double r[8]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n <= PW_BLOCKSIZE:
        for i in range(8):
            r[i] = a[i]
        i = 8
        while i < n - (n % 8):
            r[0] += a[i + 0]
            r[1] += a[i + 1]
            r[2] += a[i + 2]
            r[3] += a[i + 3]
            r[4] += a[i + 4]
            r[5] += a[i + 5]
            r[6] += a[i + 6]
            r[7] += a[i + 7]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while i < n:
            res += a[i]
            i += 1
        return res
    n2 = n / 2
    n2 -= n2 % 8
    return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2)


cdef inline double amax(double m, double x) noexcept nogil:
    return x if x > m else m


def reductions(const double[:] t, const double[:, ::1] q, const double[:, ::1] q_md, const double[:, ::1] qdd_md,
               const double[:, ::1] u, const double[:, ::1] tau, const double[:, :] momentum,
               const double[:] energy, const double[:] joint_work, const double[:] u_max,
               double inside_from, int window):
    """The reductions of one run's rows (see :func:`spacerobot.study.metrics.summarize`).

    Parameters
    ----------
    t : ndarray, shape (m,), [s]
    q : ndarray, shape (m, 3 + n), C-contiguous (as ``q_md``, ``qdd_md``, ``u``, ``tau``; else ``ValueError``)
        Plant coordinates; the joint error is ``e = q[:, 3:] - q_md`` [rad].
    q_md, qdd_md, u, tau : ndarray, shape (m, n)
    momentum : ndarray, shape (m, 3)
    energy, joint_work : ndarray, shape (m,), [J]
    u_max : ndarray, shape (n,), [N m]
    inside_from : float, [s]
        Rows with ``t >= inside_from`` are inside the window (``t_s`` less
        its tolerance); held rows are inside with ``t < t[-1]``.
    window : int
        Compute the window sums (the window is not empty).

    Returns
    -------
    dict or None
        Arrays of shape (n,) (``max_abs_e``, ``peak_u``, ``peak_tau``,
        ``max_abs_qdd``, ``saturated`` (counts), and with ``window``:
        ``iae``, ``ise``, ``max_abs_e_inside``, ``energy_u``,
        ``energy_tau``, ``flips`` (counts), ``variation``),
        ``momentum_drift`` (3,), the floats ``attitude`` and
        ``energy_residual``; ``None`` when any value read is not finite.
    """
    cdef Py_ssize_t m = t.shape[0], n = q_md.shape[1], k, j, prev
    cdef Py_ssize_t cnt_in = 0, cnt_held = 0, cnt_pairs = 0  # set per joint below; GCC cannot see it
    if m == 0 or q.shape[0] != m or q.shape[1] != 3 + n or qdd_md.shape[1] != n or u.shape[1] != n \
            or tau.shape[1] != n or momentum.shape[1] != 3 or u_max.shape[0] != n or q_md.shape[0] != m \
            or qdd_md.shape[0] != m or u.shape[0] != m or tau.shape[0] != m or momentum.shape[0] != m \
            or energy.shape[0] != m or joint_work.shape[0] != m:
        raise ValueError("reductions: inconsistent shapes")
    out = {name: np.zeros(n) for name in ("max_abs_e", "peak_u", "peak_tau", "max_abs_qdd", "saturated", "iae",
                                           "ise", "max_abs_e_inside", "energy_u", "energy_tau", "flips", "variation")}
    cdef double[::1] max_e = out["max_abs_e"], peak_u = out["peak_u"]
    cdef double[::1] peak_tau = out["peak_tau"], max_qdd = out["max_abs_qdd"], sat = out["saturated"]
    cdef double[::1] iae = out["iae"], ise = out["ise"], max_in = out["max_abs_e_inside"]
    cdef double[::1] en_u = out["energy_u"], en_tau = out["energy_tau"], flips = out["flips"]
    cdef double[::1] var = out["variation"]
    drift_arr = np.zeros(3)
    cdef double[::1] drift = drift_arr
    cdef double att = 0.0, eres = 0.0, x, e, ep, dt, T = t[m - 1], a0, a1, a2, ae, uk, tk, bound
    # one joint's accumulators (a_*), kept in registers: the joints are the outer loop, the rows the inner one,
    # so each accumulator still takes its rows in order k = 0, 1, ... (the same sums, bit for bit)
    cdef double a_e, a_u, a_tau, a_qdd, a_sat, a_iae, a_ise, a_in, a_eu, a_et, a_flips, a_var
    cdef int bad = 0, in_k, held_k, held_prev
    cdef double *buf = NULL
    cdef double *b_iae
    cdef double *b_ise
    cdef double *b_eu
    cdef double *b_et
    cdef double *b_var
    cdef int pairwise = n == 1 and window
    if pairwise:  # n = 1: NumPy sums the column pairwise, so keep the terms
        buf = <double *>malloc(5 * m * sizeof(double))
        if buf == NULL:
            raise MemoryError()
    b_iae, b_ise, b_eu, b_et, b_var = buf, buf + m, buf + 2 * m, buf + 3 * m, buf + 4 * m
    with nogil:
        a0, a1, a2 = momentum[0, 0], momentum[0, 1], momentum[0, 2]
        for k in range(m):  # the rows' own channels
            if not isfinite(t[k]) or not isfinite(energy[k]) or not isfinite(joint_work[k]):
                bad = 1
            x = fabs(q[k, 2] - q[0, 2])
            bad |= not isfinite(x)
            att = amax(att, x)
            x = fabs(momentum[k, 0] - a0)
            bad |= not isfinite(x)
            drift[0] = amax(drift[0], x)
            x = fabs(momentum[k, 1] - a1)
            bad |= not isfinite(x)
            drift[1] = amax(drift[1], x)
            x = fabs(momentum[k, 2] - a2)
            bad |= not isfinite(x)
            drift[2] = amax(drift[2], x)
            x = fabs(energy[k] - energy[0] - joint_work[k])
            eres = amax(eres, x)
        for j in range(n):  # then each joint's, over the rows
            a_e = a_u = a_tau = a_qdd = a_sat = 0.0
            a_iae = a_ise = a_in = a_eu = a_et = a_flips = a_var = 0.0
            bound = u_max[j]
            prev = -1
            held_prev = 0
            cnt_in = cnt_held = cnt_pairs = 0
            for k in range(m):
                e = q[k, 3 + j] - q_md[k, j]
                uk, tk = u[k, j], tau[k, j]
                if not isfinite(e) or not isfinite(uk) or not isfinite(tk) or not isfinite(qdd_md[k, j]):
                    bad = 1
                ae = fabs(e)
                a_e = amax(a_e, ae)
                a_u = amax(a_u, fabs(uk))
                a_tau = amax(a_tau, fabs(tk))
                a_qdd = amax(a_qdd, fabs(qdd_md[k, j]))
                if fabs(uk) >= bound:
                    a_sat += 1.0
                in_k = window and t[k] >= inside_from
                held_k = in_k and t[k] < T
                if in_k:
                    a_in = amax(a_in, ae)
                    if prev >= 0:  # trapezoid over consecutive rows inside the window
                        ep = q[prev, 3 + j] - q_md[prev, j]
                        dt = t[k] - t[prev]
                        if pairwise:
                            b_iae[cnt_in] = 0.5 * (ae + fabs(ep)) * dt
                            b_ise[cnt_in] = 0.5 * (e * e + ep * ep) * dt
                        else:
                            a_iae += 0.5 * (ae + fabs(ep)) * dt
                            a_ise += 0.5 * (e * e + ep * ep) * dt
                        cnt_in += 1
                    prev = k
                if held_k:  # u_k held over [t_k, t_{k+1})
                    dt = t[k + 1] - t[k]
                    if pairwise:
                        b_eu[cnt_held] = uk * uk * dt
                        b_et[cnt_held] = tk * tk * dt
                    else:
                        a_eu += uk * uk * dt
                        a_et += tk * tk * dt
                    cnt_held += 1
                    if held_prev:  # rows k - 1 and k both held
                        if uk * u[k - 1, j] < 0:
                            a_flips += 1.0
                        if pairwise:
                            b_var[cnt_pairs] = fabs(uk - u[k - 1, j])
                        else:
                            a_var += fabs(uk - u[k - 1, j])
                        cnt_pairs += 1
                held_prev = held_k
            max_e[j], peak_u[j], peak_tau[j], max_qdd[j], sat[j] = a_e, a_u, a_tau, a_qdd, a_sat
            iae[j], ise[j], max_in[j], en_u[j], en_tau[j], flips[j], var[j] = a_iae, a_ise, a_in, a_eu, a_et, a_flips, a_var
        if pairwise:
            iae[0] = pairwise_sum(b_iae, cnt_in)
            ise[0] = pairwise_sum(b_ise, cnt_in)
            en_u[0] = pairwise_sum(b_eu, cnt_held)
            en_tau[0] = pairwise_sum(b_et, cnt_held)
            var[0] = pairwise_sum(b_var, cnt_pairs)
    free(buf)
    if bad or not isfinite(eres):
        return None
    out["momentum_drift"] = drift_arr
    out["attitude"] = att
    out["energy_residual"] = eres
    return out
