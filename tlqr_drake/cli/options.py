"""The command line's vocabulary: the argparse types and option groups every command shares.

One definition for each kind of value (a non-negative number, a seed, a list
of registry names, noise levels, a size limit, the trigger, a figure file),
so every command takes the same spellings and refuses a bad value with the
same one line, ``tlqr-drake COMMAND: error: argument --OPTION: ...``, exit
status 2 (``cli/errors.py``). Help shows each option's default.

Nothing here imports Drake at load time: ``tlqr-drake --help`` loads this
module and the registries' names only.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tlqr_drake.cli.errors import EXIT_INPUT, CommandError
from tlqr_drake.cli.output_paths import check_target, is_store_file
from tlqr_drake.core.algorithms import get_algorithm
from tlqr_drake.core.seeds import MAX_SEED, check_seed
from tlqr_drake.core.size_limits import LimitExceeded, SizeLimits, check_memory
from tlqr_drake.core.triggers import TRIGGER_SCOPES, TRIGGERS, get_trigger_rule
from tlqr_drake.montecarlo.grid import parse_float_list

#: What a figure file may end in (matplotlib writes these without extra packages).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
#: What a Meshcat page may end in.
HTML_SUFFIXES = (".html", ".htm")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except None and False: their help says what they mean."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False or action.default == []:
            return action.help
        return super()._get_help_string(action)


class DescribedHelpFormatter(HelpFormatter, argparse.RawDescriptionHelpFormatter):
    """``HelpFormatter`` that keeps a multi-paragraph description's line breaks."""


class Parser(argparse.ArgumentParser):
    """argparse with the package's help (defaults shown) and one-line errors, status 2."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:
        self.exit(EXIT_INPUT, f"{self.prog}: error: {' '.join(message.split())}\n")


def value_type(parse: Callable[[str], Any], name: str,
               prefix: str = "") -> Callable[[str], Any]:
    """An argparse type from ``parse``: its ValueError becomes argparse's one line
    (less ``prefix``, where the message already names the option argparse names)."""
    def convert(text: str) -> Any:
        try:
            return parse(text)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error).removeprefix(prefix)) from None
    convert.__name__ = name
    return convert


# ----------------------------------------------------------------------------
# Values.


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"{text!r} is not a number") from None


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{text!r} is not an integer") from None


def _non_negative_float(text: str) -> float:
    value = _number(text)
    if not 0 <= value < math.inf:
        raise ValueError(f"must be a finite number >= 0 (got {text})")
    return value


def _positive_seconds(text: str) -> float:
    value = _number(text)
    if not 0 < value < math.inf:
        raise ValueError(f"must be > 0 seconds and finite (got {text})")
    return value


def _int_at_least(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        value = _integer(text)
        if value < minimum:
            raise ValueError(f"must be >= {minimum} (got {value})")
        return value
    return parse


def _seed(text: str) -> int:
    return check_seed(_integer(text), "")  # argparse names the option


def _names(lookup: Callable[[str], Any], what: str) -> Callable[[str], list[str]]:
    """``a,b,c`` as registry names, each checked by ``lookup``, none repeated."""
    def parse(text: str) -> list[str]:
        names = [name.strip() for name in text.split(",")]
        if names == [""]:
            raise ValueError(f"give one or more {what} names, comma-separated")
        for name in names:
            lookup(name)
        if len(set(names)) != len(names):
            raise ValueError(f"repeated {what} in {text!r}")
        return names
    return parse


def _folder(text: str) -> Path:
    """A folder name; '' is refused (it would mean the current folder)."""
    if not text.strip():
        raise ValueError("an empty folder name (it would mean the current folder); "
                         "give a folder")
    return Path(text)


def _limit(text: str) -> str:
    SizeLimits().raised(text)
    return text


def parse_epsilons(text: str, limits: SizeLimits = SizeLimits()) -> list[float]:
    """Noise levels: ``start:stop:step`` (stop included) or ``a,b,c``, each >= 0."""
    return parse_float_list(text, option="--epsilons", minimum=0.0,
                            max_count=limits.grid_values)


non_negative_float = value_type(_non_negative_float, "non_negative_float")
#: A threshold: any number here; its range is the rule's (checked with the trigger).
threshold = value_type(_number, "threshold")
positive_seconds = value_type(_positive_seconds, "positive_seconds")
positive_int = value_type(_int_at_least(1), "positive_int")
non_negative_int = value_type(_int_at_least(0), "non_negative_int")
seed = value_type(_seed, "seed")
algorithm = value_type(lambda text: get_algorithm(text).name, "algorithm")
algorithm_list = value_type(_names(get_algorithm, "algorithm"), "algorithm_list")
trigger_rule = value_type(lambda text: get_trigger_rule(text).name, "trigger_rule")
trigger_list = value_type(_names(get_trigger_rule, "trigger"), "trigger_list")
epsilon_list = value_type(parse_epsilons, "epsilon_list", prefix="--epsilons: ")
limit = value_type(_limit, "limit")
folder = value_type(_folder, "folder")


# ----------------------------------------------------------------------------
# Option groups.


def add_scenario_option(parser: argparse.ArgumentParser, default: str | None = "car") -> None:
    """``--scenario``: a shipped name or a YAML path (required when ``default`` is None)."""
    parser.add_argument("--scenario", default=default, required=default is None,
                        help="shipped scenario name (`tlqr-drake scenarios`) or YAML path")


def add_seed_option(parser: argparse.ArgumentParser, help: str,
                    default: int | None = 0) -> None:
    """``--seed`` in [0, MAX_SEED], the one bound of every seed."""
    parser.add_argument("--seed", type=seed, default=default,
                        help=f"{help}; an integer in [0, {MAX_SEED}]")


def add_solver_options(parser: argparse.ArgumentParser) -> None:
    """``--initial-solver`` and ``--replan-solver``, overriding the scenario's ``solvers:``."""
    from tlqr_drake.core.solver_labels import parse_solver_choice

    def choice(option: str):
        def parse(text: str) -> str:
            parse_solver_choice(text, option)
            return text
        return value_type(parse, option.lstrip("-"), prefix=f"{option}: ")

    parser.add_argument("--initial-solver", default=None, type=choice("--initial-solver"),
                        help="solver of the first nominal plan: snopt|ipopt|sqp "
                             "(default: the scenario's)")
    parser.add_argument("--replan-solver", default=None, type=choice("--replan-solver"),
                        help="solver of every replan: snopt|ipopt (nonlinear), sqp "
                             "(SQP iterated to convergence, warm started), sqp:N (at most "
                             "N iterations, an approximate MPC) or rti (one QP from the "
                             "shifted plan); default: the scenario's (converged sqp)")


