/* Compiled closed loop of spacerobot: RNS planner, ZOH NFTSM + ADC controller,
 * dead zone and RK4 plant (docs/theory.md §1-§4), for planar chains and for spatial chains
 * (docs/theory.md §10: 6-DoF base, Lie-group RK4, the 3-D RNS planner).  Same algorithm, step for step,
 * as the Python reference spacerobot/sim/reference.py; tests hold the two together.
 *
 * Hand-written (not generated); it calls the generated kernels of
 * generated/spacerobot_kernels.h.  No allocation, no Python, thread-safe:
 * all state lives in the caller's sr_case_t / sr_record_t. */
#ifndef SPACEROBOT_ENGINE_H
#define SPACEROBOT_ENGINE_H

#include "spacerobot_kernels.h"
#include "ss_kernel_table.h"

/* SR_MAX_LINKS, SR_MAX_NQ, SR_MAX_NP come from generated/sr_kernel_table.h, SS_MAX_JOINTS from
 * generated/ss_kernel_table.h.  A case's arrays hold either family: SR_MAX_NJ joints, SR_CASE_NP
 * parameters (a spatial chain of n joints has 22 + 31 n, derive/spatial.py; engine.c checks it). */
#define SR_MAX2(a, b) ((a) > (b) ? (a) : (b))
#define SR_MAX_NJ SR_MAX2(SR_MAX_LINKS, SS_MAX_JOINTS)
#define SR_CASE_NP SR_MAX2(SR_MAX_NP, 22 + 31 * SS_MAX_JOINTS)

typedef struct {
    int n_links;                     /* chain length n (joints); arrays use n entries */
    int spatial;                     /* 0: planar chain (q, v: 3 + n); 1: spatial (q: 7 + n, v: 6 + n, theory §10.1) */
    double p[SR_CASE_NP];            /* plant parameters, PARAM_NAMES order (spatial: SpatialParams.as_array) */
    double p_model[SR_CASE_NP];          /* the controller's model of them          */
    int model_differs;               /* 0: the controller reuses the plant's D, h */
    double p_plan[SR_CASE_NP];           /* the planner's model of them (theory.md §1) */
    double dz_k[SR_MAX_NJ];              /* dead-zone slopes, eq. (2)               */
    double dz_plus[SR_MAX_NJ];           /* d_i+ > 0 [N m]                          */
    double dz_minus[SR_MAX_NJ];          /* d_i- < 0 [N m]                          */
    int planner_exact;               /* 0: g = row 3 of D_bm; 1: of D_b^-1 D_bm (spatial: always exact) */
    int n_att_rows;                  /* spatial: the rows of G = D_b^-1 D_bm that are G_w, 1..3 of them */
    int att_rows[3];                 /* (3, 4, 5), or (5,) for a chain that stays planar (RNSPlanner.rows) */
    double xi[SR_MAX_NJ];                /* constant null-space parameter [rad/s]   */
    int capture;                     /* 1: capture planner (docs/theory.md §5); its row from planner_exact; planar only */
    double target_c0[2], target_v[2];    /* target centre at t = 0 [m], drift [m/s] */
    double target_spin;                  /* [rad/s]                                 */
    double target_rg[2];                 /* grasp offset in the target frame [m]    */
    double capture_time;                 /* T_c [s]                                 */
    double capture_gain;                 /* K [1/s]                                 */
    double damping_threshold;            /* s0 (row-normalised sigma_min); 0: off   */
    double damping_max;                  /* lambda_max [m]                          */
    double null_gain;                    /* k_null [1/s], w = -k_null (q_m - q_m0)  */
    /* spatial capture (capture && spatial; theory.md eqs. (71)-(78)), on the planner's model: */
    double cap_c0[3], cap_v[3];          /* target centre at t = 0 [m], drift [m/s] (inertial)             */
    double cap_w[3], cap_Rt0[9];         /* spin w_t [rad/s]; R(t) = exp(t [w_t]x) R_t0 (row-major)        */
    double cap_rg[3];                    /* grasp offset in the target frame [m]                           */
    double cap_d0[3];                    /* d0 = r_E(q0) - p_g(0) [m]                                      */
    double cap_rcm[3], cap_R0[9], cap_quat0[4]; /* CoM of q0 [m], base attitude of q0, its quaternion (x,y,z,w) */
    double cap_qm0[SR_MAX_NJ];           /* q0's joints (w = -k_null (q_md - q_m0)) [rad]                  */
    double body_mass[SR_MAX_NJ + 1];     /* masses of bodies 0..n [kg] (SpatialRobot.center_of_mass)       */
    double body_com[3 * (SR_MAX_NJ + 1)]; /* their CoMs in the body (URDF link) frames [m]                 */
    double joint_axis[3 * SR_MAX_NJ];    /* joint axes in their link frames (unit)                         */
    double alpha[SR_MAX_NJ], beta[SR_MAX_NJ];
    double gamma1, gamma2;
    double mu1[SR_MAX_NJ], mu2[SR_MAX_NJ];
    double r1, r2;
    double epsilon[SR_MAX_NJ];           /* ADC / baseline adaptation rate per joint, eq. (33)          */
    double delta_hat0[SR_MAX_NJ];
    int adc;
    double boundary_layer;
    int law;                         /* SR_LAW_*                                */
    double kp[SR_MAX_NJ], kd[SR_MAX_NJ]; /* computed torque [1/s^2], [1/s]      */
    double lam[SR_MAX_NJ];           /* Lambda of s = ed + Lambda e [1/s]       */
    double reach_gain[SR_MAX_NJ];    /* SMC K [rad/s^2]                         */
    double phi, width;               /* SMC boundary layer, smooth width [rad/s] */
    int dz_inverse;                  /* SR_DZI_*                                */
    int adapt;                       /* baseline laws: dhat adapted, eq. (33)   */
    double u_max[SR_MAX_NJ];         /* actuator saturation [N m] (inf: none)   */
    int noisy;                       /* joint measurement noise on              */
    const double *noise_q, *noise_qd; /* (n_steps + 1) x n each [rad], [rad/s]  */
    int disturbed;                   /* joint disturbance torque on             */
    double dist_amp[SR_MAX_NJ], dist_freq[SR_MAX_NJ], dist_phase[SR_MAX_NJ]; /* [N m], [Hz], [rad] */
    /* user controller, called once per step (law == SR_LAW_USER) with the measured state, the
     * reference and the capture planner's [sigma_min, lambda] (NaN for RNS): writes u, the next
     * recorded controller state (n entries) and the law's parts (4 n; left NaN if it has none);
     * returns 0, or non-zero to stop the run */
    int (*user_law)(void *ctx, double t, const double *q, const double *qd, const double *q_md,
                    const double *qd_md, const double *qdd_md, const double *plan_info, double *u,
                    double *z_next, double *parts);
    void *user_ctx;
    double k_ctrl[SR_MAX_NJ];            /* slopes the law assumes: u = k^-1(u1+u2) */
    double h;                        /* step [s]                                */
    double rate_limit;               /* divergence threshold on |qd|            */
    long n_steps;
    /* a plan to replay instead of planning (NULL: plan): rows 0..n_steps of q_md, qd_md, qdd_md (n each) and
     * plan_info (2), as an earlier run of the same plan inputs recorded them.  The plan reads only the planner's
     * fields of this struct, h, n_steps and q0, never the plant's state, so its rows are a function of those
     * (spacerobot.sim.engine.plan_key); the replayed run is then the planned run bit for bit. */
    const double *plan_q_md, *plan_qd_md, *plan_qdd_md, *plan_info;
} sr_case_t;

