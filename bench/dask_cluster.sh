#!/usr/bin/env bash
# A sweep on a Dask cluster of separate processes, started with the `dask` commands a user
# runs on each machine, against the local 2-worker pool on the same grid; then the two
# stores compared run by run (every stored number except wall-clock times).
#
#   bash bench/dask_cluster.sh OUT [EPSILONS] [RUNS]     # default: the paper's eps, 5 runs
#
# Here the scheduler and the workers share this machine; on several machines start
# `dask scheduler` on one and `dask worker tcp://THAT_HOST:8786 ...` on each of the others.
set -euo pipefail
out=${1:?usage: bash bench/dask_cluster.sh OUT [EPSILONS] [RUNS]}
epsilons=${2:-0:1:0.1}
runs=${3:-5}
bin=$(dirname "$0")/../.venv/bin
port=8786
mkdir -p "$out"
uptime | tee "$out/load.txt"

"$bin/dask" scheduler --host 127.0.0.1 --port $port --no-dashboard > "$out/scheduler.log" 2>&1 &
scheduler=$!
# One single-threaded worker process per core (the planner is not shared between threads).
"$bin/dask" worker tcp://127.0.0.1:$port --nworkers 2 --nthreads 1 --no-dashboard \
    --memory-limit 0 > "$out/workers.log" 2>&1 &
workers=$!
trap 'kill $workers $scheduler 2>/dev/null || true' EXIT
sleep 5

sweep() {  # name, then the executor's arguments
    local name=$1; shift
    local start end
    start=$(date +%s.%N)
    "$bin/tlqr-drake" sweep --scenario car --epsilons "$epsilons" --runs "$runs" "$@" \
        --no-figures --no-progress --out "$out/$name" 2> "$out/$name.log"
    end=$(date +%s.%N)
    echo "$name $(echo "$end - $start" | bc) s" | tee -a "$out/times.txt"
}
sweep dask --scheduler tcp://127.0.0.1:$port
sweep pool --workers 2
uptime | tee -a "$out/load.txt"

"$bin/python" - "$out" <<'EOF'
import sqlite3, sys
from pathlib import Path

out = Path(sys.argv[1])
def runs(name):
    with sqlite3.connect(out / name / "results.sqlite") as db:
        db.row_factory = sqlite3.Row
        rows = [dict(r) for r in db.execute("SELECT * FROM runs")]
    keep = lambda k: "time" not in k and k not in ("id", "sweep_id", "created_at", "finished_at")
    return {(r["algorithm"], r["epsilon"], r["run"]): {k: v for k, v in r.items() if keep(k)}
            for r in rows}
dask, pool = runs("dask"), runs("pool")
assert dask.keys() == pool.keys(), "the two stores hold different runs"
differing = [k for k in dask if dask[k] != pool[k]]
print(f"{len(dask)} runs in each store; {len(differing)} differ in any stored number")
EOF
