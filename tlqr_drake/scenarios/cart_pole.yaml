# Drake's own cart-pole (examples/multibody/cart_pole/cart_pole.sdf): a 10 kg
# cart on a rail, a 1 kg point mass on a 0.5 m massless pole, the cart driven.
# State [CartSlider_x, PolePin_q, CartSlider_v, PolePin_w] (PolePin_q = 0
# hangs down, pi is upright), input the force on the cart [N].
#
# Why this start and goal: the cart carries the balanced pole 1 m along the
# rail and stops, upright at both ends. Upright at rest needs no holding force,
# so the quadratic control cost has nothing to fight at either end (no u_ref
# needed). To move the cart the pole must first be tipped the way of travel
# and caught again at the end, and it is unstable throughout, so the actuator
# noise must be fought by feedback along the whole plan: T-LQR's tracking
# against T-LQR2's and MPC's replanning is a real question.
robot:
  model: package://drake/examples/multibody/cart_pole/cart_pole.sdf
integrator:
  method: rk4               # the plant's continuous dynamics, one rk4 step per dt
  substeps: 1
description: "Drake's cart-pole (cart_pole.sdf) carrying the upright pole 1 m along the rail"
dt: 0.05
horizon: 40
agents:
  - start: [0.0, 3.141592653589793, 0.0, 0.0]       # cart at 0 m, pole upright, at rest
    goal: [1.0, 3.141592653589793, 0.0, 0.0]        # cart at 1 m, pole upright, at rest
control_lower: [-40.0]      # force on the cart [N]
control_upper: [40.0]
cost:
  state_weight: [10, 10, 1, 1]
  control_weight: [0.01]
  terminal_weight: [1000, 1000, 100, 100]
lqr:
  Q: [10, 10, 1, 1]
  R: [0.01]
  Qf: [1000, 1000, 100, 100]
trigger:
  rule: spliced
  threshold: 0.1            # 10%: at 2% T-LQR2 replans nearly every step here
  criterion: two_sided
  dwell: 0
  scope: team
control_horizon: 7
solvers:
  # The plant's step has no symbolic form: the NLP solvers see AutoDiffXd
  # constraints. SNOPT solved these plans 3x faster than Ipopt; the 2-iteration
  # SQP replans ended in poor local plans under noise, so replans are SNOPT's too.
  initial:
    solver: snopt
    options: {}             # (not Ipopt's SPRAL options)
  replan:
    solver: snopt
    options: {}
