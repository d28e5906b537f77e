"""``tlqr-drake predict``: a tracking policy's cost statistics and covariances, no simulation."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from tlqr_drake.cli.sweep import add_solver_arguments
from tlqr_drake.core.planner import PlanningError
from tlqr_drake.core.predict import TRACKING_ALGORITHMS, predict
from tlqr_drake.core.scenario import load_scenario, with_solvers
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.montecarlo.grid import parse_float_list
from tlqr_drake.plotting.paths import save_tube_figure


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``predict`` subcommand."""
    parser = subparsers.add_parser(
        "predict", help="predicted mean and std of J/Jbar and the state covariances of a "
                        "tracking policy, from the linearized closed loop")
    parser.add_argument("--scenario", default="car", help="shipped name or YAML path")
    parser.add_argument("--algorithm", default="tlqr", choices=list(TRACKING_ALGORITHMS),
                        help="a full-horizon tracking policy without replanning")
    parser.add_argument("--epsilons", type=_epsilons, default=[0.01, 0.03, 0.1, 0.3],
                        help="comma-separated noise levels (>= 0)")
    parser.add_argument("--json", action="store_true",
                        help="print a JSON list, one object per epsilon")
    parser.add_argument("--plot", type=Path, default=None,
                        help="also write a PNG: per epsilon, --runs simulated paths and "
                             "the predicted 2-sigma position ellipses")
    parser.add_argument("--runs", type=_runs, default=20,
                        help="Monte Carlo runs drawn per epsilon with --plot (default 20)")
    parser.add_argument("--seed", type=_runs, default=0, help="seed of the first run")
    add_solver_arguments(parser)
    parser.set_defaults(func=predict_command)


def _epsilons(text: str) -> list[float]:
    try:
        return parse_float_list(text, option="--epsilons", minimum=0.0)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--epsilons: ")) from None


def _runs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def predict_command(args: argparse.Namespace) -> int:
    try:
        scenario = with_solvers(load_scenario(args.scenario), args.initial_solver,
                                args.replan_solver)
        predictions = predict(scenario, args.algorithm, args.epsilons, nominal_plan(scenario))
    except PlanningError as error:
        print(f"tlqr-drake predict: the nominal plan failed: {error}", file=sys.stderr)
        return 1
    except ValueError as error:
        print(f"tlqr-drake predict: error: {error}", file=sys.stderr)
        return 2
    if args.plot is not None:
        panels = [(p, [simulate(scenario, args.algorithm, p.epsilon, args.seed + k).states
                       for k in range(args.runs)]) for p in predictions]
        label = TRACKING_ALGORITHMS[args.algorithm].display_name(scenario.num_agents)
        save_tube_figure(args.plot, scenario, label, panels, nominal_plan(scenario).states)
    if args.json:
        print(json.dumps([p.to_json() for p in predictions]))
        return 0
    label = TRACKING_ALGORITHMS[args.algorithm].display_name(scenario.num_agents)
    positions = list(scenario.model.position_indices)
    print(f"{scenario.name} / {label}: predicted from the linearized closed loop "
          f"(Jbar = {predictions[0].nominal_cost:.2f})")
    unit = scenario.model.position_unit
    print(f"  {'eps':>6}  {'E[J/Jbar]':>10}  {'std':>9}  final position std per agent"
          + (f" [{unit}]" if unit else ""))
    for p in predictions:
        spread = [float(np.sqrt(np.trace(p.agent_covariances(j, positions)[-1])))
                  for j in range(scenario.num_agents)]
        print(f"  {p.epsilon:>6g}  {p.expected_cost_ratio:>10.5f}  {p.cost_ratio_std:>9.5f}  "
              + ", ".join(f"{s:.3f}" for s in spread))
    if args.plot is not None:
        print(f"  figure: {args.plot}")
    return 0
