/* One closed-loop engine per chain length and base kind: included by engine.c once for each
 * SR_CHAIN_N (joints) and SR_SPATIAL (0: planar base [x0, y0, th0]; 1: spatial base, q = [r0, quat
 * (x, y, z, w), th], v = [v_b, w_b (base frame), dth], docs/theory.md §10.1), with KERNEL(name) naming
 * that chain's generated kernel (sr<n>_... planar, ss<n>_... spatial).
 * Every size below is a compile-time constant, so the loops unroll as in a
 * hand-written fixed-size engine.  Equation numbers refer to docs/theory.md.
 *
 * The laws (NFTSM + ADC, the baseline laws, the dead-zone inverses), the actuator chain,
 * the user-law call, recording and the divergence checks are written once below and
 * shared by both base kinds.  What differs between them is a small set of base-kind hooks,
 * each defined once per kind:
 *   sizes     NB (base velocity coordinates 3 / 6), NR (attitude rows 1 / 3), NQ, NV, QJ;
 *   NK, model_constants            per-robot constants of the kernels (planar: k = sr<n>_constants(p),
 *                                  derive/hoist.py; spatial: none);
 *   pose_t, pose_of, mass_bias_at   the kernel calls at a state (planar: cos/sin cached);
 *   base_momentum                  the recorded momentum (3 / 6 values) and energy;
 *   plant_step                     planar RK4 (eq. (5)) / Lie-group RK4 (sim/rk4.py lie_rk4_step);
 *   plan_t, plan_init, plan_reference, plan_advance   the planner (planar RNS or capture /
 *                                  3-D RNS with the exact attitude rows G_w, theory.md §10.9).
 * Not a header to include anywhere else. */

#define NJ SR_CHAIN_N            /* actuated joints                                    */
#if SR_SPATIAL
#define NB 6                     /* base velocity coordinates v_b, w_b                  */
#define NR 3                     /* attitude rows at most: w_b = -G_w dth (rows 4-6 of G; c->n_att_rows) */
#define NQ (7 + SR_CHAIN_N)      /* configuration [r0, quat (x, y, z, w), th]          */
#define NV (6 + SR_CHAIN_N)      /* velocity [v_b, w_b, dth]                            */
#define NP (22 + 31 * SR_CHAIN_N) /* parameters, derive/spatial.py                      */
#define NMOM 6                   /* [p (3), L (3)] inertial frame, about the origin      */
#define NK 1                     /* no per-robot kernel constants                       */
#define SR_SUFFIX SR_CAT(s, SR_CHAIN_N)
#else
#define NB 3                     /* base coordinates x0, y0, th0                        */
#define NR 1                     /* attitude row: th0 (eq. (43))                        */
#define NQ (3 + SR_CHAIN_N)      /* generalized coordinates                             */
#define NV NQ                    /* their rates                                         */
#define NA (1 + SR_CHAIN_N)      /* angles th0..thn                                     */
#define NSC (2 * NA)             /* their cos/sin pairs                                 */
#define NP (4 * SR_CHAIN_N + 3)  /* parameters l, b, m, J                               */
#define NMOM 3                   /* [p_x, p_y, L]                                       */
#define NK SR_CAT(SR_CAT(SR, SR_CHAIN_N), _NK) /* constants k = KERNEL(constants)(p) of the _k kernels */
#define SR_SUFFIX SR_CHAIN_N
#endif
#define QJ (NQ - NJ)             /* first joint angle in q                              */
#define VJ NB                    /* first joint rate in v                               */
#define NX (NQ + NV)             /* plant state [q; v]                                  */
#define SR_N(name) SR_CAT(name, SR_SUFFIX)
#define angles_cos_sin SR_N(angles_cos_sin)
#define rotate_cos_sin SR_N(rotate_cos_sin)
#define base_block_factor SR_N(base_block_factor)
#define accelerations SR_N(accelerations)
#define attitude_row SR_N(attitude_row)
#define attitude_row_exact SR_N(attitude_row_exact)
#define coupling_matrix SR_N(coupling_matrix)
#define coupling_matrix_partial SR_N(coupling_matrix_partial)
#define coupling_partial_rhs SR_N(coupling_partial_rhs)
#define torque_rhs SR_N(torque_rhs)
#define project SR_N(project)
#define planner_rate SR_N(planner_rate)
#define planner_reference SR_N(planner_reference)
#define reduced_bias SR_N(reduced_bias)
#define reduced_mass_times SR_N(reduced_mass_times)
#define reduced_mass_solve SR_N(reduced_mass_solve)
#define mass_factor SR_N(mass_factor)
#define accelerations_factored SR_N(accelerations_factored)
#define mass_factor_t SR_N(mass_factor_t)
#define controller SR_N(controller)
#define baseline_law SR_N(baseline_law)
#define actuate SR_N(actuate)
#define deadzone SR_N(deadzone)
#if !SR_SPATIAL /* the spatial kernel of that name is called instead */
#define momentum_energy SR_N(momentum_energy)
#endif
#define neutral_base SR_N(neutral_base)
#define capture3_configuration SR_N(capture3_configuration)
#define capture3_jacobian_rate SR_N(capture3_jacobian_rate)
#define capture3_eval SR_N(capture3_eval)
#define plant_rk4_step SR_N(plant_rk4_step)
#define sr_plant_run_n SR_N(sr_plant_run_n)
#define sr_bench_mass_bias_n SR_N(sr_bench_mass_bias_n)
#define sr_run_n SR_N(sr_run_n)
#define sr_planned_ee_speed_n SR_N(sr_planned_ee_speed_n)
#define ee_speed2 SR_N(ee_speed2)
#define ee_range_add SR_N(ee_range_add)
#define ee_range_row SR_N(ee_range_row)
#define capture_eval SR_N(capture_eval)
#define capture_start SR_N(capture_start)
#define sr_capture_eval_n SR_N(sr_capture_eval_n)
#define sr_control_law_n SR_N(sr_control_law_n)
#define sr_rns_eval_n SR_N(sr_rns_eval_n)
#define pose_t SR_N(pose_t)
#define pose_of SR_N(pose_of)
#define mass_bias_at SR_N(mass_bias_at)
#define model_constants SR_N(model_constants)
#define base_momentum SR_N(base_momentum)
#define attitude_deviation SR_N(attitude_deviation)
#define plant_step SR_N(plant_step)
#define plan_t SR_N(plan_t)
#define plan_init SR_N(plan_init)
#define plan_reference SR_N(plan_reference)
#define plan_advance SR_N(plan_advance)
#define plan_cos_sin SR_N(plan_cos_sin)
#define plan_replayed SR_N(plan_replayed)
#define rns_project SR_N(rns_project)
#define base_inverse_t SR_N(base_inverse_t)
#define base_inverse SR_N(base_inverse)
#define base_solve SR_N(base_solve)
#define rns_coupling SR_N(rns_coupling)

#if !SR_SPATIAL
/* sc slots of angles k = first..NA-1, th[k - first] being angle k: four angles a call of sr_sincos_n
 * (vmath.h; a value is the same whichever lane computes it, so every caller's cos/sin of an angle agree). */
static inline void angles_cos_sin(const double *th, int first, double sc[NSC])
{
    double s[NA], cs[NA];
    sr_sincos_n(th, s, cs, NA - first);
    for (int k = first; k < NA; ++k) {
        sc[2 * k] = cs[k - first];
        sc[2 * k + 1] = s[k - first];
    }
}

/* out = sc rotated by the increments d[k - first] of angles k = first..NA-1. */
static inline void rotate_cos_sin(const double sc[NSC], const double *d, int first, double out[NSC])
{
    for (int k = 0; k < first; ++k) {
        out[2 * k] = sc[2 * k];
        out[2 * k + 1] = sc[2 * k + 1];
    }
    /* the series for every angle, four a vector (increment_series4); then libm for an increment beyond
     * SMALL_ANGLE (rare), which is increment_cos_sin angle by angle, the same numbers */
    enum { N4 = (NA + 3) / 4 }; /* vectors of four angles; lanes k < first and k >= NA idle (d = 0) */
    double dd[4 * N4] = {0.0}, cd[4 * N4], sd[4 * N4];
    for (int k = first; k < NA; ++k) dd[k] = d[k - first];
    long long large = 0;
    for (int v = 0; v < N4; ++v) {
        sr_v4d dv, cv, sv;
        memcpy(&dv, dd + 4 * v, sizeof dv);
        increment_series4(dv, &cv, &sv);
        memcpy(cd + 4 * v, &cv, sizeof cv);
        memcpy(sd + 4 * v, &sv, sizeof sv);
        const sr_v4i big = (dv > SMALL_ANGLE) | (dv < -SMALL_ANGLE); /* fabs(d) > SMALL_ANGLE; NaN: 0 */
        large |= big[0] | big[1] | big[2] | big[3];
    }
    if (large)
        for (int k = first; k < NA; ++k) increment_cos_sin(dd[k], &cd[k], &sd[k]);
    for (int k = first; k < NA; ++k) {
        out[2 * k] = sc[2 * k] * cd[k] - sc[2 * k + 1] * sd[k];
        out[2 * k + 1] = sc[2 * k + 1] * cd[k] + sc[2 * k] * sd[k];
    }
}

/* Base-kind hook: what the kernels need of a state beyond q itself (planar: cos/sin of th0..thn). */
typedef struct {
    double sc[NSC];
} pose_t;

static inline void pose_of(const double x[NQ], pose_t *ps) { angles_cos_sin(x + 2, 0, ps->sc); }

/* Base-kind hook: the per-robot constants k of parameters p (the _k kernels' parameter-only subexpressions). */
static inline void model_constants(const double p[NP], double k[NK]) { KERNEL(constants)(p, k); }

/* Base-kind hook: D(q), h(q, v) of parameters p (constants k = model_constants(p)) at x = [q; v], ps = pose_of(x). */
static inline void mass_bias_at(const double p[NP], const double k[NK], const double x[NX], const pose_t *ps,
                                double D[NV * NV], double hv[NV])
{
    KERNEL(mass_bias_k)(ps->sc, x, x + NQ, p, k, D, hv);
}
#else
typedef struct {
    char unused; /* the spatial kernels take q itself */
} pose_t;

static inline void pose_of(const double x[NQ], pose_t *ps) { (void)x; (void)ps; }

static inline void model_constants(const double p[NP], double k[NK]) { (void)p; k[0] = 0.0; }

static inline void mass_bias_at(const double p[NP], const double k[NK], const double x[NX], const pose_t *ps,
                                double D[NV * NV], double hv[NV])
{
    (void)ps;
    (void)k;
    KERNEL(mass_bias)(x, x + NQ, p, D, hv);
}
#endif

/* D_b (top-left NB x NB of D) factored into Lb; md: the diagonal cache of D's model (chol_factor_mass). */
static void base_block_factor(const double *D, double Lb[NB * NB], mass_diag_t *md) /* D: >= NB rows of stride NV */
{
    for (int i = 0; i < NB; ++i)
        for (int j = 0; j < NB; ++j) Lb[i * NB + j] = D[i * NV + j];
    chol_factor_mass(Lb, NB, md);
}

/* rhs = [0; tau] - h, the right-hand side of eq. (5) (the joints' torques in the rows after the base's). */
static inline void torque_rhs(const double h[NV], const double tau[NJ], double rhs[NV])
{
    for (int i = 0; i < NV; ++i) rhs[i] = -h[i] + (i >= NB ? tau[i - NB] : 0.0);
}

#if SR_SPATIAL /* the planar plant factors D as L diag(d) L^T (plant_rk4_step) */
/* qdd = D^-1 ([0; tau] - h), eq. (5) (eq. (62): dv/dt of the spatial chain). */
static void accelerations(double D[NV * NV], const double h[NV], const double tau[NJ], double qdd[NV],
                          mass_diag_t *md)
{
    torque_rhs(h, tau, qdd);
    chol_factor_mass(D, NV, md);
    chol_solve(D, NV, qdd);
}
#endif

/* D = L diag(d) L^T (ldl_factor_mass) of a state's mass matrix, shared by the law and the plant's first
 * RK4 stage when both see the same D.  Its blocks give the reduced dynamics of theory.md eq. (40) without
 * forming them: with L = [L_bb 0; L_mb L_mm] (base rows NB, joint rows NJ),
 *   D* = D_m - D_bm^T D_b^-1 D_bm = L_mm diag(d_m) L_mm^T,   h* = h_m - D_bm^T D_b^-1 h_b = h_m - L_mb L_bb^-1 h_b. */
typedef struct {
    double L[NV * NV], d[NV];
} mass_factor_t;

static inline void mass_factor(const double D[NV * NV], mass_factor_t *f, mass_diag_t *md)
{
    memcpy(f->L, D, sizeof f->L);
    ldl_factor_mass(f->L, NV, f->d, md);
}

/* qdd = D^-1 ([0; tau] - h) from the factor of D (eq. (5)). */
static inline void accelerations_factored(const mass_factor_t *f, const double h[NV], const double tau[NJ],
                                          double qdd[NV])
{
    torque_rhs(h, tau, qdd);
    ldl_solve(f->L, NV, qdd);
}

