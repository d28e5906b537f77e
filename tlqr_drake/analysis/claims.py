"""A scenario's claims as data, checked on a stored sweep.

What a paper says about a scenario ("T-LQR within 1% of MPC at low noise")
is a file beside the scenario, ``<scenario>.report.yaml``, not code: each
claim names a cell (algorithm and epsilon), a metric, optionally a second
algorithm it is compared with run by run (common noise), and a test on the
95% interval. ``tlqr-drake report`` evaluates whatever the file declares;
nothing here knows an algorithm's name. The same file holds the noise levels
the figures show, so that no noise level is written into the code either.
"""


import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Mapping

import pandas as pd
from pydrake.common.yaml import yaml_load_typed

from tlqr_drake.analysis.aggregate import Estimate, by_run, estimate, paired_difference
from tlqr_drake.analysis.cells import nearest_value, value_mask
from tlqr_drake.analysis.markdown import to_markdown
from tlqr_drake.core.algorithms import ALGORITHMS, get_algorithm
from tlqr_drake.core.scenario import list_scenarios
from tlqr_drake.montecarlo.store import METRIC_COLUMNS

#: Suffix of the file beside a scenario that declares its claims and figure settings.
REPORT_SUFFIX = ".report.yaml"

METRIC_LABELS = {"cost_ratio": "J/J̄", "replans": "replans", "planning_time_s": "planning s",
                 "min_interagent_distance": "min distance m", "close_steps": "close steps",
                 "communication_rounds": "communication rounds"}


class ClaimsError(ValueError):
    """A claims file names an unknown algorithm, metric or test, or is malformed."""


@dataclass
class ClaimSpec:
    """One claim: a test on one cell's metric, alone or paired with another algorithm.

    Attributes:
        claim: our reading of the finding, as a test.
        quote: the paper's words (section or caption) the claim reads.
        note: what explains the finding where it is not reproduced.
        epsilon: the noise level it is about (matched within the file's tolerance).
        algorithm: the registry name of the algorithm it is about.
        metric: a store metric column (cost_ratio, replans, planning_time_s, ...).
        versus: another algorithm, compared run by run; empty for a one-cell claim.
        relative: divide the paired difference by ``versus``'s mean (shown in %).
        test: ``within`` (CI inside ±bound), ``below`` (CI upper end < bound),
            ``mean_below`` (mean < bound) or ``ratio_below`` (mean / versus's mean < bound).
        bound: the test's number.
        per_step: the bound is a fraction of the horizon T (0.5: half the steps).
    """

    claim: str = ""
    #: The paper's own words for the finding (quoted on the pages).
    quote: str = ""
    #: What explains a verdict of "not reproduced", where it is known.
    note: str = ""
    epsilon: float = 0.0
    algorithm: str = ""
    metric: str = "cost_ratio"
    versus: str = ""
    relative: bool = False
    test: str = ""
    bound: float = 0.0
    per_step: bool = False


@dataclass
class FigureSpec:
    """The noise levels the figures show (nearest stored); NaN / empty: chosen from the data."""

    timing_epsilon: float = math.nan
    study_epsilons: list[float] = field(default_factory=list)
    detail_max_epsilon: float = math.nan


@dataclass
class ReportSpec:
    """The file's top level.

    Attributes:
        epsilon_tolerance: how far the stored epsilon may be from a claim's.
        claims: the claims, in the order the report lists them.
        figures: the figures' noise levels.
    """

    epsilon_tolerance: float = 0.0
    claims: list[ClaimSpec] = field(default_factory=list)
    figures: FigureSpec = field(default_factory=FigureSpec)


@dataclass(frozen=True)
class ClaimResult:
    """A claim measured: the stored epsilon used, what was measured, the verdict."""

    spec: ClaimSpec
    epsilon: float | None
    measured: str
    criterion: str
    holds: bool | None          # None: the sweep lacks the cells
    #: Whether the measurement contradicts the claim outright (the interval lies
    #: wholly on the wrong side); a claim that neither holds nor is refuted is
    #: inconclusive.
    refuted: bool = False

    @property
    def verdict(self) -> str:
        """``reproduced``, ``not reproduced``, ``inconclusive`` or ``not measured``."""
        if self.holds is None:
            return "not measured"
        if self.holds:
            return "reproduced"
        return "not reproduced" if self.refuted else "inconclusive"

    @property
    def why(self) -> str:
        """The verdict's reason, with the claim's note where it is not reproduced."""
        return {
            "not measured": "the sweep lacks these cells",
            "reproduced": "the measurement meets the criterion",
            "inconclusive": "the 95% interval straddles the bound: more runs would decide",
            "not reproduced": "the 95% interval lies wholly outside the criterion"
                              + (f"; {self.spec.note}" if self.spec.note else ""),
        }[self.verdict]


