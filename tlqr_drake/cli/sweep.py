"""The ``sweep``, ``plot``, ``report``, ``export`` and ``migrate`` commands of ``tlqr-drake``.

Every check that can fail (the epsilon range, the run count, the scenario,
the results file, the scheduler) happens before the first run starts and
before anything is written, so a mistyped command never costs a sweep or
overwrites one. Errors are one line, ``tlqr-drake COMMAND: error: ...``,
with the exit statuses of ``tlqr_drake.cli.errors``.
"""

from __future__ import annotations

import argparse
import importlib
import math
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tlqr_drake.cli import options
from tlqr_drake.cli.errors import (
    EXIT_BUSY, EXIT_EXECUTOR_LOST, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_RUNS_WENT_WRONG,
    CommandError, check_writable_folder)
from tlqr_drake.cli.output_paths import (
    check_folder_targets, check_target, record_written)
from tlqr_drake.core.algorithms import PAPER_ALGORITHMS
from tlqr_drake.core.scenario import load_scenario, with_solvers
from tlqr_drake.core.size_limits import (
    LimitExceeded, SizeLimits, default_run_timeout_s)
from tlqr_drake.core.triggers import TRIGGER_SCOPES
from tlqr_drake.montecarlo.executors import (
    START_METHODS, SchedulerUnreachable, default_workers, make_executor)
from tlqr_drake.montecarlo.grid import Axis, parse_axis, parse_float_list, parse_int_list
from tlqr_drake.montecarlo.migrate import migrate_store
from tlqr_drake.montecarlo.store import (
    SCHEMA_VERSION, ResultsStore, StoreBusy, StoreError, check_integrity, check_store,
    store_lock)
from tlqr_drake.montecarlo.sweep import (
    RESULTS_FILE, ExecutorLost, SweepRequest, check_resumable, run_sweep)

if TYPE_CHECKING:  # only for annotations: the module loads pandas
    from tlqr_drake.analysis.claims import ReportSpec

DEFAULT_ALGORITHMS = PAPER_ALGORITHMS
#: What export may write, by format.
EXPORT_SUFFIXES = {"csv": (".csv",), "parquet": (".parquet", ".pq")}


#: The summary, report and figure writers: pandas, scipy.stats and matplotlib, about
#: 2 s to import. The commands import them where they write, so a mistyped command
#: fails without paying it.
WRITER_MODULES = ("tlqr_drake.analysis.export", "tlqr_drake.analysis.report",
                  "tlqr_drake.plotting.figures")


def load_writers() -> None:
    """Import WRITER_MODULES: ``sweep`` calls this while its workers start, so the
    import overlaps theirs instead of following the sweep."""
    for module in WRITER_MODULES:
        importlib.import_module(module)


def _folder_outputs() -> tuple[str, ...]:
    """What plot and report may write into a results folder (figures by name)."""
    from tlqr_drake.analysis.report import FIGURE_NAMES, SUMMARY_CSV, SUMMARY_MD
    return (SUMMARY_CSV, SUMMARY_MD, *FIGURE_NAMES)


def configure(command: str, parser: argparse.ArgumentParser) -> None:
    """The options of ``sweep``, ``plot``, ``report``, ``check-store``, ``export`` or
    ``migrate``."""
    {"sweep": _configure_sweep, "plot": _configure_plot, "report": _configure_report,
     "check-store": _configure_check_store, "export": _configure_export,
     "migrate": _configure_migrate}[command](parser)


