"""``tlqr-drake animate``: a Meshcat page (and a GIF) of a run, simulated or stored.

Every input is checked, and the output files probed for writing, before any
simulation, so a mistake costs one line and no time. The page is made here in
the parent process from the runs' states (Meshcat is single-threaded).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from tlqr_drake.cli import options
from tlqr_drake.cli.errors import CommandError
from tlqr_drake.cli.output_paths import check_target, record_written
from tlqr_drake.core.algorithms import get_algorithm
from tlqr_drake.core.fields import with_fields
from tlqr_drake.core.file_errors import naming
from tlqr_drake.core.size_limits import SizeLimits
from tlqr_drake.core.planner import PlanningError
from tlqr_drake.core.scenario import Scenario, load_scenario, with_solvers
from tlqr_drake.diagrams.simulate import SimulationResult, simulate
from tlqr_drake.montecarlo.store import StoreError, check_integrity, check_store
from tlqr_drake.montecarlo.sweep import RESULTS_FILE
from tlqr_drake.plotting.animation import AnimatedRun, AnimationError, animation_html
from tlqr_drake.plotting.animation_gif import save_animation_gif
from tlqr_drake.plotting.stored_runs import SelectionError, load_stored_runs

#: What the page and the GIF may be called.
GIF_SUFFIXES = (".gif",)


def write_outputs(scenario: Scenario, runs: Sequence[AnimatedRun], title: str,
                  html_path: Path | None, gif_path: Path | None) -> list[Path]:
    """The page and/or the GIF (folders made); AnimationError if Meshcat cannot start.

    Each written file is recorded as this package's (``output_paths``).
    """
    written = []
    if html_path is not None:
        html_path.parent.mkdir(parents=True, exist_ok=True)
        page = animation_html(scenario, runs, title)
        with naming(html_path):
            html_path.write_text(page, encoding="utf-8")
        written.append(html_path)
    if gif_path is not None:
        gif_path.parent.mkdir(parents=True, exist_ok=True)
        written.append(save_animation_gif(gif_path, scenario, runs, title))
    record_written(written)
    return written


def simulated_runs(scenario: Scenario, algorithms: Sequence[str], epsilon: float, seed: int,
                   threshold: float | None = None,
                   control_horizon: int | None = None) -> list[AnimatedRun]:
    """Simulate each algorithm on the same noise (same seed): one pane each."""
    out = []
    scenario = with_fields(scenario, {field: value for field, value in (
        ("trigger.threshold", threshold), ("control_horizon", control_horizon))
        if value is not None})
    for name in algorithms:
        result: SimulationResult = simulate(scenario, name, epsilon, seed)
        out.append(AnimatedRun.from_result(
            result, get_algorithm(name).display_name(scenario.num_agents)))
    return out


def animate_command(args: argparse.Namespace) -> int:
    """Check everything, get the runs (simulate or read the store), write the files."""
    if args.out is None and args.gif is None:
        raise CommandError("animate", "give --out FILE.html and/or --gif FILE.gif")
    algorithms = args.algorithms or [args.algorithm]
    html_path = check_target("animate", "--out", args.out, options.HTML_SUFFIXES, force=args.force)
    gif_path = check_target("animate", "--gif", args.gif, GIF_SUFFIXES, force=args.force)
    if args.dir is not None:
        if (args.scenario is not None or args.seed is not None
                or args.initial_solver is not None or args.replan_solver is not None):
            raise CommandError("animate", "with a results folder give --run K (its noise), "
                                          "not --scenario or --seed (nor solvers): the store "
                                          "names them")
        store_path = args.dir / RESULTS_FILE
        try:
            check_store(store_path)
            if not store_path.exists():
                raise StoreError(f"{args.dir}: no {RESULTS_FILE} (run `tlqr-drake sweep` first)")
            check_integrity(store_path)
            scenario, runs = load_stored_runs(store_path, algorithms, args.epsilon,
                                              args.run or 0, args.threshold,
                                              args.control_horizon)
        except (StoreError, SelectionError, ValueError) as error:
            raise CommandError("animate", str(error)) from None
        noise = f"run {args.run or 0}"
    else:
        if args.run is not None:
            raise CommandError("animate", "--run K selects a stored run: give the results "
                                          "folder (or --seed)")
        try:
            scenario = with_solvers(load_scenario(args.scenario or "car"),
                                    args.initial_solver, args.replan_solver)
            options.check_run_memory("animate", scenario, algorithms,
                                     [args.control_horizon or scenario.control_horizon],
                                     SizeLimits())
            runs = simulated_runs(scenario, algorithms, args.epsilon, args.seed or 0,
                                  args.threshold, args.control_horizon)
        except PlanningError as error:
            raise CommandError("animate", f"the nominal plan failed: {error}") from None
        except (ValueError, OSError) as error:
            raise CommandError("animate", str(error)) from None
        noise = f"seed {args.seed or 0}"
    title = (f"{scenario.name}: {' vs '.join(r.label for r in runs)}, "
             f"eps = {args.epsilon:g}, {noise}")
    try:
        written = write_outputs(scenario, runs, title, html_path, gif_path)
    except AnimationError as error:
        raise CommandError("animate", str(error)) from None
    for run in runs:
        print(f"{run.label:<8} {run.summary}", file=sys.stderr)
    for path in written:
        print(path)
    return 0


def configure(command: str, parser: argparse.ArgumentParser) -> None:
    """The options of ``animate``."""
    parser.description = (
        "Animate one run, or several algorithms on the same noise side by side, as a "
        "self-contained Meshcat page (--out) and/or a GIF (--gif). Without DIR the runs are "
        "simulated from --scenario and --seed; with DIR they are read from its sweep store "
        "(--run K).")
    parser.add_argument("dir", type=Path, nargs="?", default=None,
                        help="a sweep's results folder (holds results.sqlite)")
    parser.add_argument("--scenario", default=None,
                        help="shipped scenario name or YAML path of a simulated run "
                             "(default: car)")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--algorithm", default="tlqr2", type=options.algorithm,
                       help="one algorithm")
    which.add_argument("--algorithms", default=None, type=options.algorithm_list,
                       help="several, comma-separated, side by side on the same noise")
    parser.add_argument("--epsilon", type=options.non_negative_float, default=0.4,
                        help="noise level")
    options.add_seed_option(parser, "noise seed of a simulated run (default: 0)", default=None)
    parser.add_argument("--run", type=options.non_negative_int, default=None,
                        help="stored run index k (default: 0)")
    parser.add_argument("--threshold", type=options.threshold, default=None,
                        help="the trigger's threshold (the scenario's, or the sweep's "
                             "default)")
    parser.add_argument("--control-horizon", type=options.positive_int, default=None,
                        help="H_c of MPC-SH (the scenario's, or the sweep's default)")
    options.add_solver_options(parser)
    parser.add_argument("--out", type=Path, default=None, help="the HTML page to write")
    parser.add_argument("--gif", type=Path, default=None, help="a GIF to write (matplotlib)")
    options.add_force_option(parser)
    parser.set_defaults(func=animate_command)


def animate_simulation(result: SimulationResult, scenario: Scenario, label: str,
                       out: Path) -> Path:
    """``simulate --animate``: the page of the run just simulated."""
    title = f"{scenario.name}: {label}, eps = {result.epsilon:g}, seed {result.seed}"
    try:
        write_outputs(scenario, [AnimatedRun.from_result(result, label)], title, out, None)
    except AnimationError as error:
        raise CommandError("simulate", str(error)) from None
    return out