@dataclass(frozen=True)
class Test:
    """How a test reads an estimate: the verdict, its refutation and the wording."""

    needs_versus: bool
    holds: Callable[[Estimate, float, float], bool]   # (estimate, bound, ratio) -> verdict
    wording: Callable[[ClaimSpec, float], str]
    #: (estimate, bound, ratio) -> the claim is contradicted outright
    refutes: Callable[[Estimate, float, float], bool]


TESTS: dict[str, Test] = {
    "within": Test(True, lambda e, b, r: abs(e.ci_low) <= b and abs(e.ci_high) <= b,
                   lambda c, b: f"CI inside ±{_scaled(c, b)}",
                   lambda e, b, r: e.ci_low > b or e.ci_high < -b),
    "below": Test(False, lambda e, b, r: e.ci_high < b,
                  lambda c, b: f"CI below {_scaled(c, b)}" + _per_step(c),
                  lambda e, b, r: e.ci_low >= b),
    "mean_below": Test(False, lambda e, b, r: e.mean < b,
                       lambda c, b: f"mean < {_scaled(c, b)}" + _per_step(c),
                       lambda e, b, r: e.mean >= b),
    "ratio_below": Test(True, lambda e, b, r: r < b, lambda c, b: f"ratio < {b:g}",
                        lambda e, b, r: r >= b),
}


def _scaled(claim: ClaimSpec, bound: float) -> str:
    return f"{100 * bound:g}%" if claim.relative else f"{bound:g}"


def _per_step(claim: ClaimSpec) -> str:
    return f" ({claim.bound:g} T)" if claim.per_step else ""


def load_report_spec(path: Path | str) -> ReportSpec:
    """Read and check a ``.report.yaml`` file; ClaimsError naming the bad field."""
    path = Path(path)
    try:
        spec = yaml_load_typed(schema=ReportSpec, data=path.read_text())
    except (RuntimeError, ValueError, TypeError, OSError) as error:
        raise ClaimsError(f"{path}: {error}") from None
    for k, claim in enumerate(spec.claims):
        where = f"{path.name}: claims[{k}]"
        for role in ("algorithm", "versus"):
            name = getattr(claim, role)
            if name or role == "algorithm":
                try:
                    get_algorithm(name)
                except ValueError as error:
                    raise ClaimsError(f"{where}.{role}: {error}") from None
        if claim.metric not in METRIC_COLUMNS:
            raise ClaimsError(f"{where}.metric: {claim.metric!r} not in {list(METRIC_COLUMNS)}")
        if claim.test not in TESTS:
            raise ClaimsError(f"{where}.test: {claim.test!r} not in {list(TESTS)}")
        if TESTS[claim.test].needs_versus and not claim.versus:
            raise ClaimsError(f"{where}.versus: test {claim.test!r} compares two algorithms")
        if claim.relative and not claim.versus:
            raise ClaimsError(f"{where}.relative: needs versus (relative to what?)")
    if not spec.epsilon_tolerance >= 0:
        raise ClaimsError(f"{path.name}: epsilon_tolerance: must be >= 0")
    return spec


def shipped_report_spec(scenario_name: str) -> Path | None:
    """The ``.report.yaml`` shipped beside a shipped scenario, if there is one.

    Only names of shipped scenarios are looked up, so a name read from a
    store cannot point at another file.
    """
    if scenario_name not in list_scenarios():
        return None
    candidate = resources.files("tlqr_drake.scenarios").joinpath(scenario_name + REPORT_SUFFIX)
    return Path(str(candidate)) if candidate.is_file() else None


def find_report_spec(manifest: Mapping[str, Any],
                     explicit: Path | str | None = None) -> ReportSpec | None:
    """The claims for a stored sweep: ``explicit`` (``--claims``), else the shipped ones.

    Never a file a store field names: a store is data someone may have
    sent, so the claims of a scenario of one's own come from ``--claims``;
    without it, a sweep of a shipped scenario's name gets its shipped
    claims. None when there is none.
    """
    if explicit is not None:
        return load_report_spec(explicit)
    shipped = shipped_report_spec(str(manifest["scenario_name"]))
    return load_report_spec(shipped) if shipped is not None else None