/* h* = h_m - L_mb y, y = L_bb^-1 h_b (unit lower triangular forward substitution). */
static void reduced_bias(const mass_factor_t *f, const double h[NV], double hs[NJ])
{
    double y[NB];
    for (int i = 0; i < NB; ++i) {
        double s = h[i];
        for (int k = 0; k < i; ++k) s -= f->L[i * NV + k] * y[k];
        y[i] = s;
    }
    for (int i = 0; i < NJ; ++i) {
        double s = h[NB + i];
        for (int k = 0; k < NB; ++k) s -= f->L[(NB + i) * NV + k] * y[k];
        hs[i] = s;
    }
}

/* out = D* a = L_mm diag(d_m) L_mm^T a. */
static void reduced_mass_times(const mass_factor_t *f, const double a[NJ], double out[NJ])
{
    double t[NJ];
    for (int i = 0; i < NJ; ++i) { /* t = diag(d_m) L_mm^T a */
        double s = a[i];
        for (int k = i + 1; k < NJ; ++k) s += f->L[(NB + k) * NV + NB + i] * a[k];
        t[i] = f->d[NB + i] * s;
    }
    for (int i = 0; i < NJ; ++i) { /* out = L_mm t */
        double s = t[i];
        for (int k = 0; k < i; ++k) s += f->L[(NB + i) * NV + NB + k] * t[k];
        out[i] = s;
    }
}

/* b = D*^-1 b = L_mm^-T diag(d_m)^-1 L_mm^-1 b (the diagonal of f->L holds 1 / d). */
static void reduced_mass_solve(const mass_factor_t *f, double b[NJ])
{
    for (int i = 0; i < NJ; ++i) {
        double s = b[i];
        for (int k = 0; k < i; ++k) s -= f->L[(NB + i) * NV + NB + k] * b[k];
        b[i] = s;
    }
    for (int i = NJ - 1; i >= 0; --i) {
        double s = b[i] * f->L[(NB + i) * NV + NB + i];
        for (int k = i + 1; k < NJ; ++k) s -= f->L[(NB + k) * NV + NB + i] * b[k];
        b[i] = s;
    }
}

/* ------------------------------------------------------------------ planner */

/* G = D_b^-1 D_bm from Dr, rows 1..NB of D (stride NV; planar: at zero base pose); Lb receives the
 * factor of D_b (theory.md eq. (43), the exact row, and eq. (50), the generalized Jacobian;
 * eq. (65) for the spatial base). */
static void coupling_matrix(const double Dr[NB * NV], double Lb[NB * NB], double G[NB][NJ])
{
    mass_diag_t md = {NAN, NAN};
    base_block_factor(Dr, Lb, &md);
    for (int col = 0; col < NJ; ++col) {
        double b[NB];
        for (int i = 0; i < NB; ++i) b[i] = Dr[i * NV + NB + col];
        chol_solve(Lb, NB, b);
        for (int i = 0; i < NB; ++i) G[i][col] = b[i];
    }
}

/* b = column col of dD_bm/dth_j - dD_b/dth_j G, from dDj = d(Dr)/dth_j (stride NV): D_b dG/dth_j (eq. (67)). */
static inline void coupling_partial_rhs(const double *dDj, const double G[NB][NJ], int col, double b[NB])
{
    for (int i = 0; i < NB; ++i) {
        b[i] = dDj[i * NV + NB + col];
        for (int k = 0; k < NB; ++k) b[i] -= dDj[i * NV + k] * G[k][col];
    }
}

/* b = column col of dG/dth_j = D_b^-1 (dD_bm/dth_j - dD_b/dth_j G), Lb the factor of D_b. */
static void coupling_matrix_partial(const double *dDj, const double Lb[NB * NB], const double G[NB][NJ], int col,
                                    double b[NB])
{
    coupling_partial_rhs(dDj, G, col, b);
    chol_solve(Lb, NB, b);
}

#if !SR_SPATIAL

static void attitude_row_exact(const sr_case_t *c, const double k_plan[NK], const double q[NQ], const double sc[NSC],
                               double g[NJ], double dg[NJ][NJ]);

/* Coupling row g(q_m) (theory.md §3) and, if dg != NULL, dg[j][:] = dg/dth_{j+1}.
 * Uses rows 1-3 of the planner's model D (p_plan: the model, not the plant) at zero base pose (g is base-pose invariant); sc holds
 * cos/sin of th1..th3 (slots of th0 unused); k_plan = model_constants(c->p_plan). */
static inline void attitude_row(const sr_case_t *c, const double k_plan[NK], const double q_m[NJ], const double sc[NSC],
                                double g[NJ], double dg[NJ][NJ])
{
    double q[NQ] = {0.0};
    for (int i = 0; i < NJ; ++i) q[NB + i] = q_m[i];
    if (!c->planner_exact) { /* eq. (9): row 3 of D_bm */
        KERNEL(coupling_row_k)(sc, q, c->p_plan, k_plan, g);
        if (dg) KERNEL(coupling_row_partials_k)(sc, q, c->p_plan, k_plan, &dg[0][0]);
        return;
    }
    attitude_row_exact(c, k_plan, q, sc, g, dg);
}

/* attitude_row of the exact planner (eq. (43)): q = [0, 0, 0, q_m]; out of line, so that the paper row's call
 * stays light. */
static void attitude_row_exact(const sr_case_t *c, const double k_plan[NK], const double q[NQ], const double sc[NSC],
                               double g[NJ], double dg[NJ][NJ])
{
    double Dr[NB * NQ], dDr[NJ * NB * NQ];
    KERNEL(base_rows_k)(sc, q, c->p_plan, k_plan, Dr);
    if (dg) KERNEL(base_rows_partials_k)(sc, q, c->p_plan, k_plan, dDr);
    /* G = D_b^-1 D_bm, g = row 3 of G; dG/dth = D_b^-1 (dD_bm - dD_b G) */
    double Lb[NB * NB], G[NB][NJ];
    coupling_matrix(Dr, Lb, G);
    for (int i = 0; i < NJ; ++i) g[i] = G[2][i];
    if (!dg) return;
    for (int j = 0; j < NJ; ++j) {
        for (int col = 0; col < NJ; ++col) {
            double b[NB];
            coupling_matrix_partial(dDr + j * NB * NQ, Lb, G, col, b);
            dg[j][col] = b[2];
        }
    }
}

/* v = B w with B = I - g g^T / (g.g), eq. (14). */
static void project(const double g[NJ], const double w[NJ], double v[NJ])
{
    double n = 0.0, gw = 0.0;
    for (int i = 0; i < NJ; ++i) { n += g[i] * g[i]; gw += g[i] * w[i]; }
    for (int i = 0; i < NJ; ++i) v[i] = w[i] - g[i] * gw / n;
}

/* qd_md = B(q_md) xi; sc: cos/sin of q_md. */
static void planner_rate(const sr_case_t *c, const double k_plan[NK], const double q_md[NJ], const double sc[NSC],
                         double qd_md[NJ])
{
    double g[NJ];
    attitude_row(c, k_plan, q_md, sc, g, NULL);
    project(g, c->xi, qd_md);
}

/* qd_md = B xi and qdd_md = Bdot xi with
 * Bdot = -(gdot g^T + g gdot^T)/n + 2 (g.gdot) g g^T / n^2,  gdot = sum_j dg_j qd_md,j. */
static void planner_reference(const sr_case_t *c, const double k_plan[NK], const double q_md[NJ], const double sc[NSC],
                              double qd_md[NJ], double qdd_md[NJ])
{
    double g[NJ], dg[NJ][NJ], gdot[NJ] = {0.0};
    attitude_row(c, k_plan, q_md, sc, g, dg);
    project(g, c->xi, qd_md);
    for (int j = 0; j < NJ; ++j)
        for (int i = 0; i < NJ; ++i) gdot[i] += dg[j][i] * qd_md[j];
    double n = 0.0, g_xi = 0.0, gd_xi = 0.0, g_gd = 0.0;
    for (int i = 0; i < NJ; ++i) {
        n += g[i] * g[i];
        g_xi += g[i] * c->xi[i];
        gd_xi += gdot[i] * c->xi[i];
        g_gd += g[i] * gdot[i];
    }
    for (int i = 0; i < NJ; ++i)
        qdd_md[i] = -(gdot[i] * g_xi + g[i] * gd_xi) / n + 2.0 * g_gd * g[i] * g_xi / (n * n);
}


/* ---------------------------------------------------------- capture planner
 * theory.md §5; the same algorithm as spacerobot/plan/capture.py (see its module
 * docstring for the derivation).  Plan state z = [x0, y0, th0, q_m]. */

/* d0 = r_E(q0) - p_g(0), the initial offset of the closing path, on the planner's model (p_plan). */
static void capture_start(const sr_case_t *c, const double q0[NQ], double d0[2])
{
    double r[2], J[2 * NQ];
    KERNEL(end_effector)(q0, c->p_plan, r, J);
    d0[0] = r[0] - c->target_c0[0] - c->target_rg[0];
    d0[1] = r[1] - c->target_c0[1] - c->target_rg[1];
}

/* zdot = [-G qd_m; qd_m] with qd_m from the resolved-rate law on the planner's model (p_plan), and, if qdd != NULL,
 * qdd_md = d/dt qd_m along the plan; info = [sigma_min, lambda]. */
