"""Runs in the authors' order, one after another: the driver chained runs need.

Under ``conventions.nominal_reuse: reference_code`` a T-LQR2 run starts from
the plan the previous run left (core/nominal_reuse.py), so a run's numbers
depend on every run before it: the order is part of the experiment. This
driver fixes it as the authors' scripts do: noise levels in increasing order,
runs 0 .. runs-1 within each, one process. Run k at eps has the sweep's seed
``run_seed(base_seed, eps, k)``, so it sees the noise a sweep's run k sees
(paired with it). Under ``paper`` (and for algorithms whose runs leave the
plan alone) every run starts from the algorithm's first plan: the numbers of
independent runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from tlqr_drake.core.algorithms import get_algorithm
from tlqr_drake.core.nominal_reuse import carried_plan, carries_plan, reuses_nominal
from tlqr_drake.core.planner import Plan
from tlqr_drake.core.scenario import Scenario
from tlqr_drake.core.seeds import check_seed
from tlqr_drake.diagrams.closed_loop import check_run_arguments, first_plan
from tlqr_drake.diagrams.simulate import SimulationResult, simulate
from tlqr_drake.montecarlo.grid import run_seed


@dataclass(frozen=True)
class SequenceRun:
    """One run of a sequence: where it sits, the plan it started from, what it did."""

    epsilon: float
    run: int
    seed: int
    start_plan: Plan
    result: SimulationResult


def check_sequence(epsilons: Sequence[float], runs: int, base_seed: int) -> None:
    """One error naming the argument unless the sequence can be run."""
    if not len(epsilons):
        raise ValueError("epsilons: at least one noise level")
    for epsilon in epsilons:
        check_run_arguments(epsilon, 0)
    if any(b <= a for a, b in zip(epsilons, epsilons[1:])):
        raise ValueError(f"epsilons: chained runs take the levels in increasing order "
                         f"(the authors' order), got {list(epsilons)}")
    if not isinstance(runs, int) or runs < 1:
        raise ValueError(f"runs: must be an integer >= 1, got {runs!r}")
    check_seed(base_seed, "base seed")


def run_sequence(scenario: Scenario, algorithm: str, epsilons: Sequence[float], runs: int,
                 base_seed: int = 0) -> list[SequenceRun]:
    """Every (eps, run) of one algorithm in order, each from the plan the scenario says.

    Raises:
        ValueError: an unknown algorithm, levels not increasing, runs < 1 or a
            bad seed, before any simulation.
    """
    entry = get_algorithm(algorithm)
    check_sequence(epsilons, runs, base_seed)
    horizon_cap = scenario.control_horizon if entry.short_horizon else scenario.horizon
    fresh = first_plan(scenario, horizon_cap, entry.feedback, entry.terminal)
    chained = reuses_nominal(scenario) and carries_plan(entry)
    plan, out = fresh, []
    for epsilon in epsilons:
        for k in range(runs):
            seed = run_seed(base_seed, epsilon, k)
            result = simulate(scenario, algorithm, epsilon, seed,
                              start_plan=plan if chained else None)
            out.append(SequenceRun(float(epsilon), k, seed, plan, result))
            if chained:
                plan = carried_plan(result.plans, scenario)
    return out