def evaluate(spec: ReportSpec, runs: pd.DataFrame, steps: int,
             num_agents: int = 1) -> list[ClaimResult]:
    """Every claim of ``spec`` measured on ``runs`` (the default cell's 'ok' runs).

    Args:
        spec: the claims.
        runs: run rows with algorithm, epsilon, run, control_horizon and the metrics.
        steps: T, for bounds given per step.
        num_agents: M, for the algorithms' display names.
    """
    return [_evaluate(claim, runs, steps, spec.epsilon_tolerance, num_agents)
            for claim in spec.claims]


def _evaluate(claim: ClaimSpec, runs: pd.DataFrame, steps: int, tolerance: float,
              num_agents: int) -> ClaimResult:
    test = TESTS[claim.test]
    bound = claim.bound * steps if claim.per_step else claim.bound
    criterion = test.wording(claim, bound)
    epsilon = nearest_value(runs["epsilon"], claim.epsilon, tolerance) if len(runs) else None
    ours = _cell(runs, claim.algorithm, epsilon, claim.metric)
    theirs = _cell(runs, claim.versus, epsilon, claim.metric) if claim.versus else None
    if ours is None or (claim.versus and theirs is None):
        return ClaimResult(claim, epsilon, "not in this sweep", criterion, None)
    name = _label(claim.algorithm, runs, num_agents)
    metric = METRIC_LABELS.get(claim.metric, claim.metric)
    if not claim.versus:
        result = estimate(ours)
        measured = (f"{name} {metric}: {result.mean:.4g} "
                    f"[{result.ci_low:.4g}, {result.ci_high:.4g}] (max {ours.max():.4g})")
        return ClaimResult(claim, epsilon, measured, criterion,
                           bool(test.holds(result, bound, math.nan)),
                           bool(test.refutes(result, bound, math.nan)))
    other = _label(claim.versus, runs, num_agents)
    reference = float(theirs.mean())
    ratio = float(ours.mean()) / reference if reference else math.nan
    difference = paired_difference(ours, theirs)
    if claim.relative:
        difference = _scale(difference, 1 / reference)
        measured = f"({name} − {other}) / {other}: {_signed(difference, 100, '%')}"
    elif claim.test == "ratio_below":
        measured = (f"{metric} {name} {ours.mean():.3g}, {other} {reference:.3g} "
                    f"(ratio {ratio:.2f}); paired diff {_signed(difference)}")
    else:
        measured = f"{metric} {name} − {other}: {_signed(difference)}"
    return ClaimResult(claim, epsilon, measured, criterion,
                       bool(test.holds(difference, bound, ratio)),
                       bool(test.refutes(difference, bound, ratio)))


def _cell(runs: pd.DataFrame, algorithm: str, epsilon: float | None,
          metric: str) -> pd.Series | None:
    if epsilon is None:
        return None
    cell = runs[(runs["algorithm"] == algorithm) & value_mask(runs["epsilon"], epsilon)]
    values = by_run(cell, metric)
    return values if len(values) else None


def _label(algorithm: str, runs: pd.DataFrame, num_agents: int) -> str:
    """The display name, with the stored H_c for algorithms that plan H_c steps."""
    entry = ALGORITHMS[algorithm]
    label = entry.display_name(num_agents)
    if entry.short_horizon:
        horizons = sorted(set(runs.loc[runs["algorithm"] == algorithm, "control_horizon"]))
        if len(horizons) == 1:
            label += f" (H_c = {int(horizons[0])})"
    return label


def _scale(e: Estimate, factor: float) -> Estimate:
    return Estimate(e.n, e.mean * factor, e.std * abs(factor),
                    min(e.ci_low * factor, e.ci_high * factor),
                    max(e.ci_low * factor, e.ci_high * factor))


def _signed(e: Estimate, scale: float = 1.0, unit: str = "") -> str:
    return (f"{scale * e.mean:+.4g}{unit} [{scale * e.ci_low:+.4g}, "
            f"{scale * e.ci_high:+.4g}]{unit}")


def claims_markdown(results: list[ClaimResult]) -> str:
    """The findings table: the paper's words, our reading, stored ε, measured mean
    [95% CI], criterion, verdict (reproduced / not reproduced / inconclusive) and why."""
    rows = [[f"“{r.spec.quote}”" if r.spec.quote else "—", r.spec.claim,
             "—" if r.epsilon is None else f"{r.epsilon:g}", r.measured, r.criterion,
             r.verdict, r.why] for r in results]
    frame = pd.DataFrame(rows, columns=["the paper", "claim", "ε", "measured (mean [95% CI])",
                                        "criterion", "verdict", "why"])
    return to_markdown(frame) if rows else ""
