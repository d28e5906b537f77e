# What `tlqr-drake report` checks and shows for a sweep of car.yaml.
# The claims are the paper's for the single car (Section 5, "low, medium and
# high noise"); the paper states them in words, the bounds below are how we
# read those words, each a test on a 95% t interval over the runs.
epsilon_tolerance: 0.026      # a claim at 0.05 takes a stored 0.05 (not 0 or 0.1)
claims:
  - claim: "T-LQR's J/J̄ within 1% of MPC's"
    quote: "the decoupled feedback law (T-LQR and MT-LQR) shows near-optimal performance compared to MPC and does not require any replanning operations"
    epsilon: 0.05
    algorithm: tlqr
    versus: mpc
    metric: cost_ratio
    relative: true
    test: within
    bound: 0.01
  - claim: "no replanning needed (T-LQR2's trigger)"
    quote: "does not require any replanning operations"
    epsilon: 0.05
    algorithm: tlqr2
    metric: replans
    test: mean_below
    bound: 1
  - claim: "T-LQR2 well below T-LQR's cost"
    quote: "Beyond a limit replanning (T-LQR2 and MT-LQR2) is essential to constrain the cost from deviating away from the optimal and we call this as the medium noise regime"
    epsilon: 0.4
    algorithm: tlqr2
    versus: tlqr
    metric: cost_ratio
    test: below
    bound: 0
  - claim: "far fewer replans than MPC's one per step"
    quote: "the significant difference in the number of replanning operations, which determines the computational effort, taken by the decoupled approach compared to MPC"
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
  - claim: "MPC-SH close to full-horizon MPC"
    quote: "In the high noise regime, T-LQR2, MT-LQR2 and even MPC-SH perform on a par with MPC"
    epsilon: 1.0
    algorithm: mpc-sh
    versus: mpc
    metric: cost_ratio
    relative: true
    test: below
    bound: 0.05
figures:
  timing_epsilon: 0.4         # Fig. 1: planning time per step, medium noise
  study_epsilons: [0.1, 0.7]  # the J_thresh x H_c study's two noise levels
  detail_max_epsilon: 0.4     # the cost figure's detail panel