static void capture_eval(const sr_case_t *c, const double d0[2], const double qm0[NJ], double t,
                         const double z[NQ], double zdot[NQ], double qdd[NJ], double info[2])
{
    double r[2], J[2 * NQ], Dr[NB * NQ], Lb[NB * NB], G0[NB][NJ], G[NB][NJ];
    KERNEL(end_effector)(z, c->p_plan, r, J);
    KERNEL(base_rows)(z, c->p_plan, Dr); /* rows 1-3 of D at th0 = 0 */
    coupling_matrix(Dr, Lb, G0);
    const double c0 = cos(z[2]), s0 = sin(z[2]);
    for (int col = 0; col < NJ; ++col) { /* G0 = D_b^-1 D_bm at th0 = 0; rows 1-2 of G rotate with th0 */
        G[0][col] = c0 * G0[0][col] - s0 * G0[1][col];
        G[1][col] = s0 * G0[0][col] + c0 * G0[1][col];
        G[2][col] = G0[2][col];
    }
    double g[NJ], gn = 0.0, gh[NJ], Js[2][NJ], A[3][NJ], An[3][NJ], anorm[3];
    for (int j = 0; j < NJ; ++j) g[j] = c->planner_exact ? G[2][j] : Dr[2 * NQ + NB + j];
    for (int j = 0; j < NJ; ++j) gn += g[j] * g[j];
    gn = sqrt(gn);
    for (int j = 0; j < NJ; ++j) gh[j] = g[j] / gn;
    for (int a = 0; a < 2; ++a) /* J* = J_m - J_b G */
        for (int j = 0; j < NJ; ++j) {
            double v = J[a * NQ + NB + j];
            for (int k = 0; k < NB; ++k) v -= J[a * NQ + k] * G[k][j];
            Js[a][j] = v;
        }
    for (int j = 0; j < NJ; ++j) { A[0][j] = gh[j]; A[1][j] = Js[0][j]; A[2][j] = Js[1][j]; }
    for (int i = 0; i < 3; ++i) { /* row-normalised A (theory.md §5) */
        double nn = 0.0;
        for (int j = 0; j < NJ; ++j) nn += A[i][j] * A[i][j];
        anorm[i] = sqrt(nn);
        for (int j = 0; j < NJ; ++j) An[i][j] = A[i][j] / anorm[i];
    }
    double M[3][3], mu_min, e[3];
    for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) {
            double v = 0.0;
            for (int j = 0; j < NJ; ++j) v += An[i][j] * An[k][j];
            M[i][k] = v;
        }
    sym_min_eig(3, &M[0][0], &mu_min, e);
    const double sigma = sqrt(mu_min > 0.0 ? mu_min : 0.0);
    double lam2, dlam2;
    capture_damping(c, sigma, &lam2, &dlam2);
    double pd[2], vd[2], ad[2], v[2], w[NJ];
    capture_path(c, d0, t, pd, vd, ad);
    v[0] = vd[0] + c->capture_gain * (pd[0] - r[0]); /* v = pd_d + K (p_d - p) */
    v[1] = vd[1] + c->capture_gain * (pd[1] - r[1]);
    for (int j = 0; j < NJ; ++j) w[j] = -c->null_gain * (z[NB + j] - qm0[j]);
    /* undamped: KKT [I A^T; A 0] [qd; mu] = [w; 0; v];  damped (task-space form, attitude row exact):
     * qd = P w + B^T y,  y = M^-1 (v - B w),  P = I - gh^T gh,  B = J* P,  M = B B^T + lam^2 I_2 */
    const int damped = lam2 > 0.0, m = NJ + 3;
    double K[(NJ + 3) * (NJ + 3)], x[NJ + 3], P[NJ][NJ], B[2][NJ], M2[4], y2[2];
    int piv[NJ + 3];
    if (!damped) {
        for (int i = 0; i < m * m; ++i) K[i] = 0.0;
        for (int i = 0; i < NJ; ++i) {
            K[i * m + i] = 1.0;
            for (int k = 0; k < 3; ++k) K[i * m + NJ + k] = K[(NJ + k) * m + i] = A[k][i];
            x[i] = w[i];
        }
        x[NJ] = 0.0; x[NJ + 1] = v[0]; x[NJ + 2] = v[1];
        lu_factor(K, m, piv);
        lu_solve(K, m, piv, x);
    } else {
        for (int i = 0; i < NJ; ++i)
            for (int j = 0; j < NJ; ++j) P[i][j] = (i == j ? 1.0 : 0.0) - gh[i] * gh[j];
        for (int a = 0; a < 2; ++a)
            for (int j = 0; j < NJ; ++j) {
                double s = 0.0;
                for (int k = 0; k < NJ; ++k) s += Js[a][k] * P[k][j];
                B[a][j] = s;
            }
        for (int a = 0; a < 2; ++a) {
            double s = v[a];
            for (int j = 0; j < NJ; ++j) s -= B[a][j] * w[j];
            y2[a] = s;
            for (int b = 0; b < 2; ++b) {
                double mm = a == b ? lam2 : 0.0;
                for (int j = 0; j < NJ; ++j) mm += B[a][j] * B[b][j];
                M2[a * 2 + b] = mm;
            }
        }
        chol_factor(M2, 2);
        chol_solve(M2, 2, y2);
        for (int i = 0; i < NJ; ++i) {
            double s = B[0][i] * y2[0] + B[1][i] * y2[1];
            for (int k = 0; k < NJ; ++k) s += P[i][k] * w[k];
            x[i] = s;
        }
    }
    const double *qd = x, *mu = x + NJ; /* mu: the undamped branch's multipliers */
    for (int i = 0; i < NB; ++i) { /* qd_b = -G qd_m */
        double s = 0.0;
        for (int j = 0; j < NJ; ++j) s += G[i][j] * qd[j];
        zdot[i] = -s;
    }
    for (int j = 0; j < NJ; ++j) zdot[NB + j] = qd[j];
    info[0] = sigma;
    info[1] = sqrt(lam2);
    if (!qdd) return;

    /* d/dt along the plan.  dG/dth0 = [S G_12; 0]; dG/dth_j = R(th0) D_b^-1 (dD_bm,j - dD_b,j G0). */
    double dDr[NJ * NB * NQ], Gd[NB][NJ], gd[NJ], ghd[NJ], Jd[2][NQ], Jsd[2][NJ], Ad[3][NJ];
    KERNEL(base_rows_partials)(z, c->p_plan, dDr);
    const double th0d = zdot[2];
    for (int col = 0; col < NJ; ++col) {
        Gd[0][col] = -G[1][col] * th0d;
        Gd[1][col] = G[0][col] * th0d;
        Gd[2][col] = 0.0;
    }
    for (int j = 0; j < NJ; ++j) gd[j] = 0.0;
    for (int jj = 0; jj < NJ; ++jj) {
        const double *dDj = dDr + jj * NB * NQ;
        for (int col = 0; col < NJ; ++col) {
            double b[NB];
            coupling_matrix_partial(dDj, Lb, G0, col, b);
            Gd[0][col] += (c0 * b[0] - s0 * b[1]) * qd[jj];
            Gd[1][col] += (s0 * b[0] + c0 * b[1]) * qd[jj];
            Gd[2][col] += b[2] * qd[jj];
            if (!c->planner_exact) gd[col] += dDj[2 * NQ + NB + col] * qd[jj]; /* paper row: th0-invariant */
        }
    }
    if (c->planner_exact)
        for (int j = 0; j < NJ; ++j) gd[j] = Gd[2][j];
    double gh_gd = 0.0;
    for (int j = 0; j < NJ; ++j) gh_gd += gh[j] * gd[j];
    for (int j = 0; j < NJ; ++j) ghd[j] = (gd[j] - gh_gd * gh[j]) / gn;
    /* dJ/dt: column of angle k, c_k = S (r_E - O_k), dc_k/dt = -sum_{i>=k} l_i phid_i e_i */
    {
        double phi = 0.0, phid = 0.0, tx[NA], ty[NA];
        for (int i = 0; i < NA; ++i) {
            phi += z[2 + i];
            phid += zdot[2 + i];
            tx[i] = -c->p_plan[i] * phid * cos(phi);
            ty[i] = -c->p_plan[i] * phid * sin(phi);
        }
        double sx = 0.0, sy = 0.0;
        for (int i = NA - 1; i >= 0; --i) {
            sx += tx[i];
            sy += ty[i];
            Jd[0][2 + i] = sx;
            Jd[1][2 + i] = sy;
        }
        Jd[0][0] = Jd[0][1] = Jd[1][0] = Jd[1][1] = 0.0;
    }
    for (int a = 0; a < 2; ++a) /* J*' = J_m' - J_b' G - J_b G' */
        for (int j = 0; j < NJ; ++j) {
            double s = Jd[a][NB + j];
            for (int k = 0; k < NB; ++k) s -= Jd[a][k] * G[k][j] + J[a * NQ + k] * Gd[k][j];
            Jsd[a][j] = s;
        }
    for (int j = 0; j < NJ; ++j) { Ad[0][j] = ghd[j]; Ad[1][j] = Jsd[0][j]; Ad[2][j] = Jsd[1][j]; }
    double pdot[2] = {0.0, 0.0}, vdot[2], wd[NJ], y[NJ + 3];
    for (int j = 0; j < NJ; ++j) { pdot[0] += Js[0][j] * qd[j]; pdot[1] += Js[1][j] * qd[j]; }
    vdot[0] = ad[0] + c->capture_gain * (vd[0] - pdot[0]);
    vdot[1] = ad[1] + c->capture_gain * (vd[1] - pdot[1]);
    for (int j = 0; j < NJ; ++j) wd[j] = -c->null_gain * qd[j];
    if (!damped) { /* [I A^T; A 0] [qdd; mud] = [wd - Ad^T mu; [0; vd] - Ad qd] */
        for (int i = 0; i < NJ; ++i) {
            y[i] = wd[i];
            for (int k = 0; k < 3; ++k) y[i] -= Ad[k][i] * mu[k];
        }
        for (int k = 0; k < 3; ++k) {
            double s = k == 0 ? 0.0 : vdot[k - 1];
            for (int j = 0; j < NJ; ++j) s -= Ad[k][j] * qd[j];
            y[NJ + k] = s;
        }
    } else {
        /* ds/dt = e^T (And An^T + An And^T) e / (2 s), And rows (ad - (an.ad) an) / |a| */
        double And[3][NJ], ea[NJ] = {0.0}, ead[NJ] = {0.0};
        for (int i = 0; i < 3; ++i) {
            double pr = 0.0;
            for (int j = 0; j < NJ; ++j) pr += An[i][j] * Ad[i][j];
            for (int j = 0; j < NJ; ++j) And[i][j] = (Ad[i][j] - pr * An[i][j]) / anorm[i];
        }
        for (int j = 0; j < NJ; ++j)
            for (int i = 0; i < 3; ++i) { ea[j] += e[i] * An[i][j]; ead[j] += e[i] * And[i][j]; }
        double sd = 0.0;
        for (int j = 0; j < NJ; ++j) sd += ead[j] * ea[j];
        sd = sigma > 1e-12 ? 2.0 * sd / (2.0 * sigma) : 0.0; /* SIGMA_FLOOR of capture.py */
        const double lam2d = dlam2 * sd;
        /* d/dt of qd = P w + B^T y:  Pd = -(gh'^T gh + gh^T gh'),  Bd = J*' P + J* Pd,
         * yd = M^-1 (rd - Md y),  rd = v' - Bd w - B w',  Md = Bd B^T + B Bd^T + lam2' I */
        double Pd[NJ][NJ], Bd[2][NJ], yd[2];
        for (int i = 0; i < NJ; ++i)
            for (int j = 0; j < NJ; ++j) Pd[i][j] = -(ghd[i] * gh[j] + gh[i] * ghd[j]);
        for (int a = 0; a < 2; ++a)
            for (int j = 0; j < NJ; ++j) {
                double s = 0.0;
                for (int k = 0; k < NJ; ++k) s += Jsd[a][k] * P[k][j] + Js[a][k] * Pd[k][j];
                Bd[a][j] = s;
            }
        for (int a = 0; a < 2; ++a) {
            double s = vdot[a];
            for (int j = 0; j < NJ; ++j) s -= Bd[a][j] * w[j] + B[a][j] * wd[j];
            for (int b = 0; b < 2; ++b) {
                double md = a == b ? lam2d : 0.0;
                for (int j = 0; j < NJ; ++j) md += Bd[a][j] * B[b][j] + B[a][j] * Bd[b][j];
                s -= md * y2[b];
            }
            yd[a] = s;
        }
        chol_solve(M2, 2, yd);
        for (int i = 0; i < NJ; ++i) {
            double s = Bd[0][i] * y2[0] + Bd[1][i] * y2[1] + B[0][i] * yd[0] + B[1][i] * yd[1];
            for (int k = 0; k < NJ; ++k) s += Pd[i][k] * w[k] + P[i][k] * wd[k];
            qdd[i] = s;
        }
        return;
    }
    lu_solve(K, m, piv, y);
    for (int j = 0; j < NJ; ++j) qdd[j] = y[j];
}

int sr_capture_eval_n(const sr_case_t *c, const double q0[NQ], double t, const double z[NQ], double zdot[NQ],
                      double qdd[NJ], double info[2])
{
    double d0[2];
    capture_start(c, q0, d0);
    capture_eval(c, d0, q0 + NB, t, z, zdot, qdd, info);
    return 0;
}


/* ------------------------------------------------- planar base-kind hooks */

/* [p_x, p_y, L, T] from D(q): p = D qd, L = p_3 + x0 p_2 - y0 p_1, T = qd.p / 2 (theory.md eq. (41)). */
static void momentum_energy(const double D[NQ * NQ], const double x[2 * NQ], double out[4])
{
    double p[NQ], T = 0.0;
    for (int i = 0; i < NQ; ++i) {
        p[i] = 0.0;
        for (int j = 0; j < NQ; ++j) p[i] += D[i * NQ + j] * x[NQ + j];
        T += 0.5 * x[NQ + i] * p[i];
    }
    out[0] = p[0];
    out[1] = p[1];
    out[2] = p[2] + x[0] * p[1] - x[1] * p[0];
    out[3] = T;
}

/* Base-kind hook: the recorded [momentum (NMOM); kinetic energy] at x, D = D(q) of the plant p. */
static inline void base_momentum(const double p[NP], const double D[NV * NV], const double x[NX], double out[NMOM + 1])
{
    (void)p;
    momentum_energy(D, x, out);
}

/* Base-kind hook: the base attitude deviation of q from q0 [rad], |th0 - th0(0)| (theory.md §8). */
static inline double attitude_deviation(const double q0[NQ], const double q[NQ]) { return fabs(q[2] - q0[2]); }

/* One RK4 step of x' = [qd; D^-1([0; tau] - h)] under the held tau, eq. (5), each stage's D
 * factored as L diag(d) L^T (ldl_factor_mass).  On entry D, hv hold D(q_k), h(q_k, qd_k) (reused for
 * stage 1; clobbered), f1 their factor if the loop has it already (else NULL) and sc the cos/sin of the
 * angles of x; k = model_constants(p). */
static void plant_rk4_step(const double p[NP], const double k[NK], const double x[2 * NQ], const double sc[NSC],
                           const double tau[NJ], double h, double D[NQ * NQ], double hv[NQ],
                           const mass_factor_t *f1, double xn[2 * NQ], mass_diag_t *md)
{
    /* kx[st] = [qd; qdd] at stage st.  A stage's configuration x + h c_st kx[st - 1] enters the kernel only
     * through the cos/sin of its angles (scs, rotated from sc by the increments dth): the _k kernels read no q
     * (its base position is not in D, h), so only the stage's velocity, straight into kx[st], is formed. */
    double kx[4][2 * NQ], scs[NSC], dth[NA], d[NQ];
    memcpy(kx[0], x + NQ, sizeof(double) * NQ);
    for (int st = 0; st < 4; ++st) {
        if (st > 0) {
            for (int i = 0; i < NQ; ++i) kx[st][i] = x[NQ + i] + h * RK4_C[st] * kx[st - 1][NQ + i];
            for (int k = 0; k < NA; ++k) dth[k] = h * RK4_C[st] * kx[st - 1][2 + k];
            rotate_cos_sin(sc, dth, 0, scs);
            KERNEL(mass_bias_k)(scs, x, kx[st], p, k, D, hv); /* q: unread (x, the step's start) */
        }
        if (st == 0 && f1) {
            accelerations_factored(f1, hv, tau, kx[st] + NQ);
        } else { /* qdd = D^-1 ([0; tau] - h) */
            double *qdd = kx[st] + NQ;
            torque_rhs(hv, tau, qdd);
            ldl_factor_mass(D, NQ, d, md);
            ldl_solve(D, NQ, qdd);
        }
    }
    for (int i = 0; i < 2 * NQ; ++i)
        xn[i] = x[i] + h * RK4_W[0] * kx[0][i] + h * RK4_W[1] * kx[1][i] + h * RK4_W[2] * kx[2][i] +
                h * RK4_W[3] * kx[3][i];
}

/* Base-kind hook: one plant step under the held tau (planar: RK4 on eq. (5)); D, hv, f1 as plant_rk4_step;
 * k = model_constants(p). */
static inline void plant_step(const double p[NP], const double k[NK], const double x[NX], const pose_t *ps,
                              const double tau[NJ], double h, double D[NV * NV], double hv[NV],
                              const mass_factor_t *f1, double xn[NX], mass_diag_t *md)
{
    plant_rk4_step(p, k, x, ps->sc, tau, h, D, hv, f1, xn, md);
}

