# cython: language_level=3, boundscheck=False, wraparound=False
"""Private wrapper of the compiled closed loop (engine.c); see spacerobot/sim/engine.py."""
import numpy as np

from spacerobot.control.protocols import state_row
from spacerobot.sim.reference import Stopped
from spacerobot.control.user import ControllerError, checked_call, checked_parts, initial_state

cdef extern from "engine.h" nogil:
    ctypedef struct ss_kernel_set_t:
        pass
    int sr_use_spatial_kernels(const ss_kernel_set_t *(*lookup)(int n) noexcept nogil)
    enum:
        SR_MAX_NJ
        SR_MAX_LINKS
        SS_MAX_JOINTS
        SR_CASE_NP
    ctypedef struct sr_case_t:
        int n_links
        int spatial
        double p[SR_CASE_NP]
        double p_model[SR_CASE_NP]
        int model_differs
        double p_plan[SR_CASE_NP]
        double dz_k[SR_MAX_NJ]
        double dz_plus[SR_MAX_NJ]
        double dz_minus[SR_MAX_NJ]
        int planner_exact
        int n_att_rows
        int att_rows[3]
        double xi[SR_MAX_NJ]
        int capture
        double target_c0[2]
        double target_v[2]
        double target_spin
        double target_rg[2]
        double capture_time
        double capture_gain
        double damping_threshold
        double damping_max
        double null_gain
        double cap_c0[3]
        double cap_v[3]
        double cap_w[3]
        double cap_Rt0[9]
        double cap_rg[3]
        double cap_d0[3]
        double cap_rcm[3]
        double cap_R0[9]
        double cap_quat0[4]
        double cap_qm0[SR_MAX_NJ]
        double body_mass[SR_MAX_NJ + 1]
        double body_com[3 * (SR_MAX_NJ + 1)]
        double joint_axis[3 * SR_MAX_NJ]
        double alpha[SR_MAX_NJ]
        double beta[SR_MAX_NJ]
        double gamma1
        double gamma2
        double mu1[SR_MAX_NJ]
        double mu2[SR_MAX_NJ]
        double r1
        double r2
        double epsilon[SR_MAX_NJ]
        double delta_hat0[SR_MAX_NJ]
        int adc
        double boundary_layer
        int law
        double kp[SR_MAX_NJ]
        double kd[SR_MAX_NJ]
        double lam[SR_MAX_NJ]
        double reach_gain[SR_MAX_NJ]
        double phi
        double width
        int dz_inverse
        int adapt
        double u_max[SR_MAX_NJ]
        int noisy
        const double *noise_q
        const double *noise_qd
        int disturbed
        double dist_amp[SR_MAX_NJ]
        double dist_freq[SR_MAX_NJ]
        double dist_phase[SR_MAX_NJ]
        int (*user_law)(void *ctx, double t, const double *q, const double *qd, const double *q_md,
                        const double *qd_md, const double *qdd_md, const double *plan_info, double *u,
                        double *z_next, double *parts) noexcept
        void *user_ctx
        double k_ctrl[SR_MAX_NJ]
        double h
        double rate_limit
        long n_steps
        const double *plan_q_md
        const double *plan_qd_md
        const double *plan_qdd_md
        const double *plan_info
    ctypedef struct sr_ee_range_t:
        double lo2
        double hi2
        int nan
        double m
        double inv_sqrt_m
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
        double *parts
        double *plan_info
        double *attitude
        sr_ee_range_t *ee_range
    ctypedef struct sr_fault_t:
        int channel
        int index
        double value
    long sr_run(const sr_case_t *c, const double *q0, const double *qd0, sr_record_t *rec,
                sr_fault_t *fault)
    int sr_supported_links(int n_links)
    int sr_supported(int spatial, int n_joints)
    int sr_rns_eval(const sr_case_t *c, const double *q_md, double *qd_md, double *qdd_md)
    int sr_spatial_plant_run(int n_joints, const double *p, const double *x0, const double *tau, double h,
                             long n_steps, double *x_final)
    int sr_capture_eval(const sr_case_t *c, const double *q0, double t, const double *z, double *zdot,
                        double *qdd, double *info)
    int sr_control_law(const sr_case_t *c, const double *q, const double *qd, const double *q_md,
                       const double *qd_md, const double *qdd_md, const double *dhat, double *u,
                       double *dhat_next)
    int sr_plant_run(int n_links, const double *p, const double *x0, const double *tau, double h, long n_steps,
                     double *x_final)
    double sr_bench_mass_bias(int n_links, const double *q0, const double *qd, const double *p, long n)
    void sr_law_pow(const double *x, double y, double *out, long n)
    void sr_vmath(int op, const double *x, double *y, double *y2, long n)
    int sr_libmvec()
    int sr_avx2_build()
    int sr_planned_ee_speed(int n_links, const double *p, long n, const double *q_b, long q_b_stride,
                            const double *q_md, const double *qd_md, double *speed, double *range)

