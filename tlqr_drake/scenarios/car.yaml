# The paper's single car-like robot (Table 1), with the numbers the paper
# leaves out taken from the authors' public reference code (Naveed et al.,
# github.com/MohamedNaveed/Stochastic_Optimal_Control_algos, car_like/).
robot: car
description: "Car-like robot from (3, 1) facing east to (3.5, 7) facing north"
dt: 0.1
horizon: 35
parameters:
  wheelbase: 0.5            # L [m], reference code
agents:
  - start: [3.0, 1.0, 0.0, 0.0]
    goal: [3.5, 7.0, 1.5707963267948966, 0.0]   # theta = pi/2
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