/* Base-kind hook: the planner's state.  RNS: q_md (z_p = zq + NB); capture: the plan's
 * configuration [q_b; q_md] (zq), with the closing path's d0 and the last rate zqdot;
 * sc_p: cos/sin of [0, q_md] at the step's start; k_plan: model_constants(c->p_plan). */
typedef struct {
    double zq[NQ], d0[2], zqdot[NQ], sc_p[NSC], k_plan[NK];
} plan_t;

/* pl->sc_p = cos/sin of [0, q_md] (planner: th0 = 0, th1..thn = q_md). */
static inline void plan_cos_sin(plan_t *pl, const double q_md[NJ])
{
    pl->sc_p[0] = 1.0, pl->sc_p[1] = 0.0; /* angles_cos_sin writes every slot after th0's */
    angles_cos_sin(q_md, 1, pl->sc_p);
}

/* q_md(0) = q_m(0); the capture plan also starts at q_b(0). */
static void plan_init(const sr_case_t *c, const double q0[NQ], plan_t *pl)
{
    memcpy(pl->zq, q0, sizeof(double) * NQ);
    plan_cos_sin(pl, q0 + NB); /* sc_p of row 0 (plan_reference sets it on each planned row) */
    model_constants(c->p_plan, pl->k_plan);
    pl->d0[0] = pl->d0[1] = 0.0;
    if (c->capture) capture_start(c, q0, pl->d0);
}

/* Base-kind hook: what a replayed row (sr_case_t.plan_q_md) leaves in the plan state for the row's hooks:
 * the EE-range hook's sc_p, as plan_reference computes it from the same q_md (only when the hook runs). */
static inline void plan_replayed(plan_t *pl, const double qmd[NJ], int hooks)
{
    if (hooks) plan_cos_sin(pl, qmd);
}

/* The reference at step time t: q_md, qd_md, qdd_md and the capture planner's info (left as is for RNS). */
static void plan_reference(const sr_case_t *c, plan_t *pl, const double q0[NQ], double t, double qmd[NJ],
                           double qdmd[NJ], double qddmd[NJ], double info[2])
{
    const double *z_p = pl->zq + NB;
    memcpy(qmd, z_p, sizeof(double) * NJ);
    plan_cos_sin(pl, z_p);
    if (c->capture) {
        capture_eval(c, pl->d0, q0 + NB, t, pl->zq, pl->zqdot, qddmd, info);
        memcpy(qdmd, pl->zqdot + NB, sizeof(double) * NJ);
    } else {
        planner_reference(c, pl->k_plan, z_p, pl->sc_p, qdmd, qddmd);
    }
}

/* One RK4 step of the plan state from t (qdmd: the rate plan_reference gave at t). */
static void plan_advance(const sr_case_t *c, plan_t *pl, const double q0[NQ], double t, double h,
                         const double qdmd[NJ])
{
    if (c->capture) { /* plan state [q_b; q_md]' = [-G qd_m; qd_m], RK4 */
        double kc[4][NQ], zs[NQ], inf[2];
        memcpy(kc[0], pl->zqdot, sizeof kc[0]);
        for (int st = 1; st < 4; ++st) {
            for (int i = 0; i < NQ; ++i) zs[i] = pl->zq[i] + h * RK4_C[st] * kc[st - 1][i];
            capture_eval(c, pl->d0, q0 + NB, t + RK4_C[st] * h, zs, kc[st], NULL, inf);
        }
        for (int i = 0; i < NQ; ++i)
            pl->zq[i] = pl->zq[i] + h * RK4_W[0] * kc[0][i] + h * RK4_W[1] * kc[1][i] + h * RK4_W[2] * kc[2][i] +
                        h * RK4_W[3] * kc[3][i];
        return;
    }
    /* planner state: q_md' = B(q_md) xi, RK4 */
    double *z_p = pl->zq + NB;
    double kp[4][NJ], zs[NJ], dz[NJ], sc_s[NSC];
    memcpy(kp[0], qdmd, sizeof kp[0]); /* stage 1 = B(q_md,k) xi, already in the reference */
    for (int st = 1; st < 4; ++st) {
        for (int i = 0; i < NJ; ++i) {
            dz[i] = h * RK4_C[st] * kp[st - 1][i];
            zs[i] = z_p[i] + dz[i];
        }
        rotate_cos_sin(pl->sc_p, dz, 1, sc_s);
        planner_rate(c, pl->k_plan, zs, sc_s, kp[st]);
    }
    for (int i = 0; i < NJ; ++i)
        z_p[i] = z_p[i] + h * RK4_W[0] * kp[0][i] + h * RK4_W[1] * kp[1][i] + h * RK4_W[2] * kp[2][i] +
                 h * RK4_W[3] * kp[3][i];
}

/* The RNS planner once at q_md (tests): qd_md and qdd_md. */
void sr_rns_eval_n(const sr_case_t *c, const double q_md[NJ], double qd_md[NJ], double qdd_md[NJ])
{
    double sc_p[NSC] = {1.0, 0.0}, k_plan[NK];
    angles_cos_sin(q_md, 1, sc_p);
    model_constants(c->p_plan, k_plan);
    planner_reference(c, k_plan, q_md, sc_p, qd_md, qdd_md);
}

/* The planned end-effector speed squared of one row [m^2/s^2]: joints at q_md with rates qd_md and base rates
 * Xd_b = -D_b^-1 D_bm qd_md (zero momentum, eq. (43)), v = J [Xd_b; qd_md], |v|^2 = v_x^2 + v_y^2.  |v| does not
 * depend on the base pose: D_b, D_bm (eq. (43)'s rows) are invariant under base translation and rotation, and
 * turning the base by th0 turns Xd_b's translation and v by th0 alike, so D_b, D_bm and J are taken at th0 = 0
 * (ee_speed_rows_k: base_rows' [D_b D_bm] and end_effector's J at th0 = 0, the same numbers, in one call that
 * builds the angle sums once; it takes every angle from sc, so q is zero),
 * from sc_p = cos/sin of [0, q_md] (plan_reference's sc_p, angles_cos_sin's values) and the constants
 * k = model_constants(p).  cache: its m, inv_sqrt_m hold the total mass and 1 / sqrt of it, the same numbers on
 * every row (the caller's running range; m = NaN: none yet).
 *
 * The planar D_b at th0 = 0 is [[m, 0, a], [0, m, b], [a, b, I]] (m the total mass; a = D_b[0][2], b = D_b[1][2]
 * from the kernel) and the tip's Jacobian has J_b = [[1, 0, J_x2], [0, 1, J_y2]].  Xd_b is
 * chol_factor_mass + chol_solve of that D_b, and v the J [Xd_b; qd_md] loop, with the products by those zeros and
 * ones left out: the same operations in the same order on the remaining terms, so the same numbers bit for bit
 * (up to the sign of a zero, which |v|^2 drops), D_b = L L^T with
 *   L = [[r, 0, 0], [0, r, 0], [a r, b r, 1 / l22]],  r = 1 / sqrt(m),  l22 = 1 / sqrt(I - (a r)^2 - (b r)^2),
 * (L's diagonal stored inverted, as chol_factor's), forward y = L^-1 f, backward x = L^-T y (f = -D_bm qd_md).
 * The dropped products 0 * y0, 0 * x1 (chol_solve) and 0 * x0, 0 * x1 (the Jacobian's zeros) are NaN when
 * y0, x0 or x1 is infinite, which made the row NaN: 0 x0 x1 keeps that (0 for finite ones; y0 infinite makes x0
 * infinite or NaN). */
static double ee_speed2(const double p[NP], const double k[NK], const double sc_p[NSC], const double qd_md[NJ],
                        sr_ee_range_t *cache)
{
    static const double q[NQ] = {0.0}; /* the joints' angles enter through sc_p */
    double Dr[NB * NQ], J[2 * NQ];
    KERNEL(ee_speed_rows_k)(sc_p, q, p, k, Dr, J); /* [D_b D_bm] (stride NQ = NV) and J at th0 = 0 */
    double f[NB]; /* f = -D_bm qd_md */
    for (int i = 0; i < NB; ++i) {
        double s = Dr[i * NQ + NB] * qd_md[0];
        for (int j = 1; j < NJ; ++j) s += Dr[i * NQ + NB + j] * qd_md[j];
        f[i] = -s;
    }
    const double m = Dr[0], a = Dr[2], b = Dr[NQ + 2], I = Dr[2 * NQ + 2];
    if (m != cache->m) { /* once per run (m = NaN: every row, NaN alike) */
        cache->m = m;
        cache->inv_sqrt_m = 1.0 / sqrt(m);
    }
    const double rm = cache->inv_sqrt_m, l20 = a * rm, l21 = b * rm;
    const double l22 = 1.0 / sqrt(I - l20 * l20 - l21 * l21);
    const double y0 = f[0] * rm, y1 = f[1] * rm, y2 = (f[2] - l20 * y0 - l21 * y1) * l22; /* y = L^-1 f */
    const double x2 = y2 * l22, x1 = (y1 - l21 * x2) * rm, x0 = (y0 - l20 * x2) * rm;   /* Xd_b = L^-T y */
    double v0 = x0 + J[2] * x2, v1 = x1 + J[NQ + 2] * x2; /* v = J_b Xd_b + J_m qd_md, eq. (50)'s v_E */
    for (int j = 0; j < NJ; ++j) { v0 += J[NB + j] * qd_md[j]; v1 += J[NQ + NB + j] * qd_md[j]; }
    return v0 * v0 + v1 * v1 + 0.0 * x0 * x1;
}

/* One row into the running range r of the speed squared (engine.h sr_ee_range_t): a NaN row makes the range
 * NaN, as NumPy's min and max. */
static inline void ee_range_add(double s2, sr_ee_range_t *r)
{
    r->nan |= isnan(s2);
    if (s2 < r->lo2) r->lo2 = s2;
    if (s2 > r->hi2) r->hi2 = s2;
}

/* The planned end-effector speed of n rows (engine.h); speed (n) and/or range = [min, max] of it may be NULL.
 * The range is the sqrt of the extreme squared speeds: sqrt is monotone under rounding, so it equals
 * [min(speed), max(speed)] bit for bit, with one sqrt per run instead of one per row. */
void sr_planned_ee_speed_n(const double p[NP], long n, const double *q_b, long q_b_stride, const double *q_md,
                         const double *qd_md, double *speed, double range[2])
{
    sr_ee_range_t rg = {INFINITY, -INFINITY, 0, NAN, NAN};
    double k_p[NK];
    model_constants(p, k_p);
    for (long k = 0; k < n; ++k) {
        double sc_p[NSC] = {1.0, 0.0}; /* th0 = 0, as plan_reference's sc_p */
        angles_cos_sin(q_md + NJ * k, 1, sc_p); /* th1..thn = q_md */
        /* + 0 th0: a NaN or Inf base angle still makes the row NaN (cos th0 did; +-0 leaves s2 >= 0 as is) */
        const double s2 = ee_speed2(p, k_p, sc_p, qd_md + NJ * k, &rg) + 0.0 * q_b[k * q_b_stride + 2];
        if (speed) speed[k] = sqrt(s2);
        ee_range_add(s2, &rg);
    }
    if (range) {
        range[0] = n && !rg.nan ? sqrt(rg.lo2) : NAN;
        range[1] = n && !rg.nan ? sqrt(rg.hi2) : NAN;
    }
}

/* sr_run_n's hook at kept row k (rec->ee_range, engine.h): the row's planned end-effector speed into the
 * running range, as sr_planned_ee_speed_n computes it over the recorded rows afterwards, bit for bit: the
 * cos/sin of [0, q_md] are the plan's reference (plan_reference's sc_p), angles_cos_sin's values, which
 * sr_planned_ee_speed_n computes itself; k_p = model_constants(p), once per run.  The base pose does not enter
 * (ee_speed2). */
static void ee_range_row(const double p[NP], const double k_p[NK], const plan_t *pl, const double qdmd[NJ],
                         sr_ee_range_t *r)
{
    ee_range_add(ee_speed2(p, k_p, pl->sc_p, qdmd, r), r);
}

#else /* ------------------------------------------- spatial base-kind hooks */

/* q with the base frame at the origin (identity attitude) and joints q_m: D and G depend on th only (theory.md §10.2). */
static inline void neutral_base(const double q_m[NJ], double q[NQ])
{
    for (int i = 0; i < QJ; ++i) q[i] = 0.0;
    q[6] = 1.0; /* quat (x, y, z, w) = (0, 0, 0, 1) */
    for (int i = 0; i < NJ; ++i) q[QJ + i] = q_m[i];
}

/* D_b = [[m 1, -[h]x], [[h]x, I_O]] (rows 1..6 of D, stride NV: m the total mass, h = m c its first moment,
 * I_O the rotational inertia about the base origin, base frame) solved in closed form (theory.md eq. (79)):
 * D_b [x; y] = [F; N] gives y = I_C^-1 (N - h x F / m), x = (F + h x y) / m, with I_C = I_O + [h]x^2 / m the
 * rotational inertia about the CoM (the 3-D parallel-axis rule), here its 3 x 3 Cholesky factor. */
typedef struct {
    double m, h[3], Lc[9];
} base_inverse_t;