from cpython.pycapsule cimport PyCapsule_GetPointer
from libc.math cimport sqrt
from spacerobot.model import _spatial_kernels

# the spatial kernels, compiled once in spacerobot.model._spatial_kernels: the engine calls them through its table
ctypedef const ss_kernel_set_t *(*ss_lookup_t)(int n) noexcept nogil
if sr_use_spatial_kernels(<ss_lookup_t>PyCapsule_GetPointer(_spatial_kernels.TABLE, b"spacerobot.ss_kernel_set")) != 0:
    raise ImportError("spacerobot.sim._engine and spacerobot.model._spatial_kernels were built from different "
                      "generated/ kernels; rebuild both (make install)")

MAX_LINKS = SR_MAX_LINKS
"""Longest planar chain compiled in."""
MAX_SPATIAL_JOINTS = SS_MAX_JOINTS
"""Longest spatial chain compiled in (theory.md §10)."""


def supported(int n_links, bint spatial=False):
    """Whether the engine is compiled for chains of ``n_links`` joints (planar, or spatial with ``spatial``)."""
    return 1 <= n_links <= SR_MAX_NJ and sr_supported(1 if spatial else 0, n_links) == 1


def sizes(int n_links, bint spatial=False):
    """``(n_q, n_v, n_mom)`` of a chain: configuration, velocity and momentum sizes.

    Planar ``(3 + n, 3 + n, 3)``; spatial ``(7 + n, 6 + n, 6)`` (theory.md §10.1, §10.6).
    """
    return (7 + n_links, 6 + n_links, 6) if spatial else (3 + n_links, 3 + n_links, 3)


def n_params(int n_links, bint spatial=False):
    """Length of the kernels' parameter array: ``4 n + 3`` planar, ``22 + 31 n`` spatial."""
    return 22 + 31 * n_links if spatial else 4 * n_links + 3


cdef int _check_links(int n_links, bint spatial=False) except -1:
    if not supported(n_links, spatial):
        raise ValueError(f"the compiled engine is not built for {'spatial ' if spatial else ''}chains of {n_links} "
                         f"{'joints' if spatial else 'links'}")
    return 0


cdef class Workspace:
    """Preallocated recording buffers for runs of up to ``n_steps`` steps of an ``n_links`` chain (Model/Data split).

    ``q``, ``qd``: (rows, n_q), (rows, n_v); ``momentum``: (rows, n_mom + 1), the momentum and
    the kinetic energy last (:func:`sizes`; planar or ``spatial``).
    """
    cdef public object q, qd, q_md, qd_md, qdd_md, u, tau, delta_hat, momentum, joint_work, parts, plan_info
    cdef public object attitude, ee_speed_range
    cdef public long n_steps
    cdef public int n_links
    cdef public bint spatial

    def __init__(self, long n_steps, int n_links=3, bint spatial=False):
        _check_links(n_links, spatial)
        nq, nv, nmom = sizes(n_links, spatial)
        rows, nj = n_steps + 1, n_links
        self.n_steps, self.n_links, self.spatial = n_steps, n_links, spatial
        self.q, self.qd = np.empty((rows, nq)), np.empty((rows, nv))
        self.q_md, self.qd_md, self.qdd_md = np.empty((rows, nj)), np.empty((rows, nj)), np.empty((rows, nj))
        self.u, self.tau, self.delta_hat = np.empty((rows, nj)), np.empty((rows, nj)), np.empty((rows, nj))
        self.momentum, self.joint_work = np.empty((rows, nmom + 1)), np.empty(rows)
        self.parts = np.empty((rows, 4, nj))  # u_eq, u_sw, s, sigma per row
        self.plan_info = np.empty((rows, 2))  # capture planner: sigma_min, lambda per row
        self.attitude = np.empty(rows)  # base attitude deviation per row [rad] (the attitude_deviation hook)
        self.ee_speed_range = np.full(2, np.nan)  # run(..., ee_range=True): planned EE speed (min, max) [m/s]


