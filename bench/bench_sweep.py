"""Sweep throughput: 1 vs 2 local workers, a 2-worker Dask LocalCluster, the full sweep.

Prints medians over repeats of a fixed sub-sweep (each into a fresh store, pool
start-up included, since a user pays it), and with --full the wall time of the
paper's car sweep (4 algorithms x 11 epsilons x 100 runs). Local pools use
``--start-method`` (default: the warm fork server).

Each sweep is also split at its first stored run: before it, the serial
start-up (the fork server's imports and warm-up, then one run); after it, the
runs at full speed. ``steady_speedup_2_workers`` is the speed-up of that second
part, and ``speedup_bound_2_workers`` what a perfect split of the one-worker
runs would give on top of the measured start-up (Amdahl's law; both paired by
repeat, then the median): a short sweep's end-to-end speed-up cannot pass it
by more than the noise, however fast the workers.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from distributed import LocalCluster

from tlqr_drake.core.algorithms import PAPER_ALGORITHMS
from tlqr_drake.montecarlo.executors import make_executor
from tlqr_drake.core.scenario import load_scenario, with_solvers
from tlqr_drake.montecarlo.sweep import RESULTS_FILE, SweepRequest, run_sweep

ALGORITHMS = PAPER_ALGORITHMS


def time_sweep(scenario, request: SweepRequest, store: Path, **executor_options) -> float:
    """Wall time (s) of one sweep into ``store`` with the given executor."""
    return timed_sweep(scenario, request, store, **executor_options)[0]


def timed_sweep(scenario, request: SweepRequest, store: Path, **executor_options
                ) -> tuple[float, float]:
    """(wall time, seconds to the first stored run) of one sweep, pool start included."""
    start = time.perf_counter()
    with make_executor(**executor_options) as (executor, _):
        began = time.perf_counter() - start
        outcome = run_sweep(scenario, request, store, executor, progress=False)
    elapsed = time.perf_counter() - start
    if outcome.statuses.get("ok", 0) != outcome.total:
        print(f"  warning: statuses {dict(outcome.statuses)}", file=sys.stderr)
    return elapsed, began + outcome.first_result_s


def throughput(scenario, request: SweepRequest, repeats: int, dask: bool = True,
               start_method: str = "forkserver") -> tuple[dict[str, float], dict]:
    """Median runs/s for each backend, interleaved so drift hits all alike; and for the
    local pools, the medians of the split at the first stored run (module docstring)."""
    runs = len(request.grid(scenario).specs)
    times: dict[str, list[float]] = {"1 worker": [], "2 workers": []}
    first: dict[str, list[float]] = {"1 worker": [], "2 workers": []}
    if dask:
        times["Dask 2 workers"] = []
    with tempfile.TemporaryDirectory() as folder:
        for repeat in range(repeats):
            for name, workers in (("1 worker", 1), ("2 workers", 2)):
                options = {"workers": workers, "start_method": start_method}
                store = Path(folder) / f"{name}-{repeat}.sqlite"
                wall, first_result = timed_sweep(scenario, request, store, **options)
                times[name].append(wall)
                first[name].append(first_result)
            if dask:
                with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
                    store = Path(folder) / f"dask-{repeat}.sqlite"
                    times["Dask 2 workers"].append(time_sweep(
                        scenario, request, store, scheduler=cluster.scheduler_address))
            print(f"  repeat {repeat + 1}: " + ", ".join(
                f"{n} {t[-1]:.1f} s" for n, t in times.items()), file=sys.stderr)
    rates = {name: runs / statistics.median(values) for name, values in times.items()}
    steady = {name: [(runs - 1) / (wall - start) for wall, start in zip(times[name], first[name])]
              for name in first}
    # Paired by repeat (the two pool sizes ran back to back): the 1-worker runs'
    # time halved, on top of the 2-worker sweep's own start-up.
    bound = [one / (start_two + (one - start_one) / 2) for one, start_one, start_two
             in zip(times["1 worker"], first["1 worker"], first["2 workers"])]
    split = {"first_result_s": {name: statistics.median(v) for name, v in first.items()},
             "steady_runs_per_s": {name: statistics.median(v) for name, v in steady.items()},
             "steady_speedup_2_workers": statistics.median(
                 two / one for one, two in zip(steady["1 worker"], steady["2 workers"])),
             "speedup_bound_2_workers": statistics.median(bound)}
    return rates, split


def core_loop_s(repeats: int = 3) -> dict[str, float]:
    """Seconds a fixed Python loop takes pinned to each CPU (best of ``repeats``).

    This machine's CPUs are shared with other tenants, and one of them can run
    at half the other's speed for minutes: a 2-worker figure is bounded by the
    slower core, so the stored run says how the cores stood.
    """
    cpus = sorted(os.sched_getaffinity(0))
    speeds = {}
    try:
        for cpu in cpus:
            os.sched_setaffinity(0, {cpu})
            best = float("inf")
            for _ in range(repeats):
                start, total = time.perf_counter(), 0
                for i in range(1_000_000):
                    total += i * i
                best = min(best, time.perf_counter() - start)
            speeds[str(cpu)] = best
    finally:
        os.sched_setaffinity(0, cpus)
    return speeds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", default="car")
    parser.add_argument("--runs", type=int, default=5, help="runs per cell of the sub-sweep")
    parser.add_argument("--epsilons", default="0.1,0.4,0.7,1.0")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--full", type=Path, default=None,
                        help="also run the full 4 x 11 x 100 sweep into this folder")
    parser.add_argument("--full-one-worker", action="store_true",
                        help="with --full: also run it on one worker (key full_speedup_2_workers)")
    parser.add_argument("--replan-solver", default=None,
                        help="override the scenario's replan solver (snopt, sqp, rti, ...)")
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask cluster")
    parser.add_argument("--start-method", default="forkserver",
                        help="local pools' start method (forkserver, spawn)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    if args.full is not None and (args.full / RESULTS_FILE).exists():
        parser.error(f"--full {args.full}: folder already holds results; give a fresh one")
    scenario = with_solvers(load_scenario(args.scenario), replan=args.replan_solver)
    request = SweepRequest(algorithms=ALGORITHMS, runs=args.runs,
                           epsilons=[float(e) for e in args.epsilons.split(",")])
    load = os.getloadavg()[0]
    cores_before = core_loop_s()
    rates, split = throughput(scenario, request, args.repeats, dask=not args.no_dask,
                              start_method=args.start_method)
    runs = len(request.grid(scenario).specs)
    out = {"scenario": scenario.name, "replan_solver": scenario.solvers.replan.solver,
           "replan_options": scenario.solvers.replan.options,
           "start_method": args.start_method,
           "sub_sweep_runs": runs, "repeats": args.repeats,
           "runs_per_s": rates, "speedup_2_workers": rates["2 workers"] / rates["1 worker"],
           **split}
    if args.full is not None:
        full = SweepRequest(algorithms=ALGORITHMS, runs=100,
                            epsilons=[i / 10 for i in range(11)])
        out["full_sweep_s"] = time_sweep(scenario, full, args.full / RESULTS_FILE, workers=2,
                                         start_method=args.start_method)
        if args.full_one_worker:
            one = args.full / "one-worker" / RESULTS_FILE
            one.parent.mkdir()
            out["full_sweep_1_worker_s"] = time_sweep(scenario, full, one, workers=1,
                                                      start_method=args.start_method)
            out["full_speedup_2_workers"] = out["full_sweep_1_worker_s"] / out["full_sweep_s"]
    out["load_1min"] = [load, os.getloadavg()[0]]
    out["core_loop_s"] = [cores_before, core_loop_s()]
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"sub-sweep: {len(request.grid(scenario).specs)} runs "
          f"({', '.join(ALGORITHMS)} x eps {args.epsilons} x {args.runs}), "
          f"median of {args.repeats}")
    for name, rate in rates.items():
        print(f"  {name:15s} {rate:6.2f} runs/s")
    print(f"  speed-up 2 vs 1 worker: {out['speedup_2_workers']:.2f}x"
          + (f"; Dask vs pool: {rates['Dask 2 workers'] / rates['2 workers']:.2f}x"
             if "Dask 2 workers" in rates else ""))
    first = out["first_result_s"]
    print(f"  first stored run after {first['1 worker']:.2f} s (1 worker), "
          f"{first['2 workers']:.2f} s (2 workers); after it, 2 vs 1 worker "
          f"{out['steady_speedup_2_workers']:.2f}x; bound with this start-up "
          f"{out['speedup_bound_2_workers']:.2f}x")
    if "full_sweep_s" in out:
        print(f"full sweep (4 x 11 x 100 = 4400 runs), 2 workers: {out['full_sweep_s']:.0f} s")
    if "full_sweep_1_worker_s" in out:
        print(f"  on 1 worker: {out['full_sweep_1_worker_s']:.0f} s, "
              f"speed-up {out['full_speedup_2_workers']:.2f}x")
    print(f"load {out['load_1min'][0]:.2f} -> {out['load_1min'][1]:.2f}; a fixed loop on each "
          "CPU, before and after: " + "; ".join(
              ", ".join(f"cpu {cpu} {s:.3f} s" for cpu, s in cores.items())
              for cores in out["core_loop_s"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
