"""``tlqr-drake predict``: a tracking policy's cost statistics and covariances, no simulation."""

from __future__ import annotations

import argparse
import json

import numpy as np

from tlqr_drake.cli import options
from tlqr_drake.cli.errors import CommandError
from tlqr_drake.cli.output_paths import record_written
from tlqr_drake.core.planner import PlanningError
from tlqr_drake.core.predict import TRACKING_ALGORITHMS, predict
from tlqr_drake.core.scenario import load_scenario, with_solvers
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.montecarlo.grid import run_seed
from tlqr_drake.plotting.paths import save_tube_figure


def configure(command: str, parser: argparse.ArgumentParser) -> None:
    """The options of ``predict``."""
    parser.description = (
        "Predict, without simulating, the mean and std of J/Jbar and the state covariances "
        "of a full-horizon tracking policy from the closed loop linearized about the "
        "nominal plan; --plot draws them over simulated runs.")
    options.add_scenario_option(parser)
    parser.add_argument("--algorithm", default="tlqr", choices=list(TRACKING_ALGORITHMS),
                        help="a full-horizon tracking policy without replanning")
    parser.add_argument("--epsilons", type=options.epsilon_list, default="0.01,0.03,0.1,0.3",
                        help="noise levels: start:stop:step (stop included) or a list")
    parser.add_argument("--json", action="store_true",
                        help="print a JSON list, one object per epsilon")
    options.add_plot_option(parser, "also write a figure: per epsilon, --runs simulated "
                                    "paths and the predicted 2-sigma position ellipses")
    options.add_force_option(parser)
    parser.add_argument("--runs", type=options.positive_int, default=20,
                        help="Monte Carlo runs drawn per epsilon with --plot")
    options.add_seed_option(parser, "base seed of the --plot runs (run k at eps draws the "
                                    "seed sweep --seed gives it)")
    options.add_solver_options(parser)
    parser.set_defaults(func=predict_command)


def predict_command(args: argparse.Namespace) -> int:
    """Check, predict, print (and draw with --plot)."""
    try:
        scenario = with_solvers(load_scenario(args.scenario), args.initial_solver,
                                args.replan_solver)
        figure = options.figure_path("predict", args.plot,
                                     f"{scenario.name}-{args.algorithm}-tubes.png",
                                     force=args.force)
        predictions = predict(scenario, args.algorithm, args.epsilons, nominal_plan(scenario))
    except PlanningError as error:
        raise CommandError("predict", f"the nominal plan failed: {error}") from None
    except ValueError as error:
        raise CommandError("predict", str(error)) from None
    if figure is not None:
        panels = [(p, [simulate(scenario, args.algorithm, p.epsilon,
                                run_seed(args.seed, p.epsilon, k)).states
                       for k in range(args.runs)]) for p in predictions]
        label = TRACKING_ALGORITHMS[args.algorithm].display_name(scenario.num_agents)
        save_tube_figure(figure, scenario, label, panels, nominal_plan(scenario).states)
        record_written([figure])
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
    if figure is not None:
        print(f"  figure: {figure}")
    return 0
