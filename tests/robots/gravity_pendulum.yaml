# Test-only: the pendulum of gravity_pendulum.py from hanging to horizontal.
robot: gravity_pendulum:PENDULUM
description: "Pendulum with gravity from hanging (0) to horizontal (pi/2)"
dt: 0.05
horizon: 40
parameters: {mass: 1.0, length: 1.0, gravity: 9.81, damping: 0.1, fragility: 0.0}
agents:
  - start: [0.0, 0.0]
    goal: [1.5707963267948966, 0.0]
control_lower: [-15.0]
control_upper: [15.0]
u_ref: [9.81]                       # m g l: the torque that holds it horizontal
cost:
  state_weight: [1, 0.1]
  control_weight: [0.01]
  terminal_weight: [100, 10]
lqr:
  Q: [10, 1]
  R: [0.1]
  Qf: [100, 10]
control_horizon: 10
solvers:
  initial: {solver: sqp}
  replan: {solver: sqp, options: {max_iterations: 2}}
