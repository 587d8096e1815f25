# cython: language_level=3, boundscheck=False, wraparound=False
"""Private wrapper of the compiled closed loop (engine.c); see spacerobot/engine.py."""
import numpy as np

cdef extern from "engine.h" nogil:
    ctypedef struct sr_case_t:
        double p[15]
        double dz_k[3]
        double dz_plus[3]
        double dz_minus[3]
        int planner_exact
        double xi[3]
        double alpha[3]
        double beta[3]
        double gamma1
        double gamma2
        double mu1[3]
        double mu2[3]
        double r1
        double r2
        double epsilon
        double delta_hat0[3]
        int adc
        double boundary_layer
        double k_ctrl[3]
        double h
        double rate_limit
        long n_steps
    ctypedef struct sr_record_t:
        double *q
        double *qd
        double *q_md
        double *qd_md
        double *qdd_md
        double *u
        double *tau
        double *delta_hat
        double *momentum
        double *joint_work
    long sr_run(const sr_case_t *c, const double *q0, const double *qd0, sr_record_t *rec,
                int *status, double *bad_state)
    void sr_control_law(const sr_case_t *c, const double *q, const double *qd, const double *q_md,
                        const double *qd_md, const double *qdd_md, const double *dhat, double *u,
                        double *dhat_next)
    void sr_plant_run(const double *p, const double *x0, const double *tau, double h, long n_steps,
                      double *x_final)
    double sr_bench_mass_bias(const double *q0, const double *qd, const double *p, long n)
    void sr_planned_ee_speed(const double *p, long n, const double *q_b, long q_b_stride,
                             const double *q_md, const double *qd_md, double *speed)


cdef class Workspace:
    """Preallocated recording buffers for runs of up to ``n_steps`` steps (Model/Data split)."""
    cdef public object q, qd, q_md, qd_md, qdd_md, u, tau, delta_hat, momentum, joint_work
    cdef public long n_steps

    def __init__(self, long n_steps):
        rows = n_steps + 1
        self.n_steps = n_steps
        self.q, self.qd = np.empty((rows, 6)), np.empty((rows, 6))
        self.q_md, self.qd_md, self.qdd_md = np.empty((rows, 3)), np.empty((rows, 3)), np.empty((rows, 3))
        self.u, self.tau, self.delta_hat = np.empty((rows, 3)), np.empty((rows, 3)), np.empty((rows, 3))
        self.momentum, self.joint_work = np.empty((rows, 4)), np.empty(rows)


cdef void _fill(double *dst, values, int n) except *:
    cdef int i
    if len(values) != n:
        raise ValueError(f"expected {n} values, got {len(values)}")
    for i in range(n):
        dst[i] = values[i]


cdef void _case(dict case, sr_case_t *c) except *:
    _fill(c.p, case["p"], 15)
    _fill(c.dz_k, case["dz_k"], 3)
    _fill(c.dz_plus, case["dz_plus"], 3)
    _fill(c.dz_minus, case["dz_minus"], 3)
    _fill(c.xi, case["xi"], 3)
    _fill(c.alpha, case["alpha"], 3)
    _fill(c.beta, case["beta"], 3)
    _fill(c.mu1, case["mu1"], 3)
    _fill(c.mu2, case["mu2"], 3)
    _fill(c.delta_hat0, case["delta_hat0"], 3)
    _fill(c.k_ctrl, case["k_ctrl"], 3)
    c.gamma1, c.gamma2 = case["gamma1"], case["gamma2"]
    c.r1, c.r2, c.epsilon = case["r1"], case["r2"], case["epsilon"]
    c.boundary_layer = case["boundary_layer"]
    c.h, c.rate_limit = case["h"], case["rate_limit"]
    c.planner_exact = 1 if case["planner_exact"] else 0
    c.adc = 1 if case["adc"] else 0
    c.n_steps = case["n_steps"]