static void base_inverse(const double Dr[NB * NV], base_inverse_t *bi)
{
    const double m = Dr[0], *h = bi->h;
    bi->m = m;
    bi->h[0] = Dr[1 * NV + 5], bi->h[1] = -Dr[0 * NV + 5], bi->h[2] = Dr[0 * NV + 4];
    const double hh = h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 3; ++k) /* [h]x^2 = h h^T - |h|^2 1 */
            bi->Lc[r * 3 + k] = Dr[(3 + r) * NV + 3 + k] + (h[r] * h[k] - (r == k ? hh : 0.0)) / m;
    chol_factor(bi->Lc, 3);
}

/* b = D_b^-1 b in place (b = [F; N], 6). */
static void base_solve(const base_inverse_t *bi, double b[NB])
{
    const double *h = bi->h, m = bi->m;
    double y[3] = {b[3] - (h[1] * b[2] - h[2] * b[1]) / m, b[4] - (h[2] * b[0] - h[0] * b[2]) / m,
                   b[5] - (h[0] * b[1] - h[1] * b[0]) / m};
    chol_solve(bi->Lc, 3, y);
    b[0] = (b[0] + (h[1] * y[2] - h[2] * y[1])) / m;
    b[1] = (b[1] + (h[2] * y[0] - h[0] * y[2])) / m;
    b[2] = (b[2] + (h[0] * y[1] - h[1] * y[0])) / m;
    b[3] = y[0], b[4] = y[1], b[5] = y[2];
}

/* G = D_b^-1 D_bm (6 x n, eq. (65)) by base_solve, from Dr = rows 1..6 of the planner model's D (p_plan, theory.md §1.5;
 * stride NV) at the neutral base pose; its rows 3-5 are the attitude rows G_w (w_b = -G_w dth at zero momentum). */
static void rns_coupling(const double Dr[NB * NV], base_inverse_t *bi, double G[NB][NJ])
{
    base_inverse(Dr, bi);
    for (int col = 0; col < NJ; ++col) {
        double b[NB];
        for (int i = 0; i < NB; ++i) b[i] = Dr[i * NV + NB + col];
        base_solve(bi, b);
        for (int i = 0; i < NB; ++i) G[i][col] = b[i];
    }
}

/* qd = P xi with P = I - G_w^+ G_w, G_w^+ = G_w^T (G_w G_w^T)^-1 (theory.md eq. (66)), G_w the rows
 * c->att_rows[0..nr-1] of G (rows 4-6; the w_z row alone for a chain that stays planar, as the planner's
 * ``rows``): Gw receives them, M the Cholesky factor of G_w G_w^T (nr x nr, stride nr) and
 * y = (G_w G_w^T)^-1 G_w xi, so qd = xi - G_w^T y. */
static void rns_project(const sr_case_t *c, const double G[NB][NJ], const double xi[NJ], double Gw[NR][NJ],
                        double M[NR * NR], double y[NR], double qd[NJ])
{
    const int nr = c->n_att_rows;
    for (int a = 0; a < nr; ++a)
        for (int j = 0; j < NJ; ++j) Gw[a][j] = G[c->att_rows[a]][j];
    for (int a = 0; a < nr; ++a) {
        double s = 0.0;
        for (int j = 0; j < NJ; ++j) s += Gw[a][j] * xi[j];
        y[a] = s;
        for (int b = 0; b < nr; ++b) {
            double m = 0.0;
            for (int j = 0; j < NJ; ++j) m += Gw[a][j] * Gw[b][j];
            M[a * nr + b] = m;
        }
    }
    chol_factor(M, nr);
    chol_solve(M, nr, y);
    for (int j = 0; j < NJ; ++j) {
        double s = xi[j];
        for (int a = 0; a < nr; ++a) s -= Gw[a][j] * y[a];
        qd[j] = s;
    }
}

/* qd_md = P(q_md) xi (planner state rate). */
static void planner_rate(const sr_case_t *c, const double q_md[NJ], double qd_md[NJ])
{
    double q[NQ], D[NV * NV], G[NB][NJ], Gw[NR][NJ], M[NR * NR], y[NR];
    base_inverse_t bi;
    neutral_base(q_md, q);
    KERNEL(mass_matrix)(q, c->p_plan, D);
    rns_coupling(D, &bi, G);
    rns_project(c, G, c->xi, Gw, M, y, qd_md);
}

/* qd_md = P xi and qdd_md = Pdot xi (theory.md eqs. (66), (70)), Pdot = -G_w^+ Gdot_w P - (G_w^+ Gdot_w P)^T
 * (eq. (69)) with Gdot_w = sum_j dG_w/dth_j qd_md,j (eq. (68)), dG/dth_j = D_b^-1 (dD_bm/dth_j - dD_b/dth_j G)
 * (eq. (67)).  dG/dth_j is linear in dD/dth_j, so the sum is taken first: Gdot = D_b^-1 (Ddot_bm - Ddot_b G),
 * Ddot = sum_j dD/dth_j qd_md,j (rows 1..6), which the kernel base_rows_rate gives in one forward-mode pass
 * along qd_md (no n partial matrices).  With y = M^-1 G_w xi (rns_project):
 *   qdd_md = -G_w^T M^-1 (Gdot_w qd_md) - P Gdot_w^T y. */
static void planner_reference(const sr_case_t *c, const double q_md[NJ], double qd_md[NJ], double qdd_md[NJ])
{
    double q[NQ], v[NV], D[NV * NV], G[NB][NJ], Gw[NR][NJ], M[NR * NR], y[NR], Dr[NB * NV], Dd[NB * NV], Gd[NR][NJ];
    base_inverse_t bi;
    const int nr = c->n_att_rows;
    neutral_base(q_md, q);
    KERNEL(mass_matrix)(q, c->p_plan, D);
    rns_coupling(D, &bi, G);
    rns_project(c, G, c->xi, Gw, M, y, qd_md);
    for (int i = 0; i < NV; ++i) v[i] = i < NB ? 0.0 : qd_md[i - NB]; /* the direction dth = qd_md */
    KERNEL(base_rows_rate)(q, v, c->p_plan, Dr, Dd);
    for (int col = 0; col < NJ; ++col) { /* column col of Gdot = D_b^-1 (Ddot_bm - Ddot_b G) */
        double b[NB];
        coupling_partial_rhs(Dd, G, col, b);
        base_solve(&bi, b);
        for (int r = 0; r < nr; ++r) Gd[r][col] = b[c->att_rows[r]];
    }
    double a[NR], w[NJ], bw[NR];
    for (int r = 0; r < nr; ++r) {
        double s = 0.0;
        for (int j = 0; j < NJ; ++j) s += Gd[r][j] * qd_md[j];
        a[r] = s;
    }
    chol_solve(M, nr, a);
    for (int j = 0; j < NJ; ++j) {
        double s = 0.0;
        for (int r = 0; r < nr; ++r) s += Gd[r][j] * y[r];
        w[j] = s;
    }
    for (int r = 0; r < nr; ++r) {
        double s = 0.0;
        for (int j = 0; j < NJ; ++j) s += Gw[r][j] * w[j];
        bw[r] = s;
    }
    chol_solve(M, nr, bw);
    for (int j = 0; j < NJ; ++j) {
        double s = w[j];
        for (int r = 0; r < nr; ++r) s += Gw[r][j] * (a[r] - bw[r]);
        qdd_md[j] = -s;
    }
}

/* Base-kind hook: [p (3), L (3), T], the momentum about the inertial origin in the inertial frame and the
 * kinetic energy (SpatialRobot.momentum, .kinetic_energy). */
static inline void base_momentum(const double p[NP], const double D[NV * NV], const double x[NX], double out[NMOM + 1])
{
    /* from D = D(q) (theory.md §10 "Momentum"): [P_b; L_b] = (D nu)_b, P = R P_b, L = R L_b + r0 x P, T = nu^T D nu / 2
     * (the kernel momentum_energy computes the same from the bodies' twists) */
    (void)p;
    const double *q = x, *v = x + NQ, *qv = x + 3;
    double mb[NB], R[3][3], T = 0.0;
    for (int i = 0; i < NV; ++i) {
        double s = 0.0;
        for (int k = 0; k < NV; ++k) s += D[i * NV + k] * v[k];
        if (i < NB) mb[i] = s;
        T += v[i] * s;
    }
    {   /* R(quat), quat = (x, y, z, w) */
        const double a = qv[0], b = qv[1], cz = qv[2], w = qv[3];
        R[0][0] = 1 - 2 * (b * b + cz * cz), R[0][1] = 2 * (a * b - w * cz), R[0][2] = 2 * (a * cz + w * b);
        R[1][0] = 2 * (a * b + w * cz), R[1][1] = 1 - 2 * (a * a + cz * cz), R[1][2] = 2 * (b * cz - w * a);
        R[2][0] = 2 * (a * cz - w * b), R[2][1] = 2 * (b * cz + w * a), R[2][2] = 1 - 2 * (a * a + b * b);
    }
    for (int i = 0; i < 3; ++i) {
        out[i] = R[i][0] * mb[0] + R[i][1] * mb[1] + R[i][2] * mb[2];
        out[3 + i] = R[i][0] * mb[3] + R[i][1] * mb[4] + R[i][2] * mb[5];
    }
    out[3] += q[1] * out[2] - q[2] * out[1];
    out[4] += q[2] * out[0] - q[0] * out[2];
    out[5] += q[0] * out[1] - q[1] * out[0];
    out[6] = 0.5 * T;
}

/* Base-kind hook: the base attitude deviation of q from q0 [rad], the angle of R0(0)^T R0(t) in [0, pi]:
 * d = conj(quat0) (x) quat = (v, w) (x, y, z, w scalar last), angle = 2 atan2(|v|, |w|) (|w|: d and -d are
 * one rotation), accurate at small angles where acos(w) is not (model.family.attitude_angle in NumPy). */
static inline double attitude_deviation(const double q0[NQ], const double q[NQ])
{
    const double ax = -q0[3], ay = -q0[4], az = -q0[5], aw = q0[6]; /* conj(quat0) */
    const double bx = q[3], by = q[4], bz = q[5], bw = q[6];
    const double vx = aw * bx + bw * ax + (ay * bz - az * by);
    const double vy = aw * by + bw * ay + (az * bx - ax * bz);
    const double vz = aw * bz + bw * az + (ax * by - ay * bx);
    const double w = aw * bw - (bx * ax + by * ay + bz * az);
    return 2.0 * atan2(sqrt(vx * vx + vy * vy + vz * vz), fabs(w));
}

/* Base-kind hook: one Runge-Kutta-Munthe-Kaas step of order 4 on SE(3) x R^n of theory.md eq. (62), exactly
 * spacerobot.sim.rk4.lie_rk4_step with SpatialRobot.integrate as the exponential map (theory.md
 * §10.7): stage configurations q_i = integrate(q, Omega_i), Omega_i = h a_i,i-1 K_i-1,
 * K_j = v_j + 1/2 [Omega_j, v_j] + 1/12 [Omega_j, [Omega_j, v_j]] on the base twist (joints Euclidean),
 * velocities by the same tableau; q_k+1 = integrate(q, h sum w_j K_j) (quaternion renormalised).
 * On entry D, hv hold D(q_k), h(q_k, v_k) (stage 1; clobbered). */
static void plant_step(const double p[NP], const double k[NK], const double x[NX], const pose_t *ps,
                       const double tau[NJ], double h, double D[NV * NV], double hv[NV], const mass_factor_t *f1,
                       double xn[NX], mass_diag_t *md)
{
    (void)ps;
    (void)k;
    (void)f1; /* the Lie step factors D(q_k) itself, as lie_rk4_step */
    const double *q = x, *v = x + NQ;
    double K[4][NV], A[4][NV], om[NV], xs[NX];
    for (int st = 0; st < 4; ++st) {
        const double *vi = v;
        if (st > 0) { /* RK4_A is sub-diagonal with a_i,i-1 = RK4_C[i] */
            const double ha = h * RK4_C[st];
            for (int i = 0; i < NV; ++i) {
                om[i] = ha * K[st - 1][i];
                xs[NQ + i] = v[i] + ha * A[st - 1][i];
            }
            lie_integrate(q, om, NJ, xs);
            vi = xs + NQ;
            KERNEL(mass_bias)(xs, vi, p, D, hv);
        }
        accelerations(D, hv, tau, A[st], md);
        memcpy(K[st], vi, sizeof K[st]);
        if (st > 0) { /* dexp^-1 truncated at order 4 */
            double b1[6], b2[6];
            motion_cross(om, vi, b1);
            motion_cross(om, b1, b2);
            for (int i = 0; i < 6; ++i) K[st][i] += 0.5 * b1[i] + b2[i] / 12.0;
        }
    }
    for (int i = 0; i < NV; ++i)
        om[i] = h * RK4_W[0] * K[0][i] + h * RK4_W[1] * K[1][i] + h * RK4_W[2] * K[2][i] + h * RK4_W[3] * K[3][i];
    lie_integrate(q, om, NJ, xn);
    for (int i = 0; i < NV; ++i)
        xn[NQ + i] = v[i] + (h * RK4_W[0] * A[0][i] + h * RK4_W[1] * A[1][i] + h * RK4_W[2] * A[2][i] +
                             h * RK4_W[3] * A[3][i]);
}

/* ------------------------------------------------- spatial capture planner
 * theory.md §10 eqs. (71)-(78); the same algorithm as spacerobot.plan.capture.SpatialCapturePlanner (its
 * docstrings for the derivation).  Plan state z = q_md (n); the planned configuration is a function of it. */