def _configure_sweep(sweep: argparse.ArgumentParser) -> None:
    sweep.description = ("Run a Monte Carlo sweep, store every run in OUT/results.sqlite "
                         "(rerunning skips finished runs), then print and save the summary "
                         "table and write the figures.")
    options.add_scenario_option(sweep, default=None)
    sweep.add_argument("--epsilons", default="0:1:0.1",
                       help="noise levels: start:stop:step (stop included) or a list "
                            "0.05,0.4,1")
    sweep.add_argument("--runs", type=options.positive_int, default=100,
                       help="Monte Carlo runs per algorithm and epsilon")
    sweep.add_argument("--out", type=options.folder, required=True, help="results folder")
    sweep.add_argument("--algorithms", type=options.algorithm_list,
                       default=",".join(DEFAULT_ALGORITHMS), help="comma-separated")
    sweep.add_argument("--workers", type=options.non_negative_int, default=None,
                       help=f"local worker processes (default: one per core, here "
                            f"{default_workers()}; 0 runs in this process)")
    sweep.add_argument("--scheduler", default=None,
                       help="Dask scheduler address tcp://HOST:PORT (replaces --workers)")
    sweep.add_argument("--scheduler-timeout", type=options.positive_seconds, default=5.0,
                       help="seconds to wait for the scheduler")
    options.add_seed_option(sweep, "base seed; a run's seed derives from (seed, epsilon, "
                                   "run); one seed a results folder")
    options.add_solver_options(sweep)
    sweep.add_argument("--vary", action="append", default=[], metavar="FIELD=V1,V2,...",
                       help="a study axis over any scenario field (repeatable; the runs are "
                            "the product of the axes): FIELD a dotted path such as "
                            "trigger.threshold, control_horizon, parameters.wheelbase, dt, "
                            "agents[0].goal; values JSON, separated by commas, list values "
                            "by semicolons: --vary 'lqr.R=[1000,10000];[100,1000]' "
                            "(docs/sweeps.md)")
    sweep.add_argument("--thresholds", default=None,
                       help=f"trigger thresholds for a study, e.g. 0,0.02,0.05 (short for "
                            f"--vary trigger.threshold=...); each in its rule's range: "
                            f"{options.threshold_help()}")
    sweep.add_argument("--triggers", type=options.trigger_list, default=None,
                       help="trigger rules for a study, e.g. initial,spliced,current "
                            "(`tlqr-drake triggers`; default: the scenario's; short for "
                            "--vary trigger.rule=...)")
    sweep.add_argument("--trigger-scope", choices=TRIGGER_SCOPES, default=None,
                       help="scope of every trigger of this sweep (default: the scenario's; "
                            "short for --vary trigger.scope=...)")
    sweep.add_argument("--control-horizons", "--horizons", dest="control_horizons",
                       default=None, help="H_c values for a study, e.g. 3,7,35 "
                                          "(--horizons is the old name; short for "
                                          "--vary control_horizon=...)")
    options.add_limit_option(sweep)
    sweep.add_argument("--run-timeout", type=options.positive_seconds, default=None,
                       metavar="SECONDS",
                       help="a run still going after this long is killed with its worker, "
                            "tried once more, then stored failed (local workers; default "
                            "120 s + 2 s per step and agent)")
    sweep.add_argument("--retry-failed", action="store_true",
                       help="rerun runs stored as failed (default: skip them)")
    sweep.add_argument("--start-method", choices=START_METHODS, default=START_METHODS[0],
                       help="multiprocessing start method of the local pool")
    sweep.add_argument("--no-figures", action="store_true", help="skip the figures")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.set_defaults(func=sweep_command, parser=sweep)


def _configure_plot(plot: argparse.ArgumentParser) -> None:
    plot.description = ("Write the summary table and every figure a results folder's "
                        "store supports, into that folder.")
    plot.add_argument("dir", type=Path, help="results folder (holds results.sqlite)")
    options.add_force_option(plot)
    add_by_option(plot)
    plot.set_defaults(func=plot_command)


def _configure_report(report: argparse.ArgumentParser) -> None:
    report.description = ("Write DIR/report.md: the summary table, the scenario's claims "
                          "(--claims, or a shipped scenario's .report.yaml) measured, and "
                          "the figures.")
    report.add_argument("dir", type=Path, help="results folder")
    report.add_argument("--markdown", type=Path, default=None,
                        help="also write the report as a results page here (e.g. "
                             "docs/results/car.md), figures copied beside it and the "
                             "command on its first line")
    report.add_argument("--claims", type=Path, default=None,
                        help="claims file (default: the shipped claims of a shipped "
                             "scenario's name; never a file the store names)")
    report.add_argument("--note", default=None,
                        help="a line for the results page's top, e.g. 'Partial: 10 runs'")
    options.add_force_option(report)
    add_by_option(report)
    report.set_defaults(func=report_command)


