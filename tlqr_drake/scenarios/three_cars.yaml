# The paper's labelled point-to-point problem with three car-like robots
# (Table 2). Each agent has a fixed goal it cannot swap with another. The
# numbers Table 2 leaves out come from the authors' public reference code
# (github.com/MohamedNaveed/Stochastic_Optimal_Control_algos, car_like/): wheelbase, rate limits, LQR weights, and the
# inter-agent penalty M exp(-(|p_i - p_j|^2 - r_thresh^2)) with M = 1000,
# r_thresh = 2 L = 1.0 m, added to every stage and the terminal cost.
robot: car
description: "Three car-like robots swapping across a 6 x 7 m field (Table 2)"
dt: 0.1
horizon: 35
parameters:
  wheelbase: 0.5            # L [m], reference code
agents:
  - start: [3.0, 1.0, 1.5707963267948966, 0.0]  # agent 1, theta = pi/2
    goal: [3.5, 7.0, 0.0, 0.0]
  - start: [5.0, 1.0, 0.0, 0.0]                 # agent 2
    goal: [2.0, 8.0, 0.0, 0.0]
  - start: [6.0, 8.0, 0.0, 0.0]                 # agent 3
    goal: [8.0, 1.5, 0.0, 0.0]
control_lower: [-4.0, -0.2617993877991494]      # v [m/s], omega = -pi/12 [rad/s]
control_upper: [4.0, 0.2617993877991494]
rate_limit: [2.0, 0.1308996938995747]           # per step: |dv| <= 2, |domega| <= pi/24
cost:
  state_weight: [20, 20, 0, 0]
  control_weight: [20, 200]
  terminal_weight: [7000, 7000, 10000, 1000]
lqr:
  Q: [10, 10, 100, 100]
  R: [1000, 10000]                               # 100 * diag(10, 100)
  Qf: [15000, 15000, 3000, 3000]                 # 100 * diag(150, 150, 30, 30)
interagent:
  scale: 1000.0             # M, reference code
  radius: 1.0               # r_thresh = 2 L [m], reference code
trigger:
  # Follows the authors' reference code, car_like/MT_LQR_2.py: after each replan the
  # reference curve is recomputed over the spliced plan (the earlier plans
  # before the replan step, the new plan from it on), each control accumulated
  # with the state it leads to, c(x_{t+1}, u_t), as that script does.
  # `tlqr-drake triggers` lists the other rules; --trigger / --threshold
  # override them per run.
  rule: spliced
  threshold: 0.02           # J_thresh = 2% (figure captions)
  criterion: two_sided      # the reference code's test
  dwell: 0                  # no minimum number of steps between replans
  scope: team
control_horizon: 7            # H_c for MPC-SH (figure captions)
# No solvers: block: replans take the package default, SQP to convergence (Newton steps on the
# condensed QP, its first iterate the shifted plan tracked by LQR). Against
# SNOPT at tight tolerances, MPC's J per run agreed within 1.3e-6 on 28 of 29
# runs (eps 0.1-1.0, seeds 0-7; bench/bench_mpc_agreement.py); at eps 1.0 one
# run took another local minimum, 0.85% higher. A 1e-15 relative change of
# the measured state moves a replan's controls by 2e-11. Per MPC run it is 6x
# faster than tight SNOPT (1.4 s against 8.6 s, load 2).
