"""Failed re-solves are counted, not hidden (item 12 of the reliability issue).

SNOPT limited to one major iteration cannot finish MPC's re-solves (nor
their fallback solves): each attempt fails and the previous plan is kept. Before, ``replans`` counted
only the successful attempts, so the starved MPC looked 35 times cheaper.
"""

import pytest

from tlqr_drake.analysis.aggregate import markdown_table, summarize
from tlqr_drake.analysis.report import write_report
from tlqr_drake.core.scenario import parse_scenario
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.montecarlo.executors import InlineExecutor
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.montecarlo.sweep import SweepRequest, run_sweep

STARVED = ("solvers:\n"
           "  replan:\n    solver: snopt\n    options: {Major iterations limit: 1}\n"
           "  fallback:\n    solver: snopt\n    options: {Major iterations limit: 1}\n")


@pytest.fixture(scope="module")
def starved(car):
    return parse_scenario(car.text + STARVED, "car_starved")


def test_replans_count_every_attempt_and_solver_failures_the_failed_ones(car, starved):
    healthy = simulate(car, "mpc", 0.4, 3).metrics()
    hungry = simulate(starved, "mpc", 0.4, 3)
    metrics = hungry.metrics()
    # MPC attempts a re-solve at every step, whether or not the solver copes
    assert healthy["replans"] == metrics["replans"] == car.horizon
    assert healthy["solver_failures"] == 0
    assert metrics["solver_failures"] == car.horizon - 1
    assert metrics["replan_steps"] == list(range(car.horizon))
    assert len(hungry.replan_steps) == 1          # plans adopted: only step 0's


def test_the_summary_counts_runs_with_solver_failures_and_the_report_warns(
        car, starved, tmp_path):
    store_path = tmp_path / "results.sqlite"
    run_sweep(starved, SweepRequest(["tlqr", "mpc"], [0.4], 2), store_path, InlineExecutor(),
              progress=False)
    with ResultsStore(store_path, readonly=True) as store:
        rows = store.runs()
    failures = {r["algorithm"]: [] for r in rows}
    for r in rows:
        failures[r["algorithm"]].append(r["solver_failures"])
    assert failures["tlqr"] == [0, 0] and min(failures["mpc"]) > 0
    cells = {s.algorithm: s for s in summarize(rows)}
    assert (cells["mpc"].n_solver_failures, cells["tlqr"].n_solver_failures) == (2, 0)
    table = markdown_table(list(cells.values()))
    assert "runs with solver failures" in table.splitlines()[0]
    mpc_line = next(line for line in table.splitlines() if line.startswith("| mpc |"))
    assert mpc_line.split("|")[4].strip() == "2"
    report = write_report(store_path, tmp_path).read_text()
    assert (f"**Warning: solver failures.** mpc at eps = 0.4: 2 run(s), "
            f"{sum(failures['mpc'])} failed re-solve(s).") in report
    assert "tlqr at eps" not in report