cdef void _fill(double *dst, values, int n) except *:
    cdef int i
    if len(values) != n:
        raise ValueError(f"expected {n} values, got {len(values)}")
    for i in range(n):
        dst[i] = values[i]


cdef class _UserLaw:
    """A Python controller called from the compiled loop once per step (the GIL is re-taken for the call).

    What the controller is given and what is recorded is the reference loop's
    (:mod:`spacerobot.control.protocols`): fresh copies of the measured state, a fresh
    reference of the planner's type (``sigma_min``, ``damping`` for the
    capture planner), the state it returned last (``initial_state()``, called
    once here, at the first step); its ``last_parts``, if any, are recorded.
    """
    cdef object controller, ref_type, z, error, stop
    cdef int nq, nv, nj, with_info
    cdef double h

    def __init__(self, controller, int n_links, double h, reference_type, stop=None, bint spatial=False):
        self.controller, self.nj, self.h, self.stop = controller, n_links, h, stop
        self.nq, self.nv, _ = sizes(n_links, spatial)
        self.ref_type = reference_type
        self.with_info = 1 if hasattr(reference_type, "sigma_min") else 0
        self.z = initial_state(controller)
        self.error = None

    def initial_row(self):
        """The recorded row of the initial state (``spacerobot.control.protocols.state_row``), shape (n,)."""
        return state_row(self.z, self.nj)

    cdef int step(self, double t, const double *q, const double *qd, const double *q_md, const double *qd_md,
                  const double *qdd_md, const double *plan_info, double *u, double *z_next,
                  double *parts) except -1:
        cdef int i
        if self.stop is not None and self.stop.is_set():
            raise Stopped()
        qv, qdv, a, b, c = np.empty(self.nq), np.empty(self.nv), np.empty(self.nj), np.empty(self.nj), np.empty(self.nj)
        cdef double[::1] qv_ = qv, qdv_ = qdv, a_ = a, b_ = b, c_ = c
        for i in range(self.nq):
            qv_[i] = q[i]
        for i in range(self.nv):
            qdv_[i] = qd[i]
        for i in range(self.nj):
            a_[i] = q_md[i]
            b_[i] = qd_md[i]
            c_[i] = qdd_md[i]
        ref = self.ref_type(a, b, c, plan_info[0], plan_info[1]) if self.with_info else self.ref_type(a, b, c)
        cmd, z_new = checked_call(self.controller, self.nj, t, qv, qdv, ref, self.z, self.h)
        cdef double[::1] cv = np.ascontiguousarray(cmd)
        for i in range(self.nj):
            u[i] = cv[i]
        self.z = z = z_new
        cdef const double[:] zr
        if isinstance(z, np.ndarray) and z.dtype == np.float64 and z.ndim == 1 and z.shape[0] >= self.nj:
            zr = z  # the common case, without state_row's copies
        else:
            zr = state_row(z, self.nj)
        for i in range(self.nj):
            z_next[i] = zr[i]
        lp = checked_parts(self.controller, self.nj, t)
        cdef double[::1] pv
        if lp is not None:  # the law's u_eq, u_sw, s, sigma (a subclass of a built-in law sets them)
            pv = lp.ravel()
            for i in range(4 * self.nj):
                parts[i] = pv[i]
        return 0


cdef int _call_user(void *ctx, double t, const double *q, const double *qd, const double *q_md,
                    const double *qd_md, const double *qdd_md, const double *plan_info, double *u,
                    double *z_next, double *parts) noexcept with gil:
    cdef _UserLaw law = <_UserLaw>ctx
    try:
        return law.step(t, q, qd, q_md, qd_md, qdd_md, plan_info, u, z_next, parts)
    except BaseException as exc:  # re-raised by run() once the loop has stopped
        law.error = exc
        return 1


VECTOR_FIELDS = ("dz_k", "dz_plus", "dz_minus", "xi", "alpha", "beta", "mu1", "mu2", "epsilon", "delta_hat0", "k_ctrl",
                 "kp", "kd", "lam", "reach_gain", "u_max", "dist_amp", "dist_freq", "dist_phase")
"""Per-joint fields of the case dict (n values each)."""