/* Caller-owned recording buffers, (n_steps + 1) rows each, row-major.  n_q = 3 + n planar, 7 + n spatial;
 * n_v = 3 + n planar, 6 + n spatial; n_mom = 3 planar, 6 spatial. */
enum { SR_LAW_NFTSM = 0, SR_LAW_COMPUTED_TORQUE = 1, SR_LAW_SMC = 2, SR_LAW_USER = 3 };
enum { SR_DZI_NONE = 0, SR_DZI_SWITCHING = 1, SR_DZI_SMOOTH = 2 };

/* The running range of the planned end-effector speed over a run's kept rows (sr_record_t.ee_range; the
 * range of sr_planned_ee_speed over the recorded rows, bit for bit, without its second pass). */
typedef struct {
    double lo2, hi2;                 /* min and max of the speed squared [m^2/s^2] (INFINITY, -INFINITY: no row) */
    int nan;                         /* 1 if a row's speed was NaN (the range is then NaN, as NumPy's)          */
    double m, inv_sqrt_m;            /* the total mass and 1 / sqrt of it (engine_chain.h ee_speed2's cache)    */
} sr_ee_range_t;

typedef struct {
    double *q, *qd;                  /* n_q, n_v per row */
    double *q_md, *qd_md, *qdd_md;   /* n per row  */
    double *u, *tau, *delta_hat;     /* n per row  */
    double *momentum;                /* n_mom + 1 per row: p_x, p_y, L, T; spatial p (3), L (3), T (inertial frame) */
    double *joint_work;              /* 1 per row  */
    double *parts;                   /* 4 n per row: u_eq, u_sw, s, sigma of the law (NaN: user law) */
    double *plan_info;               /* 2 per row: capture planner's sigma_min, lambda (NaN for RNS) */
    double *attitude;                /* 1 per row: base attitude deviation [rad], the attitude_deviation hook
                                        (planar |th0 - th0(0)|, spatial the angle of R0(0)^T R0(t)); may be NULL */
    sr_ee_range_t *ee_range;         /* planar: the planned end-effector speed's range, updated at each kept row
                                        (the caller sets it to {INFINITY, -INFINITY, 0, NAN, NAN} before the run);
                                        NULL: not computed (spatial: left as it is) */
} sr_record_t;

/* Recorded channels, in the order the divergence check visits them. */
enum {
    SR_CH_NONE = -1, SR_CH_Q = 0, SR_CH_QD, SR_CH_Q_MD, SR_CH_QD_MD, SR_CH_QDD_MD,
    SR_CH_U, SR_CH_TAU, SR_CH_DELTA_HAT, SR_CH_MOMENTUM, SR_CH_ENERGY, SR_CH_USER_ERROR
};

