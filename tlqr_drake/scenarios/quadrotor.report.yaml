# What `tlqr-drake report` checks and shows for a sweep of quadrotor.yaml.
# The supplement says of this robot only that it "exhibits the same trends"
# as the car: T-LQR2 close to MPC over a wide range of noise, with far fewer
# replans. Bounds are our reading.
epsilon_tolerance: 0.026
claims:
  - claim: "T-LQR2 close to MPC"
    quote: "T-LQR2 performs on a par with MPC in spite of the former replanning less than half the number of times compared to the latter"
    epsilon: 0.4
    algorithm: tlqr2
    versus: mpc
    metric: cost_ratio
    relative: true
    test: within
    bound: 0.05
  - claim: "far fewer replans than MPC's one per step"
    quote: "replanning less than half the number of times compared to the latter"
    epsilon: 0.4
    algorithm: tlqr2
    metric: replans
    test: below
    bound: 0.5
    per_step: true
  - claim: "a fraction of MPC's compute time"
    quote: "The significant difference in computational time between MPC and T-LQR2"
    epsilon: 0.4
    algorithm: tlqr2
    versus: mpc
    metric: planning_time_s
    test: ratio_below
    bound: 0.5
figures:
  timing_epsilon: 0.4
  study_epsilons: [0.1, 0.7]
  detail_max_epsilon: 0.4