cdef int _case(dict case, sr_case_t *c) except -1:
    """Fill ``c`` from the dict of :func:`spacerobot.sim.engine.case_struct` (the noise and user-law pointers excepted)."""
    cdef int nj = case["n_links"]
    cdef bint spatial = case.get("spatial", False)
    _check_links(nj, spatial)
    c.n_links = nj
    c.spatial = 1 if spatial else 0
    npar = n_params(nj, spatial)
    _fill(c.p, case["p"], npar)
    _fill(c.p_model, case["p_model"], npar)
    c.model_differs = 1 if case["p_model"] != case["p"] else 0
    _fill(c.p_plan, case["p_plan"], npar)
    for name in VECTOR_FIELDS:
        if len(case[name]) != nj:
            raise ValueError(f"{name}: expected {nj} values, got {len(case[name])}")
    _fill(c.dz_k, case["dz_k"], nj)
    _fill(c.dz_plus, case["dz_plus"], nj)
    _fill(c.dz_minus, case["dz_minus"], nj)
    _fill(c.xi, case["xi"], nj)
    _fill(c.alpha, case["alpha"], nj)
    _fill(c.beta, case["beta"], nj)
    _fill(c.mu1, case["mu1"], nj)
    _fill(c.mu2, case["mu2"], nj)
    _fill(c.epsilon, case["epsilon"], nj)
    _fill(c.delta_hat0, case["delta_hat0"], nj)
    _fill(c.k_ctrl, case["k_ctrl"], nj)
    _fill(c.kp, case["kp"], nj)
    _fill(c.kd, case["kd"], nj)
    _fill(c.lam, case["lam"], nj)
    _fill(c.reach_gain, case["reach_gain"], nj)
    _fill(c.u_max, case["u_max"], nj)
    _fill(c.dist_amp, case["dist_amp"], nj)
    _fill(c.dist_freq, case["dist_freq"], nj)
    _fill(c.dist_phase, case["dist_phase"], nj)
    c.gamma1, c.gamma2 = case["gamma1"], case["gamma2"]
    c.r1, c.r2 = case["r1"], case["r2"]
    c.boundary_layer = case["boundary_layer"]
    c.law, c.dz_inverse, c.adapt = case["law"], case["dz_inverse"], 1 if case["adapt"] else 0
    c.phi, c.width = case["phi"], case["width"]
    c.disturbed = 1 if case["disturbed"] else 0
    c.h, c.rate_limit = case["h"], case["rate_limit"]
    c.planner_exact = 1 if case["planner_exact"] else 0
    rows = case.get("att_rows", ())
    if spatial and not 1 <= len(rows) <= 3 or any(not 0 <= r < 6 for r in rows):
        raise ValueError(f"att_rows: 1 to 3 rows of G (0..5) for a spatial plan, got {list(rows)}")
    c.n_att_rows = len(rows)
    for i in range(3):
        c.att_rows[i] = rows[i] if i < len(rows) else 0
    c.adc = 1 if case["adc"] else 0
    c.n_steps = case["n_steps"]
    cap = case.get("capture")
    c.capture = 0 if cap is None else 1
    if spatial and not c.planner_exact:
        raise ValueError("a spatial RNS plan uses the exact attitude rows only")
    if cap is not None and spatial:  # theory.md eqs. (71)-(78)
        _fill(c.cap_c0, cap["center"], 3)
        _fill(c.cap_v, cap["velocity"], 3)
        _fill(c.cap_w, cap["omega"], 3)
        _fill(c.cap_Rt0, cap["orientation"], 9)
        _fill(c.cap_rg, cap["grasp_offset"], 3)
        _fill(c.cap_d0, cap["d0"], 3)
        _fill(c.cap_rcm, cap["rcm"], 3)
        _fill(c.cap_R0, cap["R0"], 9)
        _fill(c.cap_quat0, cap["quat0"], 4)
        _fill(c.cap_qm0, cap["qm0"], nj)
        _fill(c.body_mass, cap["body_mass"], nj + 1)
        _fill(c.body_com, cap["body_com"], 3 * (nj + 1))
        _fill(c.joint_axis, cap["joint_axis"], 3 * nj)
        c.capture_time, c.capture_gain, c.null_gain = cap["capture_time"], cap["gain"], cap["null_gain"]
        c.damping_threshold, c.damping_max = cap["damping_threshold"], cap["damping_max"]
    elif cap is not None:
        _fill(c.target_c0, cap["center"], 2)
        _fill(c.target_v, cap["velocity"], 2)
        _fill(c.target_rg, cap["grasp_offset"], 2)
        c.target_spin, c.capture_time = cap["spin"], cap["capture_time"]
        c.capture_gain, c.null_gain = cap["gain"], cap["null_gain"]
        c.damping_threshold, c.damping_max = cap["damping_threshold"], cap["damping_max"]
    c.noisy = 0
    c.noise_q = c.noise_qd = NULL
    c.user_law, c.user_ctx = NULL, NULL
    c.plan_q_md = c.plan_qd_md = c.plan_qdd_md = c.plan_info = NULL
    return 0


