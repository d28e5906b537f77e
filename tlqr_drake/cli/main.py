"""The ``tlqr-drake`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tlqr_drake.cli import animate as animate_command
from tlqr_drake.cli import predict as predict_command
from tlqr_drake.cli import sweep as sweep_commands
from tlqr_drake.cli.errors import EXIT_INPUT, CommandError, run_command
from tlqr_drake.cli.output_paths import check_target, is_store_file, record_written
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.core.planner import PlanningError
from tlqr_drake.core.predict import predict, tracking_algorithm
from tlqr_drake.core.scenario import list_scenarios, load_scenario, with_solvers
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.core.triggers import TRIGGERS
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.plotting.time_series import save_time_series_figure
from tlqr_drake.plotting.paths import save_paths_figure


#: What --plot may end in (matplotlib writes these without extra packages).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def figure_path(plot: str | None, default_name: str, force: bool = False) -> Path:
    """Where simulate writes its figure: the file named, or inside a folder named.

    Raises:
        CommandError: a path that is neither an existing folder nor a file
            with a figure suffix in an existing, writable folder, or one the
            overwrite rule refuses (``output_paths``).
    """
    if plot is None:
        path = Path("results/simulate") / default_name
    else:
        path = Path(plot)
        if plot and path.is_dir():
            path = path / default_name
        elif plot and path.suffix.lower() not in FIGURE_SUFFIXES and not is_store_file(path):
            raise CommandError("simulate", f"--plot {plot}: neither an existing folder nor a "
                                           f"file ending in {', '.join(FIGURE_SUFFIXES)}")
    return check_target("simulate", "--plot", path, FIGURE_SUFFIXES, force=force,
                        folder_must_exist=plot is not None)


def time_series_path(figure: Path) -> Path:
    """Where simulate writes its states-and-controls figure: beside the paths figure."""
    return figure.with_name(f"{figure.stem}-time_series{figure.suffix}")


def _simulate(args: argparse.Namespace) -> int:
    try:
        check_target("simulate", "--animate", args.animate, animate_command.HTML_SUFFIXES,
                     force=args.force)
        limits = sweep_commands.limits_of(args)
        scenario = with_solvers(load_scenario(args.scenario, limits=limits),
                                args.initial_solver, args.replan_solver)
        figure = figure_path(args.plot, f"{scenario.name}-{args.algorithm}-"
                                        f"eps{args.epsilon:g}-seed{args.seed}.png", args.force)
        series_path = check_target("simulate", "--plot", time_series_path(figure),
                                   FIGURE_SUFFIXES, force=args.force)
        sweep_commands.check_run_memory(
            "simulate", scenario, [args.algorithm],
            [args.control_horizon or scenario.control_horizon], limits)
        if args.tube:
            tracking_algorithm(args.algorithm)
        result = simulate(scenario, args.algorithm, args.epsilon, args.seed,
                          threshold=args.threshold,
                          control_horizon=args.control_horizon, trigger=args.trigger,
                          trigger_scope=args.trigger_scope)
    except PlanningError as error:
        print(f"tlqr-drake simulate: the nominal plan failed: {error}", file=sys.stderr)
        return 1
    except ValueError as error:
        raise CommandError("simulate", str(error), EXIT_INPUT) from None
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


def _scenarios(args: argparse.Namespace) -> int:
    for name in list_scenarios():
        s = load_scenario(name)
        print(f"{name:<16} {s.model.name:<13} M={s.num_agents}  T={s.horizon}  "
              f"dt={s.dt:g}  {s.description}")
    return 0


def _triggers(args: argparse.Namespace) -> int:
    for name, rule in TRIGGERS.items():
        scopes = "team, agent" if rule.agent_form else "team"
        print(f"{name:<12} {rule.summary}\n{'':<12} threshold: {rule.threshold.help}; "
              f"scope: {scopes}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tlqr-drake",
        description="Decoupled feedback (T-LQR, T-LQR2, MT-LQR) against MPC under "
                    "actuator noise, on Drake.")
    commands = parser.add_subparsers(dest="command", required=True)

    sim = commands.add_parser("simulate", help="run one closed loop and print its metrics")
    sim.add_argument("--scenario", default="car", help="shipped name or YAML path")
    sim.add_argument("--algorithm", default="tlqr2", choices=list(ALGORITHMS),
                     help="tlqr, tlqr2, mpc, mpc-sh (MT-LQR etc. on a team)")
    sim.add_argument("--epsilon", type=float, default=0.4, help="noise level (>= 0)")
    sim.add_argument("--seed", type=int, default=0, help="noise seed in [0, 2^32 - 1]")
    sim.add_argument("--trigger", default=None, metavar="NAME",
                     help="trigger rule (see `tlqr-drake triggers`; default: the scenario's)")
    sim.add_argument("--threshold", type=float, default=None,
                     help="the trigger's threshold (J_thresh for the cost rules, e.g. 0.02)")
    sim.add_argument("--trigger-scope", default=None, choices=("team", "agent"),
                     help="team: one test on the team (M reports a step); agent: each "
                          "agent tests its own share, the team replans when any fires")
    sim.add_argument("--control-horizon", "--horizon", dest="control_horizon", type=int,
                     default=None, help="override H_c, the plan length of MPC-SH "
                                        "(--horizon is the old name)")
    sweep_commands.add_solver_arguments(sim)
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.add_argument("--plot", default=None,
                     help="the path figure: a .png/.pdf/.svg file, or an existing folder "
                          "to write it in (default results/simulate/)")
    sim.add_argument("--animate", type=Path, default=None, metavar="FILE.html",
                     help="also write a Meshcat page of the run")
    sim.add_argument("--force", action="store_true",
                     help="overwrite an existing file that tlqr-drake did not write")
    sweep_commands.add_limit_option(sim)
    sim.add_argument("--tube", action="store_true",
                     help="draw the predicted 2-sigma position ellipses (tracking "
                          "algorithms without replanning: see `predict`)")
    sim.set_defaults(func=_simulate)

    listing = commands.add_parser("scenarios", help="list the shipped scenarios")
    listing.set_defaults(func=_scenarios)

    rules = commands.add_parser("triggers", help="list the replan trigger rules")
    rules.set_defaults(func=_triggers)

    sweep_commands.register(commands)
    animate_command.register(commands)
    predict_command.register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return run_command(args)


if __name__ == "__main__":
    sys.exit(main())
