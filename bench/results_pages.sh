#!/usr/bin/env bash
# The results pages docs/results/<scenario>.md: one sweep per shipped scenario, then
# `tlqr-drake report --markdown`, which writes the page, copies its figures beside it
# and puts the report command on the page's first line (the sweep command is in the
# page's manifest). The stores go to results/pages/<scenario>; a killed run resumes
# where it stopped when the script is run again. Run counts are sized to a 2-core
# machine: pages with fewer runs than the paper's 100 say so at their top.
#
#   bash bench/results_pages.sh                 # every scenario
#   bash bench/results_pages.sh car three_cars  # some
#   RUNS_A_CELL=30 bash bench/results_pages.sh car   # fewer runs a cell (a partial page)
set -euo pipefail
cd "$(dirname "$0")/.."
TD=${TD:-.venv/bin/tlqr-drake}
ALL_EPS=0:1:0.1
# The car's claims also test the low-noise end (0.05); the regimes want small steps there.
CAR_EPS=0,0.01,0.02,0.03,0.05,0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.0

page() {  # scenario runs epsilons note [sweep options]
    local name=$1 runs=$2 epsilons=$3 note=$4
    local out=results/pages/$name
    local start=$SECONDS
    # Exit status 5: some runs were stored diverged (the quadrotor at high eps); the
    # page reports them, so it is still written.
    "$TD" sweep --scenario "$name" --epsilons "$epsilons" --runs "$runs" --out "$out" \
        --no-progress --no-figures ${5:-} || [ $? -eq 5 ]
    echo "$name: sweep $((SECONDS - start)) s wall, load: $(cut -d' ' -f1-3 /proc/loadavg)" >&2
    # --force: the tracked pages were written by an earlier clone (no record of them here).
    "$TD" report "$out" --markdown "docs/results/$name.md" --note "$note" --force
}

declare -A RUNS=([car]=100 [car_trailers]=50 [car_obstacles]=50 [three_cars]=50 [quadrotor]=20
                 [acrobot]=5 [cart_pole]=5)
declare -A EPS=([car]=$CAR_EPS [car_trailers]=$ALL_EPS [car_obstacles]=$ALL_EPS
                [three_cars]=$ALL_EPS [quadrotor]=0,0.05,0.1,0.2,0.4,0.7,1.0
                [acrobot]=0.02,0.05,0.1 [cart_pole]=0.02,0.05,0.1)
# The MultibodyPlant robots plan through AutoDiffXd callbacks (SNOPT replans, 1-5 s
# each under load): three algorithms, one worker, so the 2-core machine stays
# usable, and a run timeout for MPC's 40 replans at load ~15 (a run took > 200 s).
PLANT="--algorithms tlqr,tlqr2,mpc --workers 1 --run-timeout 1500 --retry-failed"
declare -A OPTIONS=([acrobot]=$PLANT [cart_pole]=$PLANT)

for name in "${@:-car car_trailers car_obstacles three_cars quadrotor acrobot cart_pole}"; do
    for scenario in $name; do
        runs=${RUNS_A_CELL:-${RUNS[$scenario]}}
        if [ "$runs" -lt 100 ]; then
            note="Partial: $runs runs per cell (the paper's figures use 100), sized to a 2-core machine."
        else
            note="$runs runs per cell."
        fi
        page "$scenario" "$runs" "${EPS[$scenario]}" "$note" "${OPTIONS[$scenario]:-}"
    done
done