def run(dict case, const double[::1] q0, const double[::1] qd0, Workspace ws, user_law=None,
        noise_q=None, noise_qd=None, bint ee_range=False, plan=None):
    """Run the closed loop described by ``case`` into ``ws``.

    Parameters
    ----------
    case : dict
        The fields of ``sr_case_t`` (see ``spacerobot.sim.engine.case_struct``).
    q0, qd0 : ndarray, shape (n_q,), (n_v,)
        ``n_q = n_v = 3 + n`` planar; ``7 + n``, ``6 + n`` spatial (:func:`sizes`).
    ws : Workspace
    user_law : _UserLaw, optional
        Required when ``case["law"]`` is the user law.
    noise_q, noise_qd : ndarray, shape (n_steps + 1, n), optional
        Joint measurement noise, required when ``case["noisy"]``.
    ee_range : bool
        Planar: ``ws.ee_speed_range`` = ``(min, max)`` [m/s] of the planned
        end-effector speed over the recorded rows, accumulated by the loop
        as it runs (engine.h ``sr_record_t.ee_range``; equal to
        :func:`planned_ee_speed_range` of the rows bit for bit; NaN for no
        row).  Otherwise (and spatial) ``ws.ee_speed_range`` is NaN.
    plan : tuple of 4 ndarray, optional
        ``(q_md, qd_md, qdd_md, plan_info)``, shapes ``(>= n_steps + 1, n)``
        three times and ``(>= n_steps + 1, 2)``: the plan's rows as a run of
        the same plan inputs recorded them (:func:`spacerobot.sim.engine.plan_key`),
        replayed instead of planned (engine.h ``sr_case_t.plan_q_md``).

    Returns
    -------
    rows : int
        Number of recorded rows (all channels finite).
    fault : tuple or None
        ``(channel, index, value)`` of the first bad value, at ``t = rows h``;
        ``channel`` indexes :data:`spacerobot.sim.reference.CHANNELS`.  ``None`` if the
        run completed.

    Raises
    ------
    spacerobot.control.user.ControllerError
        The user controller failed; the loop stopped at that step, and the
        error's ``rows`` holds the rows recorded before it.
    BaseException
        An interruption (KeyboardInterrupt, SIGTERM, a sweep's stop flag)
        that arrived during a controller call, re-raised once the loop stopped.
    """
    cdef sr_case_t c
    cdef sr_record_t rec
    cdef sr_fault_t fault
    cdef long rows
    cdef double[:, ::1] q = ws.q, qd = ws.qd, q_md = ws.q_md, qd_md = ws.qd_md, qdd_md = ws.qdd_md
    cdef double[:, ::1] u = ws.u, tau = ws.tau, dhat = ws.delta_hat, mom = ws.momentum
    cdef double[:, :, ::1] parts = ws.parts
    cdef double[:, ::1] info = ws.plan_info
    cdef double[::1] work = ws.joint_work
    cdef double[::1] att = ws.attitude
    cdef double[:, ::1] nq_v, nqd_v
    cdef int nj = case["n_links"]
    cdef bint spatial = case.get("spatial", False)
    _check_links(nj, spatial)
    if nj != ws.n_links or spatial != ws.spatial:
        raise ValueError(f"workspace is for {ws.n_links} {'spatial ' if ws.spatial else ''}links, case has {nj}"
                         f"{' spatial' if spatial else ''}")
    nq, nv, _ = sizes(nj, spatial)
    if q0.shape[0] != nq or qd0.shape[0] != nv:
        raise ValueError(f"q0 and qd0 must have lengths {nq} and {nv}")
    _case(case, &c)
    if c.n_steps > ws.n_steps:
        raise ValueError(f"workspace holds {ws.n_steps} steps, case needs {c.n_steps}")
    c.noisy = 1 if case["noisy"] else 0
    c.noise_q = c.noise_qd = NULL
    if c.noisy:
        nq_v, nqd_v = noise_q, noise_qd
        if nq_v.shape[0] < c.n_steps + 1 or nq_v.shape[1] != nj or nqd_v.shape[0] < c.n_steps + 1 or nqd_v.shape[1] != nj:
            raise ValueError("noise arrays must have shape (n_steps + 1, n)")
        c.noise_q, c.noise_qd = &nq_v[0, 0], &nqd_v[0, 0]
    c.user_law, c.user_ctx = NULL, NULL
    cdef const double[:, ::1] pq, pqd, pqdd, pinfo
    if plan is not None:
        pq, pqd, pqdd, pinfo = plan
        if (pq.shape[0] < c.n_steps + 1 or pqd.shape[0] < c.n_steps + 1 or pqdd.shape[0] < c.n_steps + 1
                or pinfo.shape[0] < c.n_steps + 1 or pq.shape[1] != nj or pqd.shape[1] != nj or pqdd.shape[1] != nj
                or pinfo.shape[1] != 2):
            raise ValueError(f"plan: arrays of n_steps + 1 = {c.n_steps + 1} rows of {nj}, {nj}, {nj} and 2 values")
        c.plan_q_md, c.plan_qd_md, c.plan_qdd_md, c.plan_info = &pq[0, 0], &pqd[0, 0], &pqdd[0, 0], &pinfo[0, 0]
    cdef _UserLaw law
    if c.law == 3:
        if not isinstance(user_law, _UserLaw):
            raise ValueError("a user law needs its _UserLaw")
        law = user_law
        c.user_law, c.user_ctx = _call_user, <void *>law
    rec.q, rec.qd = &q[0, 0], &qd[0, 0]
    rec.q_md, rec.qd_md, rec.qdd_md = &q_md[0, 0], &qd_md[0, 0], &qdd_md[0, 0]
    rec.u, rec.tau, rec.delta_hat = &u[0, 0], &tau[0, 0], &dhat[0, 0]
    rec.momentum, rec.joint_work = &mom[0, 0], &work[0]
    rec.parts = &parts[0, 0, 0]
    rec.plan_info = &info[0, 0]
    rec.attitude = &att[0]
    cdef sr_ee_range_t rg
    rg.lo2, rg.hi2, rg.nan = float("inf"), -float("inf"), 0
    rg.m = rg.inv_sqrt_m = float("nan")
    rec.ee_range = &rg if ee_range and not spatial else NULL
    with nogil:
        rows = sr_run(&c, &q0[0], &qd0[0], &rec, &fault)
    cdef double[::1] ee = ws.ee_speed_range
    ee[0] = ee[1] = float("nan")
    if rec.ee_range != NULL and rows > 0 and not rg.nan:  # sqrt is monotone: the range of the speeds (engine.h)
        ee[0], ee[1] = sqrt(rg.lo2), sqrt(rg.hi2)
    if c.law == 3 and law.error is not None:
        if isinstance(law.error, ControllerError):
            law.error.rows = rows  # the rows recorded before the failing call
        raise law.error
    if fault.channel < 0:
        return rows, None
    return rows, (fault.channel, fault.index, fault.value)


