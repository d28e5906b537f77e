# What `tlqr-drake report` checks for a sweep of planar_quadrotor.yaml (found
# beside the scenario the sweep command named). Our own expectations, written
# the way the paper states its claims for the car; the report says whether
# the stored runs bear them out.
epsilon_tolerance: 0.0
claims:
  - claim: "T-LQR's J/J̄ within 1% of MPC's at low noise"
    epsilon: 0.05
    algorithm: tlqr
    versus: mpc
    metric: cost_ratio
    relative: true
    test: within
    bound: 0.01
  - claim: "T-LQR2 replans less than half as often as MPC"
    epsilon: 0.1
    algorithm: tlqr2
    metric: replans
    test: below
    bound: 0.5
    per_step: true
  - claim: "T-LQR2 close to MPC"
    epsilon: 0.2
    algorithm: tlqr2
    versus: mpc
    metric: cost_ratio
    relative: true
    test: within
    bound: 0.05
figures:
  timing_epsilon: 0.1
  detail_max_epsilon: 0.1