def add_limit_option(parser: argparse.ArgumentParser) -> None:
    """``--limit NAME=N`` (repeatable): raise one of the SizeLimits."""
    defaults = ", ".join(f"{name.replace('_', '-')}={value}"
                         for name, value in vars(SizeLimits()).items())
    parser.add_argument("--limit", action="append", default=[], metavar="NAME=N", type=limit,
                        help=f"raise a size limit, e.g. --limit runs=5000000; names: {defaults}")


def limits_of(args: argparse.Namespace) -> SizeLimits:
    """The size limits with every ``--limit`` applied."""
    limits = SizeLimits()
    for assignment in args.limit:
        limits = limits.raised(assignment)
    return limits


def threshold_help() -> str:
    """What ``--threshold`` means for each rule, from the registry (% escaped for argparse)."""
    rules: dict[str, list[str]] = {}
    for name, rule in TRIGGERS.items():
        rules.setdefault(rule.threshold.help, []).append(name)
    return "; ".join(f"{', '.join(names)}: {meaning}"
                     for meaning, names in rules.items()).replace("%", "%%")


def add_trigger_options(parser: argparse.ArgumentParser) -> None:
    """``--trigger``, ``--threshold`` and ``--trigger-scope`` of one run (None: the scenario's)."""
    parser.add_argument("--trigger", type=trigger_rule, default=None, metavar="NAME",
                        help=f"trigger rule, one of {', '.join(TRIGGERS)} "
                             f"(`tlqr-drake triggers`); default: the scenario's")
    parser.add_argument("--threshold", type=threshold, default=None,
                        help=f"the rule's threshold (default: the scenario's): "
                             f"{threshold_help()}")
    parser.add_argument("--trigger-scope", default=None, choices=TRIGGER_SCOPES,
                        help="team: one test on the team (M reports a step); agent: each "
                             "agent tests its own share, the team replans when any fires "
                             "(default: the scenario's)")


def add_plot_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--plot``: a figure file, or an existing folder to write it in (``figure_path``)."""
    parser.add_argument("--plot", default=None,
                        help=f"{what}: a {'/'.join(FIGURE_SUFFIXES)} file, or an existing "
                             f"folder to write it in")


def add_force_option(parser: argparse.ArgumentParser) -> None:
    """``--force``: overwrite a file tlqr-drake did not write (``output_paths``)."""
    parser.add_argument("--force", action="store_true",
                        help="overwrite an existing file that tlqr-drake did not write "
                             "(never a store)")


def figure_path(command: str, plot: str | None, default_name: str,
                default_folder: Path | None = None, force: bool = False) -> Path | None:
    """Where ``--plot`` writes: the file named, or ``default_name`` inside a folder named.

    Without ``--plot``: ``default_folder / default_name`` (the folder made when
    written), or None (no figure) when there is no default folder.

    Raises:
        CommandError: a path that is neither an existing folder nor a file
            with a figure suffix in an existing, writable folder, or one the
            overwrite rule refuses (``output_paths``).
    """
    if plot is None:
        if default_folder is None:
            return None
        path = default_folder / default_name
    else:
        path = Path(plot)
        if plot and path.is_dir():
            path = path / default_name
        elif plot and path.suffix.lower() not in FIGURE_SUFFIXES and not is_store_file(path):
            raise CommandError(command, f"--plot {plot}: neither an existing folder nor a "
                                        f"file ending in {', '.join(FIGURE_SUFFIXES)}")
    return check_target(command, "--plot", path, FIGURE_SUFFIXES, force=force,
                        folder_must_exist=plot is not None)


def check_run_memory(command: str, scenario, algorithms, control_horizons,
                     limits: SizeLimits, workers: int = 1) -> None:
    """CommandError (status 2) when the runs' estimated memory is above ``limits``."""
    model = scenario.model
    try:
        check_memory(limits, algorithms, scenario.horizon, control_horizons,
                     model.num_states, model.num_inputs, scenario.num_agents, workers)
    except LimitExceeded as error:
        raise CommandError(command, f"--scenario {scenario.name}: {error}", EXIT_INPUT) from None