/* q_p(z) = [r_cm - R0(0) c_b(z), quat(0), z] (eq. (74)), on the planner's model; Xb: scratch for the body poses. */
static void capture3_configuration(const sr_case_t *c, const double z[NJ], double q[NQ], double Xb[12 * (NJ + 1)])
{
    double cb[3] = {0.0, 0.0, 0.0}, m = 0.0;
    neutral_base(z, q);
    KERNEL(body_poses)(q, c->p_plan, Xb); /* c_b: the system CoM with the base at the neutral pose */
    for (int b = 0; b <= NJ; ++b) {
        const double *o = Xb + 12 * b, *R = o + 3, *com = c->body_com + 3 * b;
        for (int i = 0; i < 3; ++i) cb[i] += c->body_mass[b] * (o[i] + (R[3 * i] * com[0] + R[3 * i + 1] * com[1] + R[3 * i + 2] * com[2]));
    }
    for (int b = 0; b <= NJ; ++b) m += c->body_mass[b];
    for (int i = 0; i < 3; ++i) cb[i] /= m;
    for (int i = 0; i < 3; ++i)
        q[i] = c->cap_rcm[i] - (c->cap_R0[3 * i] * cb[0] + c->cap_R0[3 * i + 1] * cb[1] + c->cap_R0[3 * i + 2] * cb[2]);
    for (int i = 0; i < 4; ++i) q[3 + i] = c->cap_quat0[i];
}

/* Rows 1-3 of dJ/dt (eq. (76)) along nu = [v_b, w_b, qd] at the body poses Xb, end effector at rE. */
static void capture3_jacobian_rate(const sr_case_t *c, const double Xb[12 * (NJ + 1)], const double nu[NV],
                                   const double rE[3], double Jd[3][NV])
{
    const double *r0 = Xb, *R0 = Xb + 3, *qd = nu + 6;
    double a[NJ][3], wj[NJ][3], w0[3], v0[3];
    for (int j = 0; j < NJ; ++j) {
        const double *R = Xb + 12 * (j + 1) + 3, *ax = c->joint_axis + 3 * j;
        for (int i = 0; i < 3; ++i) a[j][i] = R[3 * i] * ax[0] + R[3 * i + 1] * ax[1] + R[3 * i + 2] * ax[2];
    }
    for (int i = 0; i < 3; ++i) {
        w0[i] = R0[3 * i] * nu[3] + R0[3 * i + 1] * nu[4] + R0[3 * i + 2] * nu[5];
        v0[i] = R0[3 * i] * nu[0] + R0[3 * i + 1] * nu[1] + R0[3 * i + 2] * nu[2];
    }
    for (int j = 0; j < NJ; ++j) /* w_j = w_0 + sum_{k <= j} a_k qd_k */
        for (int i = 0; i < 3; ++i) wj[j][i] = (j ? wj[j - 1][i] : w0[i]) + a[j][i] * qd[j];
#define CROSS(u, v, out) ((out)[0] = (u)[1] * (v)[2] - (u)[2] * (v)[1], (out)[1] = (u)[2] * (v)[0] - (u)[0] * (v)[2], \
                          (out)[2] = (u)[0] * (v)[1] - (u)[1] * (v)[0])
    double vE[3], tmp[3], d[3];
    /* vel(x, upto) = v0 + w0 x (x - r0) + sum_{j < upto} qd_j a_j x (x - o_j) */
#define VEL(x, upto, out) do { \
        for (int i_ = 0; i_ < 3; ++i_) d[i_] = (x)[i_] - r0[i_]; \
        CROSS(w0, d, tmp); \
        for (int i_ = 0; i_ < 3; ++i_) (out)[i_] = v0[i_] + tmp[i_]; \
        for (int j_ = 0; j_ < (upto); ++j_) { \
            const double *o_ = Xb + 12 * (j_ + 1); \
            for (int i_ = 0; i_ < 3; ++i_) d[i_] = (x)[i_] - o_[i_]; \
            CROSS(a[j_], d, tmp); \
            for (int i_ = 0; i_ < 3; ++i_) (out)[i_] += qd[j_] * tmp[i_]; \
        } \
    } while (0)
    VEL(rE, NJ, vE);
    const double W0[3][3] = {{0.0, -w0[2], w0[1]}, {w0[2], 0.0, -w0[0]}, {-w0[1], w0[0], 0.0}};
    double rel[3], drel[3];
    for (int i = 0; i < 3; ++i) { rel[i] = rE[i] - r0[i]; drel[i] = vE[i] - v0[i]; }
    const double Sd[3][3] = {{0.0, -drel[2], drel[1]}, {drel[2], 0.0, -drel[0]}, {-drel[1], drel[0], 0.0}};
    const double Sr[3][3] = {{0.0, -rel[2], rel[1]}, {rel[2], 0.0, -rel[0]}, {-rel[1], rel[0], 0.0}};
    for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) {
            double wr = 0.0, sdr = 0.0, srwr = 0.0;
            for (int l = 0; l < 3; ++l) {
                wr += W0[i][l] * R0[3 * l + k];
                sdr += Sd[i][l] * R0[3 * l + k];
                double wr_lk = 0.0;
                for (int m = 0; m < 3; ++m) wr_lk += W0[l][m] * R0[3 * m + k];
                srwr += Sr[i][l] * wr_lk;
            }
            Jd[i][k] = wr;              /* [w0]x R0 */
            Jd[i][3 + k] = -(sdr + srwr); /* -([drel]x R0 + [rel]x [w0]x R0) */
        }
    for (int j = 0; j < NJ; ++j) {
        double ad[3], oj_dot[3], t1[3], t2[3], e1[3], e2[3];
        const double *oj = Xb + 12 * (j + 1);
        CROSS(wj[j], a[j], ad);
        VEL(oj, j, oj_dot);
        for (int i = 0; i < 3; ++i) { e1[i] = rE[i] - oj[i]; e2[i] = vE[i] - oj_dot[i]; }
        CROSS(ad, e1, t1);
        CROSS(a[j], e2, t2);
        for (int i = 0; i < 3; ++i) Jd[i][6 + j] = t1[i] + t2[i];
    }
#undef VEL
#undef CROSS
}

/* qd_md (eq. (75)) at time t and plan state z and, if qdd != NULL, qdd_md (eq. (77)); info = [sigma_min, lambda]. */
static void capture3_eval(const sr_case_t *c, double t, const double z[NJ], double qd[NJ], double *qdd, double info[2])
{
    double q[NQ], Xb[12 * (NJ + 1)], X[12], J[6 * NV], D[NV * NV], Lb[NB * NB], G[NB][NJ];
    double dD[NJ * NV * NV];
    capture3_configuration(c, z, q, Xb);
    KERNEL(end_effector)(q, c->p_plan, X, J);
    KERNEL(mass_matrix)(q, c->p_plan, D);
    if (qdd) KERNEL(mass_matrix_partials)(q, c->p_plan, dD);
    coupling_matrix(D, Lb, G); /* G = D_b^-1 D_bm, eq. (65) */
    const double(*Gw)[NJ] = G + 3;
    double Js[3][NJ], M3[9], Gp[NJ][3], P[NJ][NJ];
    for (int a = 0; a < 3; ++a) /* J*_v = (J_m - J_b G)[0:3], eq. (72) */
        for (int j = 0; j < NJ; ++j) {
            double v = J[a * NV + 6 + j], s = 0.0;
            for (int k = 0; k < 6; ++k) s += J[a * NV + k] * G[k][j];
            Js[a][j] = v - s;
        }
    /* P = I - G_w^+ G_w, G_w^+ = G_w^T (G_w G_w^T)^-1 (eq. (66)) */
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
            double m = 0.0;
            for (int j = 0; j < NJ; ++j) m += Gw[a][j] * Gw[b][j];
            M3[a * 3 + b] = m;
        }
    chol_factor(M3, 3);
    for (int j = 0; j < NJ; ++j) {
        double col[3] = {Gw[0][j], Gw[1][j], Gw[2][j]};
        chol_solve(M3, 3, col);
        for (int a = 0; a < 3; ++a) Gp[j][a] = col[a];
    }
    for (int i = 0; i < NJ; ++i)
        for (int j = 0; j < NJ; ++j) {
            double s = 0.0;
            for (int a = 0; a < 3; ++a) s += Gp[i][a] * Gw[a][j];
            P[i][j] = (i == j ? 1.0 : 0.0) - s;
        }
    /* sigma: smallest singular value of the row-normalised A = [G_w; J*_v] (eq. (54)) */
    double A[6][NJ], An[6][NJ], norms[6], K6[36], mu, e[6];
    for (int j = 0; j < NJ; ++j)
        for (int a = 0; a < 3; ++a) { A[a][j] = Gw[a][j]; A[3 + a][j] = Js[a][j]; }
    for (int i = 0; i < 6; ++i) {
        double nn = 0.0;
        for (int j = 0; j < NJ; ++j) nn += A[i][j] * A[i][j];
        norms[i] = sqrt(nn);
        for (int j = 0; j < NJ; ++j) An[i][j] = A[i][j] / norms[i];
    }
    for (int i = 0; i < 6; ++i)
        for (int k = 0; k < 6; ++k) {
            double v = 0.0;
            for (int j = 0; j < NJ; ++j) v += An[i][j] * An[k][j];
            K6[i * 6 + k] = v;
        }
    sym_min_eig(6, K6, &mu, e);
    const double sigma = sqrt(mu > 0.0 ? mu : 0.0);
    double lam2, dlam2;
    capture_damping(c, sigma, &lam2, &dlam2);
    double pdes[3], vdes[3], ades[3], v[3], w[NJ], B[3][NJ], M[9], Mf[9], y[3];
    int piv[3];
    capture_path3(c, t, pdes, vdes, ades);
    for (int i = 0; i < 3; ++i) v[i] = vdes[i] + c->capture_gain * (pdes[i] - X[i]); /* v = pd_d + K (p_d - p) */
    for (int j = 0; j < NJ; ++j) w[j] = -c->null_gain * (z[j] - c->cap_qm0[j]);
    for (int a = 0; a < 3; ++a) /* B = J*_v P */
        for (int j = 0; j < NJ; ++j) {
            double s = 0.0;
            for (int k = 0; k < NJ; ++k) s += Js[a][k] * P[k][j];
            B[a][j] = s;
        }
    for (int a = 0; a < 3; ++a) { /* M = B B^T + lam^2 I, y = M^-1 (v - B w) */
        double s = 0.0;
        for (int j = 0; j < NJ; ++j) s += B[a][j] * w[j];
        y[a] = v[a] - s;
        for (int b = 0; b < 3; ++b) {
            double m = 0.0;
            for (int j = 0; j < NJ; ++j) m += B[a][j] * B[b][j];
            M[a * 3 + b] = m + (a == b ? lam2 : 0.0);
        }
    }
    memcpy(Mf, M, sizeof M);
    lu_factor(Mf, 3, piv);
    lu_solve(Mf, 3, piv, y);
    for (int i = 0; i < NJ; ++i) { /* qd = P w + B^T y, eq. (75) */
        double s = 0.0, s2 = 0.0;
        for (int k = 0; k < NJ; ++k) s += P[i][k] * w[k];
        for (int a = 0; a < 3; ++a) s2 += B[a][i] * y[a];
        qd[i] = s + s2;
    }
    info[0] = sigma;
    info[1] = sqrt(lam2);
    if (!qdd) return;

    /* d/dt along the plan (eq. (77)): nu = [-G qd; qd], Gdot = sum_j dG/dth_j qd_j = D_b^-1 (Ddot_bm - Ddot_b G) */
    double nu[NV], Dd[NB * NV], Gd[NB][NJ], Jd[3][NV], Jsd[3][NJ], Pd[NJ][NJ], Bd[3][NJ];
    for (int i = 0; i < 6; ++i) {
        double s = 0.0;
        for (int j = 0; j < NJ; ++j) s += G[i][j] * qd[j];
        nu[i] = -s;
    }
    for (int j = 0; j < NJ; ++j) nu[6 + j] = qd[j];
    for (int i = 0; i < NB; ++i)
        for (int k = 0; k < NV; ++k) {
            double s = 0.0;
            for (int j = 0; j < NJ; ++j) s += dD[j * NV * NV + i * NV + k] * qd[j];
            Dd[i * NV + k] = s;
        }
    for (int col = 0; col < NJ; ++col) {
        double b[NB];
        coupling_matrix_partial(Dd, Lb, G, col, b);
        for (int i = 0; i < NB; ++i) Gd[i][col] = b[i];
    }
    KERNEL(body_poses)(q, c->p_plan, Xb); /* at q_p itself: the Jacobian's rate, eq. (76) */
    capture3_jacobian_rate(c, Xb, nu, X, Jd);
    for (int a = 0; a < 3; ++a) /* J*_v' = (J_m' - J_b' G - J_b G')[0:3] */
        for (int j = 0; j < NJ; ++j) {
            double s = 0.0;
            for (int k = 0; k < 6; ++k) s += Jd[a][k] * G[k][j] + J[a * NV + k] * Gd[k][j];
            Jsd[a][j] = Jd[a][6 + j] - s;
        }
    {   /* Pdot = -X - X^T, X = G_w^+ Gdot_w P (eq. (69)) */
        double GG[NJ][NJ], Xm[NJ][NJ];
        for (int i = 0; i < NJ; ++i)
            for (int j = 0; j < NJ; ++j) {
                double s = 0.0;
                for (int a = 0; a < 3; ++a) s += Gp[i][a] * Gd[3 + a][j];
                GG[i][j] = s;
            }
        for (int i = 0; i < NJ; ++i)
            for (int j = 0; j < NJ; ++j) {
                double s = 0.0;
                for (int k = 0; k < NJ; ++k) s += GG[i][k] * P[k][j];
                Xm[i][j] = s;
            }
        for (int i = 0; i < NJ; ++i)
            for (int j = 0; j < NJ; ++j) Pd[i][j] = -Xm[i][j] - Xm[j][i];
    }
    for (int a = 0; a < 3; ++a) /* Bdot = J*_v' P + J*_v Pdot */
        for (int j = 0; j < NJ; ++j) {
            double s = 0.0;
            for (int k = 0; k < NJ; ++k) s += Jsd[a][k] * P[k][j] + Js[a][k] * Pd[k][j];
            Bd[a][j] = s;
        }
    double vdot[3], wd[NJ], lam2d = 0.0, rd[3], yd[3];
    for (int a = 0; a < 3; ++a) {
        double s = 0.0;
        for (int j = 0; j < NJ; ++j) s += Js[a][j] * qd[j];
        vdot[a] = ades[a] + c->capture_gain * (vdes[a] - s);
    }
    for (int j = 0; j < NJ; ++j) wd[j] = -c->null_gain * qd[j];
    if (lam2 > 0.0 && sigma > 1e-12) { /* eq. (78), SIGMA_FLOOR of capture.py */
        double Ad[6][NJ], And[6][NJ], ea[NJ] = {0.0}, ead[NJ] = {0.0}, sd = 0.0;
        for (int j = 0; j < NJ; ++j)
            for (int a = 0; a < 3; ++a) { Ad[a][j] = Gd[3 + a][j]; Ad[3 + a][j] = Jsd[a][j]; }
        for (int i = 0; i < 6; ++i) {
            double pr = 0.0;
            for (int j = 0; j < NJ; ++j) pr += An[i][j] * Ad[i][j];
            for (int j = 0; j < NJ; ++j) And[i][j] = (Ad[i][j] - pr * An[i][j]) / norms[i];
        }
        for (int j = 0; j < NJ; ++j)
            for (int i = 0; i < 6; ++i) { ea[j] += e[i] * An[i][j]; ead[j] += e[i] * And[i][j]; }
        for (int j = 0; j < NJ; ++j) sd += ead[j] * ea[j];
        lam2d = dlam2 * (2.0 * sd) / (2.0 * sigma);
    }
    for (int a = 0; a < 3; ++a) { /* rd - Md y, rd = vd - Bd w - B wd, Md = Bd B^T + B Bd^T + lam2' I */
        double s = vdot[a];
        for (int j = 0; j < NJ; ++j) s -= Bd[a][j] * w[j] + B[a][j] * wd[j];
        rd[a] = s;
        for (int b = 0; b < 3; ++b) {
            double md = a == b ? lam2d : 0.0;
            for (int j = 0; j < NJ; ++j) md += Bd[a][j] * B[b][j] + B[a][j] * Bd[b][j];
            rd[a] -= md * y[b];
        }
        yd[a] = rd[a];
    }
    lu_solve(Mf, 3, piv, yd);
    for (int i = 0; i < NJ; ++i) { /* qdd = Pd w + P wd + Bd^T y + B^T yd */
        double s = 0.0;
        for (int k = 0; k < NJ; ++k) s += Pd[i][k] * w[k] + P[i][k] * wd[k];
        for (int a = 0; a < 3; ++a) s += Bd[a][i] * y[a] + B[a][i] * yd[a];
        qdd[i] = s;
    }
}