def capture_eval(dict case, const double[::1] q0, double t, const double[::1] z):
    """The compiled capture planner once (tests; see engine.h ``sr_capture_eval``).

    Returns
    -------
    zdot : ndarray, shape (3 + n,), or (n,) spatial
        Rate of the plan state ``[q_b; q_md]`` (planar) or ``q_md`` (spatial, theory.md eq. (75)).
    qdd_md : ndarray, shape (n,)
    info : ndarray, shape (2,)
        ``[sigma_min, lambda]``.
    """
    cdef sr_case_t c
    _case(case, &c)
    if not c.capture:
        raise ValueError("capture_eval: the case has no capture planner")
    nq, _, _ = sizes(c.n_links, c.spatial)
    nz = c.n_links if c.spatial else 3 + c.n_links  # the plan state: q_md (spatial), [q_b; q_md] (planar)
    if q0.shape[0] != nq or z.shape[0] != nz:
        raise ValueError(f"capture_eval: q0 and z must have lengths {nq} and {nz}")
    zdot, qdd, info = np.empty(nz), np.empty(c.n_links), np.empty(2)
    cdef double[::1] zd_ = zdot, qdd_ = qdd, info_ = info
    sr_capture_eval(&c, &q0[0], t, &z[0], &zd_[0], &qdd_[0], &info_[0])
    return zdot, qdd, info


def user_law(controller, int n_links, double h, reference_type, stop=None, bint spatial=False):
    """Wrap a Python controller (protocol of ``spacerobot.control.protocols.Controller``) for :func:`run`."""
    return _UserLaw(controller, n_links, h, reference_type, stop, spatial)