def _configure_check_store(checking: argparse.ArgumentParser) -> None:
    checking.description = ("Run SQLite's full integrity check on DIR/results.sqlite and "
                            "decode every stored field; print one line: ok, or what is "
                            "damaged (exit 2).")
    checking.add_argument("dir", type=Path, help="results folder")
    checking.set_defaults(func=check_store_command)


def _configure_export(export_parser: argparse.ArgumentParser) -> None:
    export_parser.description = ("Write one row a run (its grid cell, seed, status and "
                                 "metrics) to a CSV and/or Parquet file.")
    export_parser.add_argument("dir", type=Path, help="results folder")
    export_parser.add_argument("--csv", type=Path, default=None, help="CSV file to write")
    export_parser.add_argument("--parquet", type=Path, default=None,
                               help="Parquet file to write (needs pyarrow)")
    options.add_force_option(export_parser)
    export_parser.set_defaults(func=export_command)


def _configure_migrate(migrate: argparse.ArgumentParser) -> None:
    migrate.description = ("Rewrite DIR/results.sqlite of schema version 4 (runs keyed by "
                           "threshold, H_c, trigger and scope) to version 5 (runs keyed by "
                           "scenario variant), in place; the old file is kept beside it as "
                           "results.sqlite.schema-4.bak. Nothing stored is lost.")
    migrate.add_argument("dir", type=Path, help="results folder (holds results.sqlite)")
    migrate.set_defaults(func=migrate_command)


def add_by_option(parser: argparse.ArgumentParser) -> None:
    """``--by FIELD``: group the summary table and the J/J̄ figures by a varied field."""
    parser.add_argument("--by", metavar="FIELD", default=None,
                        help="a field the sweeps varied (--vary), e.g. parameters.wheelbase: "
                             "the summary gets a row per value and the J/J̄ and replans "
                             "figures a line per algorithm and value (default: the "
                             "scenario's own values)")


def _grid_options(args: argparse.Namespace, limits: SizeLimits) -> None:
    """Parse the list options with the limits known (argparse's one-line error)."""
    parsers = {
        "epsilons": lambda text, option: options.parse_epsilons(text, limits),
        # Any number here: the range is the rule's, checked with the trigger.
        "thresholds": lambda text, option: parse_float_list(
            text, option=option, minimum=-math.inf, max_count=limits.grid_values),
        "control_horizons": lambda text, option: parse_int_list(
            text, option=option, minimum=1, maximum=limits.horizon,
            max_count=limits.grid_values),
    }
    for name, parse in parsers.items():
        text = getattr(args, name)
        if text is None:
            continue
        option = "--" + name.replace("_", "-")
        try:
            setattr(args, name, parse(text, option))
        except ValueError as error:
            message = str(error).removeprefix(f"{option}: ")
            shown = option + ("/--horizons" if name == "control_horizons" else "")
            args.parser.error(f"argument {shown}: {message}")
    axes = []
    for text in args.vary:
        try:
            axes.append(parse_axis(text, max_count=limits.grid_values))
        except ValueError as error:
            args.parser.error(f"argument --vary: {error}")
    for name, field in SHORT_AXES.items():
        values = getattr(args, name)
        if values is None:
            continue
        if field in {axis.path for axis in axes}:
            args.parser.error(f"argument --{name.replace('_', '-')}: {field} is also given "
                              f"with --vary; give it once")
        axes.append(Axis(field, tuple(values) if isinstance(values, list) else (values,)))
    args.axes = axes


#: The options that are short forms of an axis: option dest -> scenario field.
SHORT_AXES = {"thresholds": "trigger.threshold", "control_horizons": "control_horizon",
              "triggers": "trigger.rule", "trigger_scope": "trigger.scope"}


def _axis_options(args: argparse.Namespace) -> str:
    """The options that gave the axes, as an error's prefix ('--vary: ')."""
    given = (["--vary"] if args.vary else []) + [
        "--" + name.replace("_", "-") for name in SHORT_AXES if getattr(args, name) is not None]
    return "/".join(given) + ": " if given else ""


def _fail(command: str, message: str, status: int = EXIT_INPUT) -> CommandError:
    return CommandError(command, message, status)