/* Base-kind hook: the planner's state q_md (3-D RNS, or the 3-D capture planner's, eq. (74)). */
typedef struct {
    double z[NJ];
} plan_t;

static void plan_init(const sr_case_t *c, const double q0[NQ], plan_t *pl)
{
    (void)c;
    memcpy(pl->z, q0 + QJ, sizeof(double) * NJ);
}

static void plan_reference(const sr_case_t *c, plan_t *pl, const double q0[NQ], double t, double qmd[NJ],
                           double qdmd[NJ], double qddmd[NJ], double info[2])
{
    (void)q0;
    memcpy(qmd, pl->z, sizeof(double) * NJ);
    if (c->capture)
        capture3_eval(c, t, pl->z, qdmd, qddmd, info);
    else
        planner_reference(c, pl->z, qdmd, qddmd);
}

/* Base-kind hook: nothing of a replayed row is left in the 3-D plan state (no row hook reads it). */
static inline void plan_replayed(plan_t *pl, const double qmd[NJ], int hooks) { (void)pl, (void)qmd, (void)hooks; }

static void plan_advance(const sr_case_t *c, plan_t *pl, const double q0[NQ], double t, double h,
                         const double qdmd[NJ])
{
    (void)q0;
    double kp[4][NJ], zs[NJ], inf[2];
    memcpy(kp[0], qdmd, sizeof kp[0]); /* stage 1: the rate of the reference at t */
    for (int st = 1; st < 4; ++st) {
        for (int i = 0; i < NJ; ++i) zs[i] = pl->z[i] + h * RK4_C[st] * kp[st - 1][i];
        if (c->capture)
            capture3_eval(c, t + RK4_C[st] * h, zs, kp[st], NULL, inf);
        else
            planner_rate(c, zs, kp[st]);
    }
    for (int i = 0; i < NJ; ++i)
        pl->z[i] = pl->z[i] + h * RK4_W[0] * kp[0][i] + h * RK4_W[1] * kp[1][i] + h * RK4_W[2] * kp[2][i] +
                   h * RK4_W[3] * kp[3][i];
}

void sr_rns_eval_n(const sr_case_t *c, const double q_md[NJ], double qd_md[NJ], double qdd_md[NJ])
{
    planner_reference(c, q_md, qd_md, qdd_md);
}

/* The 3-D capture planner once (tests): qd_md (zdot), qdd_md and info at t and plan state z = q_md. */
int sr_capture_eval_n(const sr_case_t *c, const double q0[NQ], double t, const double z[NJ], double zdot[NJ],
                      double qdd[NJ], double info[2])
{
    (void)q0;
    capture3_eval(c, t, z, zdot, qdd, info);
    return 0;
}

/* sr_run_n's hook of the planned end-effector speed's range: planar only (rec->ee_range is ignored). */
static inline void ee_range_row(const double p[NP], const double k_p[NK], const plan_t *pl, const double qdmd[NJ],
                                sr_ee_range_t *r)
{
    (void)p, (void)k_p, (void)pl, (void)qdmd, (void)r;
}
#endif
/* --------------------------------------------------------------- controller */

/* NFTSM + ADC law, theory.md §4, from the factor f of D (mass_factor) and h at the measured state
 * (D*, h* of eq. (40) from f's blocks).  Writes u and the next ADC estimate. */
static void controller(const sr_case_t *c, const mass_factor_t *f, const double hv[NV], const double q[NQ],
                       const double qd[NV], const double q_md[NJ], const double qd_md[NJ], const double qdd_md[NJ],
                       const double dhat[NJ], double u[NJ], double dhat_next[NJ], double parts[4 * NJ])
{
    double hs[NJ], a[NJ], s[NJ], gs[NJ], e[NJ], ed[NJ];
    /* the powers x^y = exp(y ln x) of all joints, four a call (the law's powers, engine.c; vmath.h):
     * p2[i] = |e_i|^(g1-1), p2[NJ + i] = |ed_i|^(g2-1); ps[i] = |s_i|^r1, ps[NJ + i] = |s_i|^r2 */
    double p2[2 * NJ], ls[NJ], ps[2 * NJ];
    reduced_bias(f, hv, hs);
    for (int i = 0; i < NJ; ++i) {
        e[i] = q[QJ + i] - q_md[i];
        ed[i] = qd[VJ + i] - qd_md[i];
        p2[i] = fabs(e[i]);
        p2[NJ + i] = fabs(ed[i]);
    }
    sr_log_n(p2, p2, 2 * NJ); /* ln 0 = -inf: exp(y ln 0) = 0, as pow for y > 0 */
    law_pow_from_log_n(p2, NJ, c->gamma1 - 1.0, 2 * NJ, c->gamma2 - 1.0);
    for (int i = 0; i < NJ; ++i) {
        /* one power per base: |e|^(g1-1) gives sig(e)^g1 = e |e|^(g1-1); |ed|^(g2-1) gives
         * sig(ed)^g2 = ed |ed|^(g2-1) and sig(ed)^(2-g2) = ed / |ed|^(g2-1) (both 0 at ed = 0: the power is
         * exp(-inf) = 0 there, and the quotient 0 / 0 is taken as its limit 0 below) */
        s[i] = e[i] + e[i] * p2[i] / c->alpha[i] + ed[i] * p2[NJ + i] / c->beta[i]; /* eq. (23) */
        ls[i] = fabs(s[i]);
    }
    sr_log_n(ls, ls, NJ); /* |s|^r1 and |s|^r2 from one logarithm of |s| */
    for (int i = 0; i < NJ; ++i) ps[i] = ps[NJ + i] = ls[i];
    law_pow_from_log_n(ps, NJ, c->r1, 2 * NJ, c->r2);
    for (int i = 0; i < NJ; ++i) {
        const double ae = fabs(e[i]), aed = fabs(ed[i]), pe = p2[i], ped = p2[NJ + i];
        const double sig_ed_2mg2 = aed == 0.0 ? 0.0 : ed[i] / ped;
        double R = (c->mu1[i] * ps[i] + c->mu2[i] * ps[NJ + i]) * (2.0 + 2.0 * max_nan(ae, aed)) *
                   sgn(s[i]); /* eq. (30) */
        double cancel = c->beta[i] / c->gamma2 * sig_ed_2mg2 * (1.0 + c->gamma1 / c->alpha[i] * pe);
        a[i] = qdd_md[i] - cancel - R;
        double Gamma = c->gamma2 / c->beta[i] * ped; /* eq. (28): -> 0 as ed -> 0 since g2 > 1 */
        gs[i] = Gamma * s[i];
    }
    reduced_mass_times(f, a, u); /* u1 = h* + D* a */
    for (int i = 0; i < NJ; ++i) u[i] += hs[i];
    reduced_mass_solve(f, gs); /* sigma = D*^-1 Gamma s */
    for (int i = 0; i < NJ; ++i) {
        double u2 = 0.0;
        dhat_next[i] = dhat[i];
        if (c->adc) {
            double sw;
            if (c->boundary_layer > 0) {
                sw = gs[i] / c->boundary_layer;
                sw = sw > 1.0 ? 1.0 : (sw < -1.0 ? -1.0 : sw);
            } else {
                sw = sgn(gs[i]);
            }
            u2 = -sw * dhat[i];                                /* eq. (32) */
            dhat_next[i] = dhat[i] + c->h * c->epsilon[i] * fabs(gs[i]); /* eq. (33) */
        }
        parts[i] = u[i];
        parts[NJ + i] = u2;
        parts[2 * NJ + i] = s[i];
        parts[3 * NJ + i] = gs[i];
        u[i] = (u[i] + u2) / c->k_ctrl[i];
    }
}

/* Baseline laws on the reduced dynamics, theory.md eqs. (47)-(49), with s = ed + Lambda e:
 *   computed torque: u = k^-1 [D* (qdd_md - Kd ed - Kp e) + h* + u_dz]
 *   linear SMC:      u = k^-1 [D* (qdd_md - Lambda ed - K sat(s / phi)) + h* + u_dz]
 * u_dz: none 0; switching -dhat sgn(s); smooth -dhat tanh(s / w) (the sign that opposes s,
 * as the NFTSM's u2 = -sgn(sigma) dhat).  dhat adapts as eq. (33) with |s| when c->adapt. */
static void baseline_law(const sr_case_t *c, const mass_factor_t *f, const double hv[NV], const double q[NQ],
                         const double qd[NV], const double q_md[NJ], const double qd_md[NJ], const double qdd_md[NJ],
                         const double dhat[NJ], double u[NJ], double dhat_next[NJ], double parts[4 * NJ])
{
    double hs[NJ], a_eq[NJ], a_sw[NJ], s[NJ], dz[NJ], Da_eq[NJ], Da_sw[NJ];
    reduced_bias(f, hv, hs);
    for (int i = 0; i < NJ; ++i) {
        const double e = q[QJ + i] - q_md[i], ed = qd[VJ + i] - qd_md[i];
        s[i] = ed + c->lam[i] * e;
        if (c->law == SR_LAW_COMPUTED_TORQUE) {
            a_eq[i] = qdd_md[i] - c->kd[i] * ed - c->kp[i] * e;
            a_sw[i] = 0.0;
        } else {
            a_eq[i] = qdd_md[i] - c->lam[i] * ed;
            a_sw[i] = -c->reach_gain[i] * sat1(s[i] / c->phi);
        }
        dz[i] = c->dz_inverse == SR_DZI_SWITCHING ? -dhat[i] * sgn(s[i])
                : c->dz_inverse == SR_DZI_SMOOTH  ? -dhat[i] * tanh(s[i] / c->width)
                                                  : 0.0;
        dhat_next[i] = c->adapt ? dhat[i] + c->h * c->epsilon[i] * fabs(s[i]) : dhat[i];
    }
    reduced_mass_times(f, a_eq, Da_eq);
    reduced_mass_times(f, a_sw, Da_sw);
    for (int i = 0; i < NJ; ++i) {
        const double ueq = hs[i] + Da_eq[i], usw = dz[i] + Da_sw[i];
        parts[i] = ueq;
        parts[NJ + i] = usw;
        parts[2 * NJ + i] = s[i];
        parts[3 * NJ + i] = s[i];
        u[i] = (ueq + usw) / c->k_ctrl[i];
    }
}