def control_law(dict case, const double[::1] q, const double[::1] qd, const double[::1] q_md,
                const double[::1] qd_md, const double[::1] qdd_md, const double[::1] delta_hat):
    """One evaluation of the compiled NFTSM + ADC law (engine_chain.h ``controller``, docs/theory.md §4).

    Parameters
    ----------
    case : dict
        Fields of ``sr_case_t`` (:func:`spacerobot.sim.engine.case_struct`); D, h
        come from its controller model ``p_model``.
    q, qd : ndarray, shape (n_q,), (n_v,)
        Measured state (:func:`sizes`).
    q_md, qd_md, qdd_md : ndarray, shape (n,)
        Reference.
    delta_hat : ndarray, shape (n,), [N m]
        ADC estimate at this step.

    Returns
    -------
    u : ndarray, shape (n,), [N m]
    delta_hat_next : ndarray, shape (n,), [N m]
        The discrete update, theory.md eq. (33), ``delta_hat + h eps |sigma|`` (unchanged with ADC off).
    """
    cdef sr_case_t c
    cdef int nj = case["n_links"]
    cdef bint spatial = case.get("spatial", False)
    _check_links(nj, spatial)
    nq, nv, _ = sizes(nj, spatial)
    if q.shape[0] != nq or qd.shape[0] != nv or q_md.shape[0] != nj or qd_md.shape[0] != nj \
            or qdd_md.shape[0] != nj or delta_hat.shape[0] != nj:
        raise ValueError(f"control_law: q, qd need {nq}, {nv} entries; q_md, qd_md, qdd_md, delta_hat {nj}")
    _case(case, &c)
    out_u, out_d = np.empty(nj), np.empty(nj)
    cdef double[::1] u = out_u, d = out_d
    if sr_control_law(&c, &q[0], &qd[0], &q_md[0], &qd_md[0], &qdd_md[0], &delta_hat[0], &u[0], &d[0]) != 0:
        raise ValueError(f"the compiled engine is not built for {nj} links")
    return out_u, out_d


cdef int _ee_shapes(int n_links, const double[::1] p, const double[:, ::1] q, const double[:, ::1] q_md,
                    const double[:, ::1] qd_md) except -1:
    _check_links(n_links)
    cdef long n = q_md.shape[0]
    if (p.shape[0] != 4 * n_links + 3 or q.shape[0] != n or qd_md.shape[0] != n or q.shape[1] != 3 + n_links
            or q_md.shape[1] != n_links or qd_md.shape[1] != n_links):
        raise ValueError("planned_ee_speed: inconsistent shapes")
    return 0


def planned_ee_speed(int n_links, const double[::1] p, const double[:, ::1] q, const double[:, ::1] q_md,
                     const double[:, ::1] qd_md):
    """End-effector speed along the plan [m/s], shape (n,); see engine.h."""
    _ee_shapes(n_links, p, q, q_md, qd_md)
    cdef long n = q_md.shape[0]
    out = np.empty(n)
    cdef double[::1] speed = out
    if n == 0:
        return out
    with nogil:
        sr_planned_ee_speed(n_links, &p[0], n, &q[0, 0], 3 + n_links, &q_md[0, 0], &qd_md[0, 0], &speed[0], NULL)
    return out


def planned_ee_speed_range(int n_links, const double[::1] p, const double[:, ::1] q, const double[:, ::1] q_md,
                           const double[:, ::1] qd_md):
    """``(min, max)`` of :func:`planned_ee_speed` [m/s], equal to NumPy's bit for bit, without the array; see engine.h.

    NaN for no rows or a NaN speed.
    """
    _ee_shapes(n_links, p, q, q_md, qd_md)
    cdef long n = q_md.shape[0]
    cdef double rng[2]
    rng[0] = rng[1] = float("nan")
    if n == 0:
        return rng[0], rng[1]
    with nogil:
        sr_planned_ee_speed(n_links, &p[0], n, &q[0, 0], 3 + n_links, &q_md[0, 0], &qd_md[0, 0], NULL, rng)
    return rng[0], rng[1]


def plant_run(int n_links, const double[::1] p, const double[::1] x0, const double[::1] tau, double h, long n_steps):
    """Plant-only RK4 loop in C under constant joint torque; returns the final state (2 (3 + n),)."""
    _check_links(n_links)
    if p.shape[0] != 4 * n_links + 3 or x0.shape[0] != 2 * (3 + n_links) or tau.shape[0] != n_links:
        raise ValueError("plant_run: inconsistent sizes of p, x0, tau")
    out = np.empty(2 * (3 + n_links))
    cdef double[::1] xf = out
    with nogil:
        sr_plant_run(n_links, &p[0], &x0[0], &tau[0], h, n_steps, &xf[0])
    return out


