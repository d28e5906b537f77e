# The continuous-time form of planar_quadrotor.yaml (xdot = f(x, u, p), rk4):
# a planar quadrotor flies from hover at the origin to hover at (2, 1) m
# (the own-robot walkthrough, docs/own-robot.md). The model lives outside the
# package, in planar_quadrotor.py next to this file: put this folder on
# PYTHONPATH (or sys.path) before loading.
robot: planar_quadrotor:PLANAR_QUADROTOR_ODE
integrator: {method: rk4, substeps: 2}   # the ODE form, two rk4 steps per dt
description: "Planar quadrotor (ODE, rk4) from hover at (0, 0) to hover at (2, 1) m"
dt: 0.05
horizon: 50                 # 2.5 s
parameters:
  mass: 0.5                 # [kg]
  inertia: 0.005            # [kg m^2]
  arm: 0.15                 # rotor distance from the centre [m]
  gravity: 9.81             # [m/s^2]; hover takes 2.45 N a rotor
agents:
  - start: [0, 0, 0, 0, 0, 0]
    goal: [2, 1, 0, 0, 0, 0]
control_lower: [0.0, 0.0]   # rotor thrusts [N]; noise is eps * 5 N a rotor
control_upper: [5.0, 5.0]
cost:
  state_weight: [10, 10, 10, 1, 1, 1]
  control_weight: [1, 1]
  terminal_weight: [1000, 1000, 1000, 100, 100, 100]
lqr:
  Q: [10, 10, 10, 1, 1, 1]
  R: [1, 1]
  Qf: [1000, 1000, 1000, 100, 100, 100]
trigger:
  threshold: 0.05
  criterion: two_sided
  reference: initial
control_horizon: 10
solvers:
  # The package's Ipopt settings (SPRAL without scaling, small supernodes)
  # stop with a step-computation error on this problem at the default
  # tolerance; accepting 1e-4 five iterations running reaches the same optimum
  # (J = 1335.66) that Ipopt with MC64 scaling reaches at 1e-8.
  initial:
    solver: ipopt
    options: {spral_scaling: none, spral_nemin: 8, acceptable_tol: 1.0e-4, acceptable_iter: 5}