def _store_path(directory: Path, command: str, quick: bool = True) -> Path:
    """The folder's store, checked: ours, present, and undamaged (SQLite's quick
    check, or the full integrity check)."""
    path = directory / RESULTS_FILE
    try:
        check_store(path)
        if not path.exists():
            raise StoreError(f"{directory}: no {RESULTS_FILE} (run `tlqr-drake sweep` first)")
        check_integrity(path, quick=quick)
    except StoreError as error:
        raise _fail(command, str(error)) from None
    return path


def check_store_command(args: argparse.Namespace) -> int:
    """SQLite's full integrity check, then every field the readers decode; one line."""
    from tlqr_drake.analysis import export
    path = _store_path(args.dir, "check-store", quick=False)
    try:
        with ResultsStore(path, readonly=True) as store:
            manifest = store.latest_manifest()
            runs = store.runs()
            for row in runs:
                store.series(row["id"])
        export.export_frame(path)
    except StoreError as error:
        raise _fail("check-store", str(error)) from None
    print(f"{path}: ok ({len(runs)} run(s); latest sweep of {manifest['scenario_name']!r}; "
          "SQLite integrity_check passed, every field decodes)")
    return 0


def sweep_command(args: argparse.Namespace) -> int:
    """Validate everything, connect the executor, run, then table and figures."""
    try:
        limits = options.limits_of(args)
    except ValueError as error:
        raise _fail("sweep", f"--limit: {error}") from None
    _grid_options(args, limits)
    try:
        scenario = load_scenario(args.scenario, limits=limits)
    except (ValueError, OSError) as error:
        raise _fail("sweep", f"--scenario {args.scenario}: {error}") from None
    try:
        scenario = with_solvers(scenario, args.initial_solver, args.replan_solver)
    except ValueError as error:
        raise _fail("sweep", str(error)) from None
    problem = check_writable_folder(args.out)
    if problem:
        raise _fail("sweep", f"--out {args.out}: {problem}")
    store_path = args.out / RESULTS_FILE
    request = SweepRequest(algorithms=args.algorithms, epsilons=args.epsilons,
                           runs=args.runs, base_seed=args.seed, axes=args.axes,
                           max_runs=limits.runs, limits=limits)
    try:
        total = len(request.grid(scenario).specs)
    except LimitExceeded as error:
        raise _fail("sweep", str(error)) from None
    except ValueError as error:
        raise _fail("sweep", f"{_axis_options(args)}{error}") from None
    workers = 1 if args.scheduler or args.workers == 0 else args.workers or default_workers()
    control_horizons = next((axis.values for axis in request.axes
                             if axis.path == "control_horizon"), [scenario.control_horizon])
    options.check_run_memory("sweep", scenario, request.algorithms, control_horizons, limits,
                             workers)
    try:
        check_store(store_path)
        if store_path.exists():
            check_integrity(store_path)
        check_resumable(scenario, request, store_path)
    except StoreError as error:
        raise _fail("sweep", f"--out: {error}") from None
    command = shlex.join(["tlqr-drake", *sys.argv[1:]])
    try:
        # Pools start their processes on the first submit; the lock comes after
        # the scheduler answered, so an unreachable one leaves no folder behind.
        with make_executor(workers=args.workers, scheduler=args.scheduler,
                           start_method=args.start_method,
                           scheduler_timeout_s=args.scheduler_timeout) as (executor, what), \
                store_lock(store_path):
            return _sweep_locked(args, scenario, request, store_path, total, command,
                                 executor, what)
    except SchedulerUnreachable as error:
        raise _fail("sweep", str(error)) from None
    except StoreBusy as error:
        raise _fail("sweep", str(error), EXIT_BUSY) from None


