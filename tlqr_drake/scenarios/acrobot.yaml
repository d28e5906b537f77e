# Drake's own acrobot (examples/acrobot/Acrobot.urdf, the model of Spong's
# acrobot that pydrake.examples.AcrobotPlant also implements): two links, the
# shoulder passive, the elbow driven; the joints' damping (0.1 N m s) comes from
# the URDF. State [shoulder_q, elbow_q, shoulder_w, elbow_w], input the elbow torque.
#
# Why this start and goal: upright (shoulder pi, elbow 0, at rest) is the one
# equilibrium that needs no holding torque, so the quadratic control cost has
# nothing to fight at the goal (no u_ref needed), and it is unstable, so
# without feedback the actuator noise topples the acrobot: the start leans
# 0.15 rad off upright with the elbow bent 0.3 rad the other way, and the plan
# swings it upright and balances it there for the rest of the 2 s. The
# linearization changes along the way (gravity torque ~ sin q), so a plan
# tracked by LQR (T-LQR) against replanning (T-LQR2, MPC) is a real question.
robot:
  model: package://drake/examples/acrobot/Acrobot.urdf
integrator:
  method: rk4               # the plant's continuous dynamics, one rk4 step per dt
  substeps: 1
description: "Drake's acrobot (Acrobot.urdf) from 0.15 rad off upright to upright, at rest"
dt: 0.05
horizon: 40
agents:
  - start: [2.9915926535897933, 0.3, 0.0, 0.0]      # shoulder pi - 0.15, elbow 0.3 [rad]
    goal: [3.141592653589793, 0.0, 0.0, 0.0]        # upright, at rest
control_lower: [-8.0]       # elbow torque [N m]
control_upper: [8.0]
cost:
  state_weight: [10, 10, 1, 1]
  control_weight: [0.5]
  terminal_weight: [1000, 1000, 100, 100]
lqr:
  Q: [10, 10, 1, 1]
  R: [0.5]
  Qf: [1000, 1000, 100, 100]
trigger:
  rule: spliced
  threshold: 0.1            # 10%: at 2% T-LQR2 replanned 31 of 40 steps (eps 0.1)
  criterion: two_sided
  dwell: 0
  scope: team
control_horizon: 7
solvers:
  # The plant's step has no symbolic form: the NLP solvers see AutoDiffXd
  # constraints. SNOPT solved the nominal 3x faster than Ipopt (same cost); the
  # 2-iteration SQP replans ended in poor local plans under noise (MPC J/Jbar
  # ~400 at eps 0.1 against SNOPT's 1.30), so replans are SNOPT's too.
  initial:
    solver: snopt
    options: {}             # (not Ipopt's SPRAL options)
  replan:
    solver: snopt
    options: {}
