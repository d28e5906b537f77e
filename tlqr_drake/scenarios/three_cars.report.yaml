# What `tlqr-drake report` checks and shows for a sweep of three_cars.yaml.
# The paper's claims for three agents (Section 5, multi-agent results): the
# decoupled feedback is near-optimal without replanning at low noise, MT-LQR2
# replans far less than MPC (which plans jointly every step, i.e. the agents
# communicate every step), is on a par with MPC at high noise, and MPC-SH
# with H_c = 7 outperforms full-horizon MPC there. Bounds are our reading.
epsilon_tolerance: 0.026
claims:
  - claim: "MT-LQR's J/J̄ within 1% of MPC's"
    quote: "the decoupled feedback law (T-LQR and MT-LQR) shows near-optimal performance compared to MPC and does not require any replanning operations"
    epsilon: 0.1
    algorithm: tlqr
    versus: mpc
    metric: cost_ratio
    relative: true
    test: within
    bound: 0.01
  - claim: "far fewer replans (communication rounds) than MPC's one per step"
    quote: "the significant difference in the number of replanning operations, which determines the computational effort, taken by the decoupled approach compared to MPC"
    epsilon: 0.4
    algorithm: tlqr2
    metric: communication_rounds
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
  - claim: "MT-LQR2 on a par with MPC"
    quote: "In the high noise regime, T-LQR2, MT-LQR2 and even MPC-SH perform on a par with MPC"
    epsilon: 1.0
    algorithm: tlqr2
    versus: mpc
    metric: cost_ratio
    relative: true
    test: within
    bound: 0.05
  - claim: "MPC-SH outperforms full-horizon MPC"
    quote: "MPC-SH with H_c=7 outperforms MPC with H_c=35 at high noise levels"
    epsilon: 1.0
    algorithm: mpc-sh
    versus: mpc
    metric: cost_ratio
    test: below
    bound: 0
figures:
  timing_epsilon: 0.4
  study_epsilons: [0.1, 0.7]
  detail_max_epsilon: 0.4
