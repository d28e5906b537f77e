# What `tlqr-drake report` checks and shows for a sweep of cart_pole.yaml: the
# paper's claims for the car (Section 5), asked of a Drake MultibodyPlant robot
# at its own low and medium noise (eps is a fraction of the actuator bound).
# The bounds are our reading of the paper's words, each a test on a 95% t
# interval over the runs.
epsilon_tolerance: 0.005
claims:
  - claim: "T-LQR's J/J̄ within 1% of MPC's at low noise"
    epsilon: 0.02
    algorithm: tlqr
    versus: mpc
    metric: cost_ratio
    relative: true
    test: within
    bound: 0.01
  - claim: "far fewer replans than MPC's one per step"
    epsilon: 0.1
    algorithm: tlqr2
    metric: replans
    test: below
    bound: 0.5
    per_step: true
  - claim: "a fraction of MPC's compute time"
    epsilon: 0.1
    algorithm: tlqr2
    versus: mpc
    metric: planning_time_s
    test: ratio_below
    bound: 0.5
figures:
  timing_epsilon: 0.05
  study_epsilons: [0.02, 0.1]
  detail_max_epsilon: 0.1
