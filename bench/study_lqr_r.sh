#!/usr/bin/env bash
# The example study of docs/sweeps.md: the car's J/J̄ and replans over the LQR
# weight R (the scenario's and a tenth of it) and eps, T-LQR, T-LQR2 and MPC.
#
#   bench/study_lqr_r.sh results/study-lqr-r 10
#
# One resumable store (rerun to resume or, with more runs, to add to it); the
# results page docs/results/study-lqr-r.md and its figures come from it.
set -euo pipefail
out=${1:?results folder}; runs=${2:-10}
tlqr-drake sweep --scenario car --algorithms tlqr,tlqr2,mpc --epsilons 0.1,0.4,0.8 \
  --runs "$runs" --vary 'lqr.R=[1000,10000];[100,1000]' --workers "${WORKERS:-1}" \
  --out "$out" --no-figures --no-progress >/dev/null
tlqr-drake report "$out" --by lqr.R --markdown docs/results/study-lqr-r.md \
  --note "Partial: $runs runs a cell (a small example study, not a result)"