def _sweep_locked(args, scenario, request, store_path: Path, total: int, command: str,
                  executor, what: str) -> int:
    try:
        print(f"{scenario.name}: {total} runs on {what}", file=sys.stderr)
        outcome = run_sweep(scenario, request, store_path, executor, command=command,
                            executor_description=what, progress=not args.no_progress,
                            retry_failed=args.retry_failed, lock=False,
                            run_timeout_s=args.run_timeout or default_run_timeout_s(
                                scenario.horizon, scenario.num_agents),
                            while_workers_start=load_writers)
    except ExecutorLost as error:
        with ResultsStore(store_path, readonly=True) as store:
            stored = len(store.finished_keys(scenario.hash))
        raise _fail("sweep", f"{error}; {stored} of {total} run(s) are stored in "
                             f"{store_path}: rerun the same command to resume",
                    EXIT_EXECUTOR_LOST) from None
    except KeyboardInterrupt:
        print(f"interrupted: finished runs are in {store_path}; rerun the same command "
              "to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    from tlqr_drake.analysis.nominal_solvers import nominal_solver_line
    from tlqr_drake.analysis.report import SUMMARY_CSV, SUMMARY_MD, solver_failure_warning, \
        write_summary
    from tlqr_drake.analysis.went_wrong import went_wrong_summary
    from tlqr_drake.plotting.figures import write_figures
    started = ("" if outcome.first_result_s is None
               else f" (the first stored after {outcome.first_result_s:.1f} s)")
    print(f"{outcome.completed} run(s) done, {outcome.skipped} already stored, "
          f"{dict(outcome.statuses)}; {outcome.wall_time_s:.1f} s{started}", file=sys.stderr)
    if outcome.retried:
        print(f"note: {outcome.retried} run(s) were lost with their worker and run again",
              file=sys.stderr)
    data = _sweep_data(store_path, None, "sweep")
    print(write_summary(store_path, args.out, data=data))
    record_written([args.out / SUMMARY_CSV, args.out / SUMMARY_MD])
    if not args.no_figures:
        spec = _report_spec(store_path, None, "sweep")
        figures = write_figures(store_path, args.out, settings=spec.figures if spec else None,
                                data=data)
        record_written(figures)
        for path in figures:
            print(f"wrote {path}", file=sys.stderr)
    if outcome.reused_from_other_code:
        print(f"warning: {outcome.reused_from_other_code} stored run(s) of this scenario were "
              f"made by a different version of the code; the figures mix them with this "
              f"version's. Use a fresh --out folder to recompute everything.", file=sys.stderr)
    with ResultsStore(store_path, readonly=True) as store:
        warning = solver_failure_warning(store.runs(scenario.hash))
    if warning:
        print("warning: " + warning.split("** ", 1)[1], file=sys.stderr)
    with ResultsStore(store_path, readonly=True) as store:
        rows = store.runs(scenario.hash)
    nominal = nominal_solver_line(rows)
    if nominal:
        print(nominal, file=sys.stderr)
    went_wrong = went_wrong_summary(rows)
    if went_wrong:
        print(f"warning: {went_wrong}; exit status {EXIT_RUNS_WENT_WRONG}", file=sys.stderr)
        return EXIT_RUNS_WENT_WRONG
    return 0


def plot_command(args: argparse.Namespace) -> int:
    """Write the summary table and every figure the store supports."""
    from tlqr_drake.analysis.report import SUMMARY_CSV, SUMMARY_MD, write_summary
    from tlqr_drake.plotting.figures import write_figures
    store_path = _store_path(args.dir, "plot")
    check_folder_targets("plot", "DIR", args.dir, _folder_outputs(), force=args.force)
    spec = _report_spec(store_path, None, "plot")
    data = _sweep_data(store_path, args.by, "plot")
    write_summary(store_path, args.dir, args.by, data)
    figures = write_figures(store_path, args.dir, settings=spec.figures if spec else None,
                            by=args.by, data=data)
    record_written([args.dir / SUMMARY_CSV, args.dir / SUMMARY_MD, *figures])
    for path in figures:
        print(path)
    return 0


def _sweep_data(store_path: Path, by: str | None, command: str):
    """The store's SweepData, read once for every table, figure and page a command
    writes; one error naming --by unless it is a field the stored sweeps varied."""
    from tlqr_drake.analysis.report import sweep_data
    try:
        return sweep_data(store_path, by)
    except ValueError as error:
        if by is None:
            raise
        raise _fail(command, str(error)) from None


def _report_spec(store_path: Path, explicit: Path | None, command: str) -> ReportSpec | None:
    from tlqr_drake.analysis.claims import ClaimsError, find_report_spec
    with ResultsStore(store_path, readonly=True) as store:
        manifest = store.latest_manifest()
    try:
        return find_report_spec(manifest, explicit)
    except ClaimsError as error:
        raise _fail(command, f"--claims: {error}" if explicit else str(error)) from None


def report_command(args: argparse.Namespace) -> int:
    """Write DIR/report.md (table, claims, figures, manifest) and print its path."""
    from tlqr_drake.analysis.report import (
        FIGURE_NAMES, REPORT_MD, SUMMARY_CSV, SUMMARY_MD, page_figures_folder, write_report,
        write_results_page)
    from tlqr_drake.plotting.figures import write_figures
    store_path = _store_path(args.dir, "report")
    check_folder_targets("report", "DIR", args.dir, (REPORT_MD, *_folder_outputs()),
                         force=args.force)
    if args.markdown is not None:
        check_target("report", "--markdown", args.markdown, (".md",), force=args.force)
        check_folder_targets("report", "--markdown", page_figures_folder(args.markdown),
                             FIGURE_NAMES, force=args.force)
    spec = _report_spec(store_path, args.claims, "report")
    data = _sweep_data(store_path, args.by, "report")
    figures = write_figures(store_path, args.dir, settings=spec.figures if spec else None,
                            by=args.by, data=data)
    report = write_report(store_path, args.dir, figures, spec, by=args.by, data=data)
    record_written([args.dir / SUMMARY_CSV, args.dir / SUMMARY_MD, report, *figures])
    print(report)
    if args.markdown is not None:
        words = ["tlqr-drake", "report", str(args.dir), "--markdown", str(args.markdown)]
        words += ["--claims", str(args.claims)] if args.claims is not None else []
        words += ["--note", args.note] if args.note is not None else []
        words += ["--by", args.by] if args.by is not None else []
        command = shlex.join(words)
        page = write_results_page(store_path, args.markdown, figures, spec, command, args.note,
                                  args.by, data)
        record_written([page, *(page_figures_folder(page) / f.name for f in figures)])
        print(page)
    return 0


def export_command(args: argparse.Namespace) -> int:
    """Write one row a run to --csv and/or --parquet (never over the store)."""
    from tlqr_drake.analysis import export
    if args.csv is None and args.parquet is None:
        raise _fail("export", "give --csv FILE and/or --parquet FILE")
    if args.parquet is not None and not export.parquet_available():
        raise _fail("export", "--parquet needs pyarrow: pip install 'tlqr-drake[parquet]'")
    store_path = _store_path(args.dir, "export")
    targets = [(option, path, kind) for option, path, kind in
               (("--csv", args.csv, "csv"), ("--parquet", args.parquet, "parquet"))
               if path is not None]
    for option, path, kind in targets:
        check_target("export", option, path, EXPORT_SUFFIXES[kind], force=args.force)
    frame = export.export_frame(store_path)
    for option, path, kind in targets:
        export.write_table(path, kind, frame)
        record_written([path])
    print(f"{len(frame)} run(s) exported", file=sys.stderr)
    return 0


def migrate_command(args: argparse.Namespace) -> int:
    """Migrate DIR's store in place (holding its lock) and print the backup's path."""
    path = args.dir / RESULTS_FILE
    if not path.is_file():
        raise _fail("migrate", f"{args.dir}: no {RESULTS_FILE}")
    problem = check_writable_folder(args.dir)
    if problem:
        raise _fail("migrate", f"{args.dir}: {problem}")
    try:
        with store_lock(path):
            backup = migrate_store(path)
    except StoreBusy as error:
        raise _fail("migrate", str(error), EXIT_BUSY) from None
    except StoreError as error:
        raise _fail("migrate", str(error)) from None
    print(f"migrated {path} to schema version {SCHEMA_VERSION}; the old file is {backup}",
          file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``tlqr-drake`` (tests call these commands through here)."""
    from tlqr_drake.cli.main import main as tlqr_drake_main
    return tlqr_drake_main(argv)


if __name__ == "__main__":
    sys.exit(main())