/* One evaluation of the NFTSM law at (q, qd), with D, h of the controller's model: what sr_run_n does at a step. */
void sr_control_law_n(const sr_case_t *c, const double q[NQ], const double qd[NV], const double q_md[NJ],
                      const double qd_md[NJ], const double qdd_md[NJ], const double dhat[NJ], double u[NJ],
                      double dhat_next[NJ])
{
    double D[NV * NV], hv[NV], parts[4 * NJ];
    mass_diag_t md = {NAN, NAN};
    mass_factor_t f;
    KERNEL(mass_bias)(q, qd, c->p_model, D, hv);
    mass_factor(D, &f, &md);
    controller(c, &f, hv, q, qd, q_md, qd_md, qdd_md, dhat, u, dhat_next, parts);
}

/* tau = DZ(u), eq. (2); a NaN u gives a NaN tau (never a silent zero). */
static void deadzone(const sr_case_t *c, const double u[NJ], double tau[NJ])
{
    for (int i = 0; i < NJ; ++i)
        tau[i] = u[i] > c->dz_plus[i]    ? c->dz_k[i] * (u[i] - c->dz_plus[i])
                 : u[i] < c->dz_minus[i] ? c->dz_k[i] * (u[i] - c->dz_minus[i])
                 : isnan(u[i])           ? u[i]
                                         : 0.0;
}

/* The actuator chain of one step: u saturated at +-u_max (before the dead zone), tau = DZ(u)
 * plus the joint disturbance A sin(2 pi f t + phase), held over [t, t + h). */
static void actuate(const sr_case_t *c, double t, double u[NJ], double tau[NJ])
{
    for (int i = 0; i < NJ; ++i) u[i] = u[i] > c->u_max[i] ? c->u_max[i] : (u[i] < -c->u_max[i] ? -c->u_max[i] : u[i]);
    deadzone(c, u, tau);
    if (c->disturbed)
        for (int i = 0; i < NJ; ++i) tau[i] += c->dist_amp[i] * sin(2.0 * M_PI * c->dist_freq[i] * t + c->dist_phase[i]);
}


/* -------------------------------------------------------------------- loop */

/* Plant only: n_steps steps under a constant tau (benchmarks); x = [q; v]. */
void sr_plant_run_n(const double p[NP], const double x0[NX], const double tau[NJ], double h, long n_steps,
                    double x_final[NX])
{
    double x[NX], D[NV * NV], hv[NV];
    pose_t ps;
    mass_diag_t md = {NAN, NAN};
    double kp[NK];
    memcpy(x, x0, sizeof x);
    model_constants(p, kp);
    for (long k = 0; k < n_steps; ++k) {
        pose_of(x, &ps);
        mass_bias_at(p, kp, x, &ps, D, hv);
        plant_step(p, kp, x, &ps, tau, h, D, hv, NULL, x_final, &md);
        memcpy(x, x_final, sizeof x);
    }
    memcpy(x_final, x, sizeof x);
}

double sr_bench_mass_bias_n(const double q0[NQ], const double qd[NV], const double p[NP], long n)
{
    double q[NQ], D[NV * NV], hv[NV], acc = 0.0;
    memcpy(q, q0, sizeof q);
    for (long k = 0; k < n; ++k) {
        q[QJ] += 1e-9; /* a new state each call: nothing can be hoisted out of the loop */
        KERNEL(mass_bias)(q, qd, p, D, hv);
        acc += D[NV * NV - 1] + hv[NV - 1];
    }
    return acc;
}

long sr_run_n(const sr_case_t *c, const double q0[NQ], const double qd0[NV], sr_record_t *rec, sr_fault_t *fault)
{
    const double h = c->h;
    const int replay = c->plan_q_md != NULL; /* the plan's rows from an earlier run (engine.h) */
    double x[NX], z_c[NJ], z_c_next[NJ], info[2] = {NAN, NAN};
    plan_t plan;
    mass_diag_t md_plant = {NAN, NAN}, md_model = {NAN, NAN}; /* chol_factor_mass's caches */
    double k_plant[NK], k_model[NK]; /* model_constants of the plant and of the law's model */
    model_constants(c->p, k_plant);
    model_constants(c->p_model, k_model);
    memcpy(x, q0, sizeof(double) * NQ);
    memcpy(x + NQ, qd0, sizeof(double) * NV);
    plan_init(c, q0, &plan);
    memcpy(z_c, c->delta_hat0, sizeof(double) * NJ);
    fault->channel = SR_CH_NONE;
    for (long k = 0; k <= c->n_steps; ++k) {
        mass_factor_t fp; /* the plant's D(q_k) (D), factored in place for the law and RK4 stage 1 (planar) */
        double *const D = fp.L, hv[NV], u[NJ], tau[NJ];
        double *qmd = rec->q_md + NJ * k, *qdmd = rec->qd_md + NJ * k, *qddmd = rec->qdd_md + NJ * k;
        double *mom = rec->momentum + (NMOM + 1) * k;
        /* divergence (row k is kept only if every channel is good): the state first */
        if (!isfinite(screen_sum(0.0, x, NQ)) && check_channel(SR_CH_Q, x, NQ, 0.0, fault))
            return k;
        if (c->rate_limit > 0.0 ? check_channel_limited(SR_CH_QD, x + NQ, NV, c->rate_limit, fault)
                                : check_channel(SR_CH_QD, x + NQ, NV, 0.0, fault))
            return k;
        memcpy(rec->q + NQ * k, x, sizeof(double) * NQ);
        memcpy(rec->qd + NV * k, x + NQ, sizeof(double) * NV);
        if (rec->attitude) rec->attitude[k] = attitude_deviation(q0, x);
        pose_t ps;
        pose_of(x, &ps);
        mass_bias_at(c->p, k_plant, x, &ps, D, hv);
        base_momentum(c->p, D, x, mom);
        if (replay) { /* row k of an earlier run of the same plan inputs: the same numbers plan_reference gives */
            memcpy(qmd, c->plan_q_md + NJ * k, sizeof(double) * NJ);
            memcpy(qdmd, c->plan_qd_md + NJ * k, sizeof(double) * NJ);
            memcpy(qddmd, c->plan_qdd_md + NJ * k, sizeof(double) * NJ);
            memcpy(info, c->plan_info + 2 * k, sizeof info);
            plan_replayed(&plan, qmd, rec->ee_range != NULL);
        } else {
            plan_reference(c, &plan, q0, k * h, qmd, qdmd, qddmd, info);
        }
        rec->plan_info[2 * k] = info[0];
        rec->plan_info[2 * k + 1] = info[1];
        /* the law sees the measured state (joint noise, theory.md eq. (55); zero-order hold) and D, h of its own model there */
        const double *xm = x, *Dc = D, *hc = hv;
        double xmeas[NX], Dm[NV * NV], hm[NV];
        if (c->noisy) {
            memcpy(xmeas, x, sizeof xmeas);
            for (int i = 0; i < NJ; ++i) {
                xmeas[QJ + i] += c->noise_q[NJ * k + i];
                xmeas[NQ + VJ + i] += c->noise_qd[NJ * k + i];
            }
            xm = xmeas;
        }
        if (c->model_differs || c->noisy) {
            pose_t psm;
            if (c->noisy) pose_of(xm, &psm);
            mass_bias_at(c->p_model, k_model, xm, c->noisy ? &psm : &ps, Dm, hm);
            Dc = Dm, hc = hm;
        }
        double *parts = rec->parts + 4 * NJ * k;
        /* fl, the factor of Dc: the built-in laws' D*, h* and, when Dc is the plant's D, its first RK4 stage (f1).
         * Planar, that is fp itself, D factored where it lies: plant_step reads the factor in stage 1 and only
         * overwrites D after; the spatial plant factors D(q_k) again itself, so it gets a copy's factor. */
        mass_factor_t fc;
        const mass_factor_t *fl = &fc, *f1 = NULL;
        if (c->law != SR_LAW_USER) {
            if (Dc == D && !SR_SPATIAL) {
                ldl_factor_mass(fp.L, NV, fp.d, &md_plant);
                fl = f1 = &fp;
            } else {
                mass_factor(Dc, &fc, Dc == D ? &md_plant : &md_model);
                if (Dc == D) f1 = &fc;
            }
        }
        if (c->law == SR_LAW_NFTSM) {
            controller(c, fl, hc, xm, xm + NQ, qmd, qdmd, qddmd, z_c, u, z_c_next, parts);
        } else if (c->law == SR_LAW_USER) {
            for (int i = 0; i < 4 * NJ; ++i) parts[i] = NAN;
            if (c->user_law(c->user_ctx, k * h, xm, xm + NQ, qmd, qdmd, qddmd, info, u, z_c_next, parts) != 0) {
                fault->channel = SR_CH_USER_ERROR;
                fault->index = 0;
                fault->value = 0.0;
                return k;
            }
        } else {
            baseline_law(c, fl, hc, xm, xm + NQ, qmd, qdmd, qddmd, z_c, u, z_c_next, parts);
        }
        actuate(c, k * h, u, tau);
        memcpy(rec->u + NJ * k, u, sizeof u);
        memcpy(rec->tau + NJ * k, tau, sizeof tau);
        memcpy(rec->delta_hat + NJ * k, z_c, sizeof z_c);
        /* ... then every other recorded channel, in SR_CH_* order: one screen over all of them, the scan on a hit */
        double screen = screen_sum(0.0, qmd, NJ);
        screen = screen_sum(screen, qdmd, NJ);
        screen = screen_sum(screen, qddmd, NJ);
        screen = screen_sum(screen, u, NJ);
        screen = screen_sum(screen, tau, NJ);
        screen = screen_sum(screen, z_c, NJ);
        screen = screen_sum(screen, mom, NMOM + 1);
        if (!isfinite(screen) && (check_channel(SR_CH_Q_MD, qmd, NJ, 0.0, fault) || check_channel(SR_CH_QD_MD, qdmd, NJ, 0.0, fault) ||
            check_channel(SR_CH_QDD_MD, qddmd, NJ, 0.0, fault) || check_channel(SR_CH_U, u, NJ, 0.0, fault) ||
            check_channel(SR_CH_TAU, tau, NJ, 0.0, fault) || check_channel(SR_CH_DELTA_HAT, z_c, NJ, 0.0, fault) ||
            check_channel(SR_CH_MOMENTUM, mom, NMOM, 0.0, fault) || check_channel(SR_CH_ENERGY, mom + NMOM, 1, 0.0, fault)))
            return k;
        if (rec->ee_range) ee_range_row(c->p, k_plant, &plan, qdmd, rec->ee_range); /* row k is kept */
        if (k == 0) rec->joint_work[0] = 0.0;
        if (k == c->n_steps) return k + 1;

        double xn[NX];
        plant_step(c->p, k_plant, x, &ps, tau, h, D, hv, f1, xn, &md_plant);
        double w = rec->joint_work[k];
        for (int i = 0; i < NJ; ++i) w += tau[i] * (xn[QJ + i] - x[QJ + i]);
        rec->joint_work[k + 1] = w;
        if (!replay) plan_advance(c, &plan, q0, k * h, h, qdmd);
        memcpy(x, xn, sizeof x);
        memcpy(z_c, z_c_next, sizeof z_c);
    }
    return c->n_steps + 1;
}

#undef angles_cos_sin
#undef rotate_cos_sin
#undef base_block_factor
#undef accelerations
#undef attitude_row
#undef attitude_row_exact
#undef coupling_matrix
#undef coupling_matrix_partial
#undef coupling_partial_rhs
#undef torque_rhs
#undef project
#undef planner_rate
#undef planner_reference
#undef reduced_bias
#undef reduced_mass_times
#undef reduced_mass_solve
#undef mass_factor
#undef accelerations_factored
#undef mass_factor_t
#undef controller
#undef baseline_law
#undef actuate
#undef deadzone
#undef momentum_energy
#undef plant_rk4_step
#undef sr_plant_run_n
#undef sr_bench_mass_bias_n
#undef sr_run_n
#undef sr_planned_ee_speed_n
#undef ee_speed2
#undef ee_range_add
#undef ee_range_row
#undef capture_eval
#undef capture_start
#undef sr_capture_eval_n
#undef sr_control_law_n
#undef sr_rns_eval_n
#undef pose_t
#undef pose_of
#undef mass_bias_at
#undef model_constants
#undef base_momentum
#undef attitude_deviation
#undef plant_step
#undef plan_t
#undef plan_init
#undef plan_reference
#undef plan_advance
#undef plan_replayed
#undef plan_cos_sin
#undef rns_project
#undef base_inverse_t
#undef base_inverse
#undef base_solve
#undef rns_coupling
#undef neutral_base
#undef capture3_configuration
#undef capture3_jacobian_rate
#undef capture3_eval
#undef SR_N
#undef SR_SUFFIX
#undef NJ
#undef NB
#undef NR
#undef NQ
#undef NV
#undef QJ
#undef VJ
#undef NX
#undef NP
#undef NMOM
#undef NK
#if !SR_SPATIAL
#undef NA
#undef NSC
#endif
