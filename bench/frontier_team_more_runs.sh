#!/usr/bin/env bash
# More runs for the three cars' most telling settings (docs/triggers.md): MPC, T-LQR and the
# spliced and state rules, into the store of bench/frontier_study.sh three_cars.
#   bench/frontier_team_more_runs.sh results/frontier-three_cars 10
set -euo pipefail
o=${1:?results folder of bench/frontier_study.sh three_cars}; runs=${2:-10}
s() { tlqr-drake sweep --scenario three_cars --out $o --runs "$runs" --epsilons 0.1,0.4,0.7,1.0 --workers "${WORKERS:-2}" --no-figures --no-progress "$@" >/dev/null; }
s --algorithms tlqr,mpc
s --algorithms tlqr2 --triggers state --thresholds 0.2,0.4 --trigger-scope agent
s --algorithms tlqr2 --triggers spliced --thresholds 0.02 --trigger-scope agent
s --algorithms tlqr2 --triggers spliced --thresholds 0.02
