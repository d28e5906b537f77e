"""``tlqr-drake simulate``: one closed loop, its metrics, its path and time-series figures."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tlqr_drake.cli import options
from tlqr_drake.cli.errors import CommandError
from tlqr_drake.cli.output_paths import check_target, record_written
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.fields import with_fields
from tlqr_drake.core.planner import PlanningError
from tlqr_drake.core.predict import predict, tracking_algorithm
from tlqr_drake.core.scenario import load_scenario, with_solvers
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.plotting.paths import save_paths_figure
from tlqr_drake.plotting.time_series import save_time_series_figure

#: Where the figure goes without --plot.
DEFAULT_FIGURE_FOLDER = Path("results/simulate")


def configure(command: str, parser: argparse.ArgumentParser) -> None:
    """The options of ``simulate``."""
    parser.description = ("Run one closed loop (one algorithm, one noise level, one seed), "
                          "print its metrics and write its path figure.")
    options.add_scenario_option(parser)
    parser.add_argument("--algorithm", default="tlqr2", type=options.algorithm,
                        help=f"one of {', '.join(ALGORITHMS)} (MT-LQR etc. on a team)")
    parser.add_argument("--epsilon", type=options.non_negative_float, default=0.4,
                        help="noise level")
    options.add_seed_option(parser, "noise seed")
    options.add_trigger_options(parser)
    parser.add_argument("--control-horizon", "--horizon", dest="control_horizon", type=int,
                        default=None, help="override H_c, the plan length of MPC-SH "
                                           "(--horizon is the old name)")
    options.add_solver_options(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    options.add_plot_option(parser, f"the path figure (default: in {DEFAULT_FIGURE_FOLDER}/)")
    parser.add_argument("--animate", type=Path, default=None, metavar="FILE.html",
                        help="also write a Meshcat page of the run")
    options.add_force_option(parser)
    options.add_limit_option(parser)
    parser.add_argument("--tube", action="store_true",
                        help="draw the predicted 2-sigma position ellipses (tracking "
                             "algorithms without replanning: see `predict`)")
    parser.set_defaults(func=simulate_command)


def time_series_path(figure: Path) -> Path:
    """Where simulate writes its states-and-controls figure: beside the path figure."""
    return figure.with_name(f"{figure.stem}-time_series{figure.suffix}")


def simulate_command(args: argparse.Namespace) -> int:
    """Check everything, run the loop, print the metrics, write the figure(s)."""
    try:
        check_target("simulate", "--animate", args.animate, options.HTML_SUFFIXES,
                     force=args.force)
        limits = options.limits_of(args)
        scenario = with_solvers(load_scenario(args.scenario, limits=limits),
                                args.initial_solver, args.replan_solver)
        figure = options.figure_path(
            "simulate", args.plot, f"{scenario.name}-{args.algorithm}-"
                                   f"eps{args.epsilon:g}-seed{args.seed}.png",
            DEFAULT_FIGURE_FOLDER, args.force)
        series_path = check_target("simulate", "--plot", time_series_path(figure),
                                   options.FIGURE_SUFFIXES, force=args.force)
        options.check_run_memory("simulate", scenario, [args.algorithm],
                                 [args.control_horizon or scenario.control_horizon], limits)
        if args.tube:
            tracking_algorithm(args.algorithm)
        scenario = with_fields(scenario, {
            field: value for field, value in (
                ("trigger.threshold", args.threshold), ("control_horizon", args.control_horizon),
                ("trigger.rule", args.trigger), ("trigger.scope", args.trigger_scope))
            if value is not None})
        result = simulate(scenario, args.algorithm, args.epsilon, args.seed)
    except PlanningError as error:
        raise CommandError("simulate", f"the nominal plan failed: {error}") from None
    except ValueError as error:
        raise CommandError("simulate", str(error)) from None
    metrics = result.metrics()
    label = ALGORITHMS[args.algorithm].display_name(scenario.num_agents)
    tubes = ([predict(scenario, args.algorithm, [args.epsilon], nominal_plan(scenario))[0]]
             if args.tube else [])
    save_paths_figure(figure, scenario, [(label, result.states)], result.nominal_states,
                      f"{scenario.name}: {label}, eps = {args.epsilon:g}, seed {args.seed}",
                      tubes=tubes)
    record_written([figure])
    metrics["figure"] = str(figure)
    series_figure = save_time_series_figure(
        series_path, scenario, {label: (result.states[None], result.controls[None])},
        (result.nominal_states, result.nominal_controls),
        f"{scenario.name}: {label}, eps = {args.epsilon:g}, seed {args.seed}")
    record_written([series_figure])
    metrics["time_series_figure"] = str(series_figure)
    if args.animate is not None:
        # Imported here: the animation's writers load the store's and pandas' modules.
        from tlqr_drake.cli import animate as animate_command
        metrics["animation"] = str(animate_command.animate_simulation(
            result, scenario, label, args.animate))
    if args.json:
        metrics.pop("planning_time_per_step")
        print(json.dumps(metrics))
        return 0
    print(f"{scenario.name} / {label} / eps = {args.epsilon:g} / seed {args.seed}")
    rows = [("J", f"{metrics['J']:.2f}"), ("Jbar", f"{metrics['Jbar']:.2f}"),
            ("J/Jbar", f"{metrics['cost_ratio']:.4f}"),
            ("replans", f"{metrics['replans']} at steps {metrics['replan_steps']}"),
            ("planning time", f"{metrics['planning_time_s'] * 1e3:.1f} ms in the loop, "
                              f"{metrics['initial_plan_time_s'] * 1e3:.1f} ms before it"),
            ("final goal error", f"{metrics['final_goal_error']:.3f} "
                                 f"{scenario.model.position_unit}".rstrip()),
            ("nominal solver", metrics["nominal_solver"]),
            ("rejected replans", f"{metrics['rejected_replans']} "
                                 f"({metrics['replan_fallbacks']} fallback solves)"),
            ("solver failures", str(metrics["solver_failures"])),
            ("bound violations", str(metrics["state_bound_violations"]))]
    rows.insert(3, ("trigger", f"{metrics['trigger']}, threshold "
                               f"{metrics['trigger_threshold']:g}, {metrics['trigger_scope']} "
                               f"scope"))
    for key in ("min_interagent_distance", "close_steps", "communication_rounds", "messages"):
        if key in metrics:
            rows.append((key.replace("_", " "), f"{metrics[key]:.3g}"))
    rows.append(("figure", str(figure)))
    rows.append(("time series", str(series_figure)))
    if "animation" in metrics:
        rows.append(("animation", metrics["animation"]))
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    return 0