def law_pow(const double[::1] x, double y):
    """``x**y`` elementwise as the compiled NFTSM law computes its powers (engine.c ``sr_law_pow``; tests)."""
    out = np.empty(x.shape[0])
    cdef double[::1] o = out
    if x.shape[0]:
        sr_law_pow(&x[0], y, &o[0], x.shape[0])
    return out


LIBMVEC = sr_libmvec() == 1
"""Whether the engine's exp, log and sincos are glibc libmvec's four-lane functions (vmath.h; setup.py's probe)."""
LIBMVEC_PROBE = {1: "linked", 0: "failed", -1: "not tried"}[sr_libmvec()]
"""setup.py's libmvec probe at build time: "linked", "failed", or "not tried" (the portable build,
SPACEROBOT_NO_LIBMVEC=1)."""
AVX2_BUILD = bool(sr_avx2_build())
"""Whether the engine was compiled for AVX2 (``SPACEROBOT_AVX2=1`` at build time); False for the portable build."""
BUILD = ("avx2" if AVX2_BUILD else "portable") + ("+libmvec" if LIBMVEC else "")
"""The build kind, as provenance records it: ``"portable"``, ``"avx2"`` or ``"avx2+libmvec"``."""


def vmath(str op, const double[::1] x):
    """The engine's four-lane primitives (vmath.h) over x, four a call: ``op`` "exp" or "log" gives one array,
    "sincos" the pair (sin x, cos x) (tests)."""
    cdef int code = {"exp": 0, "log": 1, "sincos": 2}[op]
    out, out2 = np.empty(x.shape[0]), np.empty(x.shape[0])
    cdef double[::1] o = out, o2 = out2
    if x.shape[0]:
        sr_vmath(code, &x[0], &o[0], &o2[0], x.shape[0])
    return (out, out2) if code == 2 else out


def bench_mass_bias(int n_links, const double[::1] q0, const double[::1] qd, const double[::1] p, long n):
    """Call the D+h kernel n times in a C loop; returns a checksum."""
    _check_links(n_links)
    if q0.shape[0] != 3 + n_links or qd.shape[0] != 3 + n_links or p.shape[0] != 4 * n_links + 3:
        raise ValueError("bench_mass_bias: inconsistent sizes of q0, qd, p")
    cdef double acc
    with nogil:
        acc = sr_bench_mass_bias(n_links, &q0[0], &qd[0], &p[0], n)
    return acc


def rns_eval(dict case, const double[::1] q_md):
    """The compiled RNS planner once at ``q_md`` (tests; engine.h ``sr_rns_eval``).

    Planar: theory.md eqs. (14), (44); spatial: theory.md eqs. (66), (70), ``qd_md = P xi``,
    ``qdd_md = Pdot xi`` with the exact attitude rows of the planner's model ``p_plan``.

    Returns
    -------
    qd_md : ndarray, shape (n,), [rad/s]
    qdd_md : ndarray, shape (n,), [rad/s^2]
    """
    cdef sr_case_t c
    _case(case, &c)
    if q_md.shape[0] != c.n_links:
        raise ValueError(f"rns_eval: q_md must have length {c.n_links}")
    qd, qdd = np.empty(c.n_links), np.empty(c.n_links)
    cdef double[::1] qd_ = qd, qdd_ = qdd
    if sr_rns_eval(&c, &q_md[0], &qd_[0], &qdd_[0]) != 0:
        raise ValueError("rns_eval: the case has no RNS planner")
    return qd, qdd


def spatial_plant_run(int n_joints, const double[::1] p, const double[::1] x0, const double[::1] tau, double h,
                      long n_steps):
    """Plant-only Lie-group RK4 loop of a spatial chain in C under constant joint torque (theory.md §10.7).

    Parameters
    ----------
    x0 : ndarray, shape (13 + 2 n,)
        ``[q (7 + n); v (6 + n)]``.

    Returns
    -------
    ndarray, shape (13 + 2 n,)
        The final ``[q; v]``.
    """
    _check_links(n_joints, True)
    if p.shape[0] != n_params(n_joints, True) or x0.shape[0] != 13 + 2 * n_joints or tau.shape[0] != n_joints:
        raise ValueError("spatial_plant_run: inconsistent sizes of p, x0, tau")
    out = np.empty(13 + 2 * n_joints)
    cdef double[::1] xf = out
    with nogil:
        sr_spatial_plant_run(n_joints, &p[0], &x0[0], &tau[0], h, n_steps, &xf[0])
    return out
