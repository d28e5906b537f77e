"""Runs to animate, read back from a sweep's store instead of simulated again.

The store keeps every state of each run (the ``states`` series), so a page of a
stored run shows exactly what the sweep computed. A selection that the store
does not hold fails with one line naming the option and what is stored.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tlqr_drake.analysis.cells import DefaultCell, same_value
from tlqr_drake.analysis.sweep_data import algorithm_label, base_variant_runs, read_runs
from tlqr_drake.core.robot_description import stored_scenario
from tlqr_drake.core.scenario import Scenario, ScenarioError
from tlqr_drake.montecarlo.store import ResultsStore
from tlqr_drake.plotting.animation import AnimatedRun


class SelectionError(ValueError):
    """The store holds no run matching the requested selection."""


def _listing(values) -> str:
    return ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in sorted(set(values)))


def load_stored_runs(store_path: Path, algorithms: Sequence[str], epsilon: float, run: int,
                     threshold: float | None = None,
                     control_horizon: int | None = None) -> tuple[Scenario, list[AnimatedRun]]:
    """The latest sweep's scenario and the chosen run of each algorithm.

    The scenario is read from the store without importing its robot (a
    ``module:attribute`` robot is drawn from the stored description).

    Args:
        store_path: the sweep's ``results.sqlite``.
        algorithms: registry names, one pane each.
        epsilon: the noise level.
        run: the run index k (same noise for every algorithm).
        threshold, control_horizon: the cell; the sweep's defaults when None
            (every other varied field, and the trigger's rule and scope, at
            the scenario's own value).

    Raises:
        SelectionError: naming the option whose value the store lacks.
    """
    with ResultsStore(store_path, readonly=True) as store:
        manifest = store.latest_manifest()
        try:
            scenario = stored_scenario(manifest["scenario_text"], manifest["scenario_name"],
                                       manifest.get("robot"))
        except ScenarioError as error:
            raise SelectionError(f"{store_path}: the stored scenario: {error}") from None
        default = DefaultCell.of(manifest)
        cell = DefaultCell(default.threshold if threshold is None else float(threshold),
                           default.control_horizon if control_horizon is None
                           else int(control_horizon))
        # A study over other fields (lqr.R, ...): the run at the scenario's own values.
        shown = set(base_variant_runs(read_runs(store_path, manifest["scenario_hash"]),
                                      manifest)["id"])
        rows = [r for r in store.runs(manifest["scenario_hash"])
                if r["id"] in shown and cell.matches(r["threshold"], r["control_horizon"])]
        if not rows:
            raise SelectionError(
                f"--threshold {cell.threshold:g} / --control-horizon {cell.control_horizon}: "
                f"no runs in {store_path} for this cell")
        out = []
        for name in algorithms:
            mine = [r for r in rows if r["algorithm"] == name]
            if not mine:
                raise SelectionError(f"--algorithm {name}: not in {store_path}; stored: "
                                     f"{_listing(r['algorithm'] for r in rows)}")
            at_eps = [r for r in mine if same_value(r["epsilon"], epsilon)]
            if not at_eps:
                raise SelectionError(f"--epsilon {epsilon:g}: {name} has no runs at it; "
                                     f"stored: {_listing(r['epsilon'] for r in mine)}")
            chosen = [r for r in at_eps if r["run"] == run]
            if not chosen:
                runs = sorted(r["run"] for r in at_eps)
                raise SelectionError(f"--run {run}: no such run of {name} at eps "
                                     f"{epsilon:g}; stored runs {runs[0]}..{runs[-1]}")
            row = chosen[0]
            if row["status"] == "failed":
                raise SelectionError(f"--run {run}: {name} failed in the sweep "
                                     f"({row['error']}); nothing to draw")
            series = store.series(row["id"])
            if series["states"] is None or series["nominal_states"] is None:
                raise SelectionError(
                    f"{store_path}: run {run} of {name} was stored without its states "
                    "(a sweep made before animations); rerun the sweep into a new folder")
            out.append(AnimatedRun(
                name=name, label=algorithm_label(name, scenario.num_agents),
                states=np.asarray(series["states"], dtype=float),
                nominal_states=np.asarray(series["nominal_states"], dtype=float),
                replan_steps=tuple(series["replan_steps"] or ()),
                summary=_summary(row)))
    return scenario, out


def _summary(row: dict) -> str:
    ratio = row["cost_ratio"]
    cost = f"J/Jbar {ratio:.3f}" if ratio is not None else "J/Jbar not finite"
    return f"{cost}, {row['replans']} replans"