def run(dict case, const double[::1] q0, const double[::1] qd0, Workspace ws):
    """Run the closed loop described by ``case`` into ``ws``.

    Returns
    -------
    rows : int
        Number of recorded rows.
    status : int
        0 ok, 1 diverged.
    bad_state : ndarray, shape (12,)
    """
    cdef sr_case_t c
    cdef sr_record_t rec
    cdef int status = 0
    cdef long rows
    cdef double[::1] bad = np.zeros(12)
    cdef double[:, ::1] q = ws.q, qd = ws.qd, q_md = ws.q_md, qd_md = ws.qd_md, qdd_md = ws.qdd_md
    cdef double[:, ::1] u = ws.u, tau = ws.tau, dhat = ws.delta_hat, mom = ws.momentum
    cdef double[::1] work = ws.joint_work
    if q0.shape[0] != 6 or qd0.shape[0] != 6:
        raise ValueError("q0 and qd0 must have length 6")
    _case(case, &c)
    if c.n_steps > ws.n_steps:
        raise ValueError(f"workspace holds {ws.n_steps} steps, case needs {c.n_steps}")
    rec.q, rec.qd = &q[0, 0], &qd[0, 0]
    rec.q_md, rec.qd_md, rec.qdd_md = &q_md[0, 0], &qd_md[0, 0], &qdd_md[0, 0]
    rec.u, rec.tau, rec.delta_hat = &u[0, 0], &tau[0, 0], &dhat[0, 0]
    rec.momentum, rec.joint_work = &mom[0, 0], &work[0]
    with nogil:
        rows = sr_run(&c, &q0[0], &qd0[0], &rec, &status, &bad[0])
    return rows, status, np.asarray(bad)


def control_law(dict case, const double[::1] q, const double[::1] qd, const double[::1] q_md,
                const double[::1] qd_md, const double[::1] qdd_md, const double[::1] delta_hat):
    """One evaluation of the compiled NFTSM + ADC law (engine.c ``controller``, paper.md §8.4).

    Parameters
    ----------
    case : dict
        Fields of ``sr_case_t`` (:func:`spacerobot.engine.case_struct`).
    q, qd : ndarray, shape (6,)
        Measured state.
    q_md, qd_md, qdd_md : ndarray, shape (3,)
        Reference.
    delta_hat : ndarray, shape (3,), [N m]
        ADC estimate at this step.

    Returns
    -------
    u : ndarray, shape (3,), [N m]
    delta_hat_next : ndarray, shape (3,), [N m]
        The §8.2 discrete update ``delta_hat + h eps |sigma|`` (unchanged with ADC off).
    """
    cdef sr_case_t c
    if q.shape[0] != 6 or qd.shape[0] != 6 or q_md.shape[0] != 3 or qd_md.shape[0] != 3 \
            or qdd_md.shape[0] != 3 or delta_hat.shape[0] != 3:
        raise ValueError("control_law: q, qd need 6 entries; q_md, qd_md, qdd_md, delta_hat 3")
    _case(case, &c)
    out_u, out_d = np.empty(3), np.empty(3)
    cdef double[::1] u = out_u, d = out_d
    sr_control_law(&c, &q[0], &qd[0], &q_md[0], &qd_md[0], &qdd_md[0], &delta_hat[0], &u[0], &d[0])
    return out_u, out_d


def planned_ee_speed(const double[::1] p, const double[:, ::1] q, const double[:, ::1] q_md,
                     const double[:, ::1] qd_md):
    """End-effector speed along the plan [m/s], shape (n,); see engine.h."""
    cdef long n = q_md.shape[0]
    if p.shape[0] != 15 or q.shape[0] != n or qd_md.shape[0] != n or q.shape[1] != 6 or q_md.shape[1] != 3:
        raise ValueError("planned_ee_speed: inconsistent shapes")
    out = np.empty(n)
    cdef double[::1] speed = out
    if n == 0:
        return out
    with nogil:
        sr_planned_ee_speed(&p[0], n, &q[0, 0], 6, &q_md[0, 0], &qd_md[0, 0], &speed[0])
    return out


def plant_run(const double[::1] p, const double[::1] x0, const double[::1] tau, double h, long n_steps):
    """Plant-only RK4 loop in C under constant joint torque; returns the final state (12,)."""
    if p.shape[0] != 15 or x0.shape[0] != 12 or tau.shape[0] != 3:
        raise ValueError("plant_run: p must have 15, x0 12 and tau 3 entries")
    out = np.empty(12)
    cdef double[::1] xf = out
    with nogil:
        sr_plant_run(&p[0], &x0[0], &tau[0], h, n_steps, &xf[0])
    return out


def bench_mass_bias(const double[::1] q0, const double[::1] qd, const double[::1] p, long n):
    """Call the D+h kernel n times in a C loop; returns a checksum."""
    if q0.shape[0] != 6 or qd.shape[0] != 6 or p.shape[0] != 15:
        raise ValueError("bench_mass_bias: q0, qd need 6 and p 15 entries")
    cdef double acc
    with nogil:
        acc = sr_bench_mass_bias(&q0[0], &qd[0], &p[0], n)
    return acc
