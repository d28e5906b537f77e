# The paper's car with two trailers (supplement, Table 1), with the numbers the
# paper leaves out taken from the authors' public reference code
# (github.com/MohamedNaveed/Stochastic_Optimal_Control_algos, carlike_w_trailers/).
robot: car_trailers
description: "Car with two trailers from (0, 0) heading pi/3 to (2, 2) heading east"
dt: 0.1                     # Table 1
horizon: 40                 # Table 1
parameters:
  wheelbase: 0.58           # L [m], reference code default
  hitch_length: 0.3         # d [m], reference code default
agents:
  - start: [0.0, 0.0, 1.0471975511965976, 0.0, 0.0, 0.0]   # theta = pi/3 (Table 1)
    goal: [2.0, 2.0, 0.0, 0.0, 0.0, 0.0]                   # Table 1
control_lower: [-0.8, -0.5235987755982988]      # v [m/s], omega = -pi/6 [rad/s] (Table 1)
control_upper: [0.8, 0.5235987755982988]
# No rate_limit: the reference code has none for this robot.
cost:
  state_weight: [10, 10, 1, 1, 1, 1]                     # Table 1
  control_weight: [5, 5]                                 # Table 1
  terminal_weight: [1000, 1000, 1000, 100, 100, 100]     # 10^3 diag(1, 1, 1, .1, .1, .1)
lqr:                                                     # reference code
  Q: [10, 10, 1, 1, 1, 1]
  R: [1, 1]
  Qf: [50, 50, 1, 1, 1, 1]
trigger:
  # Follows the authors' reference code, carlike_w_trailers/TLQR_replan_sims.py:
  # the initial nominal's cost curve, never recomputed, accumulated by stages
  # c(x_t, u_t) (that script's indexing; the car script pairs u_t with x_{t+1}).
  # `tlqr-drake triggers` lists the other rules; --trigger / --threshold override
  # them per run.
  rule: initial-stages
  threshold: 0.02           # J_thresh = 2%, as for the car (figure captions)
  criterion: two_sided      # the reference code's test
  dwell: 0                  # no minimum number of steps between replans
  scope: team
control_horizon: 7            # H_c for MPC-SH, as for the car (figure captions)
