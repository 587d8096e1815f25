/* Compiled closed loop of spacerobot: RNS planner, ZOH NFTSM + ADC controller,
 * dead zone and RK4 plant (paper.md §8.1-8.4).  Same algorithm, step for step,
 * as the Python reference spacerobot/sim.py; tests hold the two together.
 *
 * Hand-written (not generated); it calls the generated kernels of
 * generated/spacerobot_kernels.h.  No allocation, no Python, thread-safe:
 * all state lives in the caller's sr_case_t / sr_record_t. */
#ifndef SPACEROBOT_ENGINE_H
#define SPACEROBOT_ENGINE_H

#include "spacerobot_kernels.h"

#define SR_NJ 3 /* actuated joints */

typedef struct {
    double p[SR_NP];                 /* robot parameters, PARAM_NAMES order     */
    double dz_k[SR_NJ];              /* dead-zone slopes, eq. (2)               */
    double dz_plus[SR_NJ];           /* d_i+ > 0 [N m]                          */
    double dz_minus[SR_NJ];          /* d_i- < 0 [N m]                          */
    int planner_exact;               /* 0: g = row 3 of D_bm; 1: of D_b^-1 D_bm */
    double xi[SR_NJ];                /* constant null-space parameter [rad/s]   */
    double alpha[SR_NJ], beta[SR_NJ];
    double gamma1, gamma2;
    double mu1[SR_NJ], mu2[SR_NJ];
    double r1, r2, epsilon;
    double delta_hat0[SR_NJ];
    int adc;
    double boundary_layer;
    double k_ctrl[SR_NJ];            /* slopes the law assumes: u = k^-1(u1+u2) */
    double h;                        /* step [s]                                */
    double rate_limit;               /* divergence threshold on |qd|            */
    long n_steps;
} sr_case_t;

/* Caller-owned recording buffers, (n_steps + 1) rows each, row-major. */
typedef struct {
    double *q, *qd;                  /* 6 per row  */
    double *q_md, *qd_md, *qdd_md;   /* 3 per row  */
    double *u, *tau, *delta_hat;     /* 3 per row  */
    double *momentum;                /* 4 per row: p_x, p_y, L, T */
    double *joint_work;              /* 1 per row  */
} sr_record_t;

/* Run the closed loop from (q0, qd0).  Returns the number of recorded rows
 * (n_steps + 1 unless the run diverged).  *status is 0 (ok) or 1 (diverged);
 * on divergence bad_state[12] holds the offending state at t = rows * h. */
long sr_run(const sr_case_t *c, const double q0[SR_NQ], const double qd0[SR_NQ],
            sr_record_t *rec, int *status, double bad_state[2 * SR_NQ]);

/* One evaluation of the NFTSM + ADC law (§8.4) at state (q, qd) and reference
 * (q_md, qd_md, qdd_md) with estimate dhat: the u and dhat_next that sr_run
 * computes at a step (same code); for tests of the compiled law. */
void sr_control_law(const sr_case_t *c, const double q[SR_NQ], const double qd[SR_NQ], const double q_md[SR_NJ],
                    const double qd_md[SR_NJ], const double qdd_md[SR_NJ], const double dhat[SR_NJ], double u[SR_NJ],
                    double dhat_next[SR_NJ]);

/* End-effector speed along the plan [m/s] for n samples: joints at q_md with
 * rates qd_md, base pose q_b and base rates -D_b^-1 D_bm qd_md (zero momentum). */
void sr_planned_ee_speed(const double p[SR_NP], long n, const double *q_b, long q_b_stride,
                         const double *q_md, const double *qd_md, double *speed);

/* Plant only: n_steps RK4 steps of eq. (5) under a constant tau (benchmarks). */
void sr_plant_run(const double p[SR_NP], const double x0[2 * SR_NQ], const double tau[SR_NJ], double h,
                  long n_steps, double x_final[2 * SR_NQ]);

/* n calls of sr_mass_bias at slowly varying states; returns a checksum (benchmarks). */
double sr_bench_mass_bias(const double q0[SR_NQ], const double qd[SR_NQ], const double p[SR_NP], long n);

#endif
