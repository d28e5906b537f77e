#!/usr/bin/env bash
# The replans-versus-cost frontier of every trigger rule (docs/triggers.md).
#
#   bench/frontier_study.sh car results/frontier-car 30
#   bench/frontier_study.sh three_cars results/frontier-three_cars 10
#
# Several sweeps into one resumable store (each rule has its own threshold
# range); rerun the same command to resume or to add runs. Then
# `tlqr-drake report OUT` writes frontier.png and the cheapest-setting table.
set -euo pipefail
scenario=${1:?scenario}; out=${2:?results folder}; runs=${3:-30}
eps=${EPSILONS:-0.1,0.4,0.7,1.0}
workers=${WORKERS:-1}
sweep() { tlqr-drake sweep --scenario "$scenario" --out "$out" --runs "$runs" \
            --epsilons "$eps" --workers "$workers" --no-figures --no-progress "$@" >/dev/null; }
sweep --algorithms tlqr,mpc
if [ "$scenario" = three_cars ]; then
  sweep --algorithms tlqr2 --triggers spliced --thresholds 0.02,0.05,0.1
  sweep --algorithms tlqr2 --triggers spliced --thresholds 0.02,0.05,0.1 --trigger-scope agent
  sweep --algorithms tlqr2 --triggers current --thresholds 0.02,0.05 --trigger-scope agent
  sweep --algorithms tlqr2 --triggers state --thresholds 0.2,0.4 --trigger-scope agent
  sweep --algorithms tlqr2 --triggers mahalanobis --thresholds 0.999,0.9999 --trigger-scope agent
  sweep --algorithms tlqr2 --triggers cost-to-go --thresholds 0.05,0.1
else
  sweep --algorithms tlqr2 --triggers initial,spliced,cost-to-go --thresholds 0.02,0.05,0.1
  sweep --algorithms tlqr2 --triggers current --thresholds 0.01,0.02,0.05
  sweep --algorithms tlqr2 --triggers state --thresholds 0.1,0.2,0.4
  sweep --algorithms tlqr2 --triggers mahalanobis --thresholds 0.99,0.999,0.9999
fi
