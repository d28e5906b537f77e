# The paper's quadrotor (supplement, Table 1), with the numbers the paper
# leaves out taken from the authors' public reference code
# (github.com/MohamedNaveed/Stochastic_Optimal_Control_algos, quad/).
robot: quadrotor
description: "Quadrotor from rest at the origin to rest at (2, 2, 2)"
dt: 0.1                     # Table 1
horizon: 30                 # Table 1
parameters:
  mass: 0.5                 # m [kg], reference code
  Ixx: 0.00486              # [kg m^2], reference code: I = 1e-3 diag(4.86, 4.86, 8.8)
  Iyy: 0.00486
  Izz: 0.0088
  # Gravity is OFF on purpose. Table 1 bounds the thrust to [0, 1.5] N, and
  # m g = 0.5 * 9.81 = 4.9 N: with gravity the quadrotor could not even hover.
  # The reference code multiplies its gravity term by a zero vector, i.e. the
  # thrust acts as if gravity were compensated; we reproduce that. Set 9.81
  # here (and raise the thrust bound) for a physical model.
  gravity: 0.0              # [m/s^2]
agents:
  - start: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]   # Table 1
    goal: [2, 2, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0]    # Table 1
control_lower: [0.0, -0.05, -0.05, -0.05]   # thrust [N], torques [N m] (Table 1)
control_upper: [1.5, 0.05, 0.05, 0.05]
# No rate_limit: neither the paper nor the reference code gives one.
cost:
  state_weight: [10, 10, 10, 1, 1, 1, 1, 1, 1, 1, 1, 1]                           # Table 1
  control_weight: [5, 10, 10, 10]                                                 # Table 1
  terminal_weight: [1000, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 1000]
lqr:                                                       # reference code
  Q: [10, 10, 10, 1, 1, 1, 1, 1, 1, 1, 1, 1]
  R: [1, 1, 1, 1]
  Qf: [100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100, 100]   # 100 I
trigger:
  # Follows the authors' reference code, quad/TLQR2_sims.py: after each replan the
  # reference curve is recomputed over the spliced plan (the earlier plans
  # before the replan step, the new plan from it on), accumulated by stages
  # c(x_t, u_t) (that script's indexing; the car script pairs u_t with x_{t+1}).
  # `tlqr-drake triggers` lists the other rules; --trigger / --threshold override
  # them per run.
  rule: spliced-stages
  # 5%, not the car's 2%: the reference code used 5% for this robot (the
  # paper gives none). We keep the reference code's value because the
  # quadrotor's cost deviates faster under noise (torque noise integrates
  # twice into attitude), so 2% would make T-LQR2 replan nearly every step
  # from low noise on and it would no longer differ from MPC.
  threshold: 0.05
  criterion: two_sided      # the reference code's test
  dwell: 0                  # no minimum number of steps between replans
  scope: team
control_horizon: 7            # H_c for MPC-SH, as for the car (figure captions)
solvers:
  # Ipopt (limited-memory Hessian, the only one Drake's interface allows) gets
  # to the optimum of this 12-state problem but then stalls in its line search
  # short of tol = 1e-8 ("Error in step computation" after ~500 iterations).
  # Accepting a point that meets 1e-4 five iterations running gives the same
  # cost as SNOPT (2009.58, to 6 digits) in ~8 s; a one-off per process.
  initial:
    solver: ipopt
    options: {spral_scaling: none, spral_nemin: 8, acceptable_tol: 1.0e-4, acceptable_iter: 5}
  # Replans by SNOPT: single shooting of this unstable robot leaves SQP on other
  # local minima at high noise (MPC against tight SNOPT, 3 seeds: within 4e-7 at
  # eps 0.1, but 0.7% and 4.4x off on two of three runs at 0.7, one failed replan).
  replan:
    solver: snopt
    options: {}