/* The first bad value of a run: channel (SR_CH_*, SR_CH_NONE if none), its
 * index within the channel's row, and the value (non-finite, or |qd| above
 * rate_limit). */
typedef struct {
    int channel;
    int index;
    double value;
} sr_fault_t;

/* Run the closed loop from (q0, qd0), sizes from c->n_links.  Returns the number of recorded rows:
 * n_steps + 1, or on divergence k, the row whose channels first held a bad
 * value (rows 0..k-1 are all good; fault says what was bad at t = k h); -1 if
 * the chain length is not compiled in (see sr_supported_links). */
long sr_run(const sr_case_t *c, const double *q0, const double *qd0, sr_record_t *rec, sr_fault_t *fault);

/* The capture planner once (tests): the plan-state rate zdot (3 + n), qdd_md (n) and
 * info = [sigma_min, lambda] at time t and plan state z, for a plan that started at q0.
 * Returns -1 for an unsupported chain length. */
int sr_capture_eval(const sr_case_t *c, const double *q0, double t, const double *z, double *zdot, double *qdd,
                    double *info);

/* 1 if the engine is compiled for planar chains of n_links links, else 0. */
int sr_supported_links(int n_links);

/* 1 if the engine is compiled for chains of n_joints joints of the kind (0 planar, 1 spatial; the spatial
 * kernels handed over), else 0. */
int sr_supported(int spatial, int n_joints);

/* Hand the engine the spatial kernels (spacerobot.model._spatial_kernels' table ss_kernel_set, n = 1..SS_MAX_JOINTS),
 * once before any spatial run.  Returns 0, or -1 (nothing set) if a set is missing or its sizes are not this build's. */
int sr_use_spatial_kernels(const ss_kernel_set_t *(*lookup)(int n));

/* The RNS planner once (tests): qd_md and qdd_md (n each) at q_md (n), on c->p_plan, of the kind
 * c->spatial.  Returns -1 for an unsupported chain or a capture case. */
int sr_rns_eval(const sr_case_t *c, const double *q_md, double *qd_md, double *qdd_md);

/* One evaluation of the NFTSM + ADC law (docs/theory.md §4) at state (q, qd) and reference
 * (q_md, qd_md, qdd_md) with estimate dhat, using D, h of c->p_model: the u and
 * dhat_next that sr_run computes at a step (same code); for tests of the
 * compiled law.  Returns -1 for an unsupported chain length. */
int sr_control_law(const sr_case_t *c, const double *q, const double *qd, const double *q_md, const double *qd_md,
                   const double *qdd_md, const double *dhat, double *u, double *dhat_next);

/* End-effector speed along the plan [m/s] for n samples: joints at q_md with
 * rates qd_md, base pose q_b and base rates -D_b^-1 D_bm qd_md (zero momentum); the speed does not depend
 * on the base pose (theory.md eq. (43)), but a non-finite base angle makes its row NaN.
 * speed (n values) and range ([min, max] of them, equal to NumPy's bit for bit; NaN when n = 0)
 * may each be NULL.  Returns -1 for an unsupported chain length. */
int sr_planned_ee_speed(int n_links, const double *p, long n, const double *q_b, long q_b_stride,
                        const double *q_md, const double *qd_md, double *speed, double *range);

/* Plant only: n_steps RK4 steps of eq. (5) under a constant tau (benchmarks). */
int sr_plant_run(int n_links, const double *p, const double *x0, const double *tau, double h, long n_steps,
                 double *x_final);

/* Plant only, spatial chain: n_steps Lie-group RK4 steps (docs/theory.md §10.7) under a constant tau from
 * x0 = [q (7 + n); v (6 + n)] (benchmarks, tests). */
int sr_spatial_plant_run(int n_joints, const double *p, const double *x0, const double *tau, double h, long n_steps,
                         double *x_final);

/* out[k] = x[k]^y (k < n) as the compiled NFTSM law computes its powers (engine.c; tests): within a few ulp of
 * pow. */
void sr_law_pow(const double *x, double y, double *out, long n);

/* The four-lane primitives of vmath.h over n values (tests): op 0 y = exp(x), 1 y = log(x), 2 y = sin(x) and
 * y2 = cos(x) (y2 unused otherwise). */
void sr_vmath(int op, const double *x, double *y, double *y2, long n);

/* 1 when vmath.h's primitives are libmvec's (SR_LIBMVEC, setup.py's probe); else the scalar-libm lane loops,
 * 0 when the probe failed, -1 when it was not tried (the portable build, or SPACEROBOT_NO_LIBMVEC=1). */
int sr_libmvec(void);

/* 1 when the engine was compiled for AVX2 (setup.py's SPACEROBOT_AVX2=1 build), 0 for the portable baseline. */
int sr_avx2_build(void);

/* n calls of the D+h kernel at slowly varying states; returns a checksum (benchmarks). */
double sr_bench_mass_bias(int n_links, const double *q0, const double *qd, const double *p, long n);

#endif
