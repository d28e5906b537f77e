"""Statistics of a sweep: per (algorithm, epsilon) means, spreads, 95% CIs.

Costs are skewed and heavy-tailed (a few runs of a tracking law that loses
the plan cost many times the rest), so intervals come from a studentized
bootstrap of the mean (bootstrap-t: resample the runs, studentize each
resampled mean by its own standard error), which holds its coverage on
skewed samples better than Student's t and the percentile bootstrap
(lognormal, 2000 repetitions: sigma 0.5, 100 runs 95.05%, t 94.6%, percentile
94.2%; sigma 1, 200 runs 93.6%, 93.0%, 92.8%; bench/interval_coverage.py).
The resampling is seeded, so a table is the same at every call; below
10 runs a cell gets Student's t interval. A quantity
that is never negative (a cost ratio, a count, a time) gets no interval below
zero. Medians and the 5% / 95% quantiles are reported beside the means.
Comparisons with MPC are paired by run index: run k of every algorithm saw
the same noise, so the per-run difference removes the noise's own variance
and its interval is far tighter than the difference of two independent means.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd
from scipy.special import stdtrit

from tlqr_drake.analysis.cells import value_keys
from tlqr_drake.analysis.markdown import to_markdown
from tlqr_drake.core.algorithms import ALGORITHMS, REFERENCE_ALGORITHM
from tlqr_drake.montecarlo.grid import KEY_SCALE

#: Metrics summarized per cell (store column names).
SUMMARY_METRICS = ("cost_ratio", "replans", "planning_time_s")
#: Team metrics, summarized too where the runs have them (M > 1).
TEAM_METRICS = ("min_interagent_distance", "close_steps", "communication_rounds", "messages")
#: Metrics compared with the reference algorithm run by run.
PAIRED_METRICS = ("cost_ratio", "planning_time_s")


#: Resamples of the bootstrap, and its fixed seed (the same table at every call).
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
#: Fewer runs than this get Student's t interval instead (see ``mean_interval``).
MIN_BOOTSTRAP_RUNS = 10
#: The spread reported beside a mean: these quantiles of the runs.
SPREAD_QUANTILES = (0.05, 0.95)


@dataclass(frozen=True)
class Estimate:
    """Sample mean with its spread and a bootstrap confidence interval of the mean.

    With n < 2 the spread and interval are NaN (undefined), not zero.

    Attributes:
        median, quantile_low, quantile_high: the runs' median and their 5% and
            95% quantiles (heavy tails: the mean alone hides them).
    """

    n: int
    mean: float
    std: float
    ci_low: float
    ci_high: float
    median: float = math.nan
    quantile_low: float = math.nan
    quantile_high: float = math.nan

    @property
    def half_width(self) -> float:
        return (self.ci_high - self.ci_low) / 2


def estimate(values: Iterable[float], confidence: float = 0.95) -> Estimate:
    """Mean, sample std (ddof=1), quantiles and the bootstrap interval of the mean.

    The sample is sorted first (as ``mean_interval`` does): a pool stores runs
    as they finish, and the mean's last bit and the interval would otherwise
    depend on how the workers were scheduled.

    Args:
        values: the sample (NaNs are not expected; filter them first).
        confidence: coverage of the interval, e.g. 0.95.
    """
    sample = np.sort(np.asarray(list(values), dtype=float))
    n = sample.size
    if n == 0:
        return Estimate(0, math.nan, math.nan, math.nan, math.nan)
    mean = float(sample.mean())
    if n == 1:
        return Estimate(1, mean, math.nan, math.nan, math.nan, mean, mean, mean)
    low, high = mean_interval(sample, confidence)
    q_low, median, q_high = np.quantile(sample, [SPREAD_QUANTILES[0], 0.5, SPREAD_QUANTILES[1]])
    return Estimate(n, mean, float(sample.std(ddof=1)), low, high,
                    float(median), float(q_low), float(q_high))


def mean_interval(sample: np.ndarray, confidence: float = 0.95,
                  resamples: int = BOOTSTRAP_RESAMPLES,
                  seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """The studentized bootstrap interval of the mean of ``sample`` (n >= 2).

    Below MIN_BOOTSTRAP_RUNS runs a resample sees only a handful of values
    and under-covers badly: there Student's t interval is used.

    Each resample's mean is studentized by its own standard error; the
    interval is mean - t*_{hi} se, mean - t*_{lo} se. Where that is not
    finite (resamples with no spread, as in tiny or constant samples) the
    percentile interval of the resampled means is used. A sample with no
    negative value gets no interval below 0.
    """
    # Sorted: the resamples pick by position, so the interval is one of the sample's
    # values, not of the order they came in (a pool stores runs as they finish).
    sample = np.sort(np.asarray(sample, dtype=float))
    n = sample.size
    mean = float(sample.mean())
    se = float(sample.std(ddof=1)) / math.sqrt(n)
    if se == 0.0:
        return mean, mean
    if n < MIN_BOOTSTRAP_RUNS:
        # Student's t quantile: the function scipy.stats.t.ppf evaluates, without
        # importing scipy.stats (a third of a second) into every report.
        half = float(stdtrit(n - 1, 0.5 + confidence / 2)) * se
        return _floored(sample, mean - half), mean + half
    rng = np.random.default_rng(seed)
    index = rng.integers(0, n, (resamples, n), dtype=np.int32)
    centred = sample - mean  # sums of centred values: no cancellation near J/Jbar = 1
    shift = centred[index].sum(axis=1) / n
    spread = (centred * centred)[index].sum(axis=1) - n * shift * shift
    errors = np.sqrt(np.maximum(spread, 0.0) / (n - 1)) / math.sqrt(n)
    # A resample of one repeated value has no spread: exactly 0, not the rounding the
    # sums above leave (a zero-inflated count, e.g. 98 runs without a replan, drew
    # resamples of zeros whose 1e-10 "errors" made t huge and the interval 3e7 wide).
    drawn = sample[index]
    errors[(drawn == drawn[:, :1]).all(axis=1)] = 0.0
    tail = (1 - confidence) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(shift == 0.0, 0.0, shift / errors)
        t_low, t_high = np.quantile(t, [tail, 1 - tail])
    low, high = mean - t_high * se, mean - t_low * se
    if not (math.isfinite(low) and math.isfinite(high)):
        # The resamples' own means (a resample of zeros has mean 0, not its rounding).
        low, high = np.quantile(drawn.mean(axis=1), [tail, 1 - tail])
    return _floored(sample, float(low)), float(high)


def _floored(sample: np.ndarray, low: float) -> float:
    """A never-negative quantity's interval starts at 0 at the lowest."""
    return max(low, 0.0) if sample.min() >= 0 else low


def paired_difference(
    values: Mapping[int, float] | pd.Series, reference: Mapping[int, float] | pd.Series,
    confidence: float = 0.95,
) -> Estimate:
    """Estimate of mean(values[k] - reference[k]) over the run indices in both.

    Args:
        values: run index -> metric, for the algorithm of interest.
        reference: run index -> metric, for the reference (MPC), same noise.
        confidence: coverage of the interval.
    """
    return estimate(paired(values, reference), confidence)


def paired(values: Mapping[int, float] | pd.Series,
           reference: Mapping[int, float] | pd.Series) -> pd.Series:
    """values[k] - reference[k] for every run index k in both, indexed by k."""
    ours = pd.Series(values, dtype="float64")
    theirs = pd.Series(reference, dtype="float64")
    common = ours.index.intersection(theirs.index).sort_values()
    return ours.loc[common] - theirs.loc[common]


@dataclass(frozen=True)
class CellSummary:
    """One (algorithm, epsilon, threshold, control_horizon) cell of the sweep."""

    algorithm: str
    epsilon: float
    threshold: float
    control_horizon: int
    n_ok: int
    n_failed: int
    n_diverged: int
    metrics: Mapping[str, Estimate]
    versus_reference: Mapping[str, Estimate]
    #: runs (of any status) in which at least one re-solve failed
    n_solver_failures: int = 0
    #: the grouping field's value, {path: value} (``summarize(by=...)``), else empty
    setting: Mapping[str, Any] = field(default_factory=dict)
    #: replans rejected by the guard, and fallback solves, over the cell's runs
    rejected_replans: int = 0
    replan_fallbacks: int = 0

    def flat(self) -> dict[str, Any]:
        """One row for CSV: estimates spread into ``<metric>_<field>`` columns."""
        row: dict[str, Any] = {
            "algorithm": self.algorithm, "epsilon": self.epsilon,
            "threshold": self.threshold, "control_horizon": self.control_horizon,
            **self.setting,
            "n_ok": self.n_ok, "n_failed": self.n_failed, "n_diverged": self.n_diverged,
            "n_solver_failures": self.n_solver_failures,
            "rejected_replans": self.rejected_replans,
            "replan_fallbacks": self.replan_fallbacks,
        }
        for name, est in self.metrics.items():
            row.update({f"{name}_mean": est.mean, f"{name}_std": est.std,
                        f"{name}_ci_low": est.ci_low, f"{name}_ci_high": est.ci_high,
                        f"{name}_median": est.median, f"{name}_q05": est.quantile_low,
                        f"{name}_q95": est.quantile_high})
        for name, est in self.versus_reference.items():
            prefix = f"{name}_minus_{REFERENCE_ALGORITHM}"
            row.update({f"{prefix}_mean": est.mean, f"{prefix}_ci_low": est.ci_low,
                        f"{prefix}_ci_high": est.ci_high, f"{prefix}_pairs": est.n})
        return row


#: The columns that identify a cell, as keys (grid values in millionths;
#: ``setting``: the value of the field the cells are grouped by, if any).
CELL_KEYS = ("algorithm", "epsilon_key", "threshold_key", "control_horizon", "setting")


def as_frame(rows: pd.DataFrame | Sequence[Mapping[str, Any]],
             by: str | None = None) -> pd.DataFrame:
    """Run rows as a DataFrame with the cell keys computed (a frame is not modified).

    ``by``: a varied field's column (its path) whose values split cells.
    """
    frame = rows.copy() if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))
    frame["epsilon_key"] = value_keys(frame["epsilon"])
    frame["threshold_key"] = value_keys(frame["threshold"])
    frame["control_horizon"] = frame["control_horizon"].astype("int64")
    frame["setting"] = frame[by] if by is not None else ""
    return frame


def by_run(cell: pd.DataFrame, metric: str) -> pd.Series:
    """run index -> metric over the cell's 'ok' runs that have the metric."""
    if metric not in cell:
        return pd.Series(dtype="float64")
    ok = cell[(cell["status"] == "ok") & cell[metric].notna()]
    return pd.Series(ok[metric].to_numpy(dtype="float64"),
                     index=ok["run"].to_numpy(dtype="int64"))


def summarize(
    rows: pd.DataFrame | Sequence[Mapping[str, Any]],
    *,
    algorithm_order: Sequence[str] = (),
    reference: str = REFERENCE_ALGORITHM,
    confidence: float = 0.95,
    by: str | None = None,
) -> list[CellSummary]:
    """Summaries of every cell in ``rows`` (a runs frame, or run rows as dicts).

    Only runs with status 'ok' enter the estimates; failed and diverged runs are
    counted. The reference cell of a cell is the reference algorithm's cell at
    the same epsilon, threshold and control_horizon, or, when the study did not run
    the reference there, its largest cell at the same epsilon (MPC's result does
    not depend on the trigger threshold).

    Args:
        rows: runs with columns algorithm, epsilon, threshold, control_horizon, run,
            status and the SUMMARY_METRICS.
        algorithm_order: preferred order of algorithms in the output.
        reference: algorithm the paired differences are taken against.
        confidence: coverage of the intervals.
        by: a varied scenario field (its path, a column of ``rows``): cells are
            also split by its value, and paired with the reference's cell at
            the same value unless the reference ignores the field.
    """
    frame = as_frame(rows, by)
    if frame.empty:
        return []
    cells = {key: cell for key, cell in frame.groupby(list(CELL_KEYS), sort=False)}
    order = {name: i for i, name in enumerate(algorithm_order)}
    summaries = []
    for key in sorted(cells, key=lambda k: (_sortable(k[4]), k[2], k[3],
                                            order.get(k[0], len(order)), k[0], k[1])):
        algorithm, epsilon_key, threshold_key, control_horizon, setting = key
        cell = cells[key]
        statuses = cell["status"].value_counts()
        present = [m for m in TEAM_METRICS if m in cell and cell[m].notna().any()]
        metrics = {m: estimate(by_run(cell, m), confidence)
                   for m in (*SUMMARY_METRICS, *present)}
        versus: dict[str, Estimate] = {}
        reference_cell = _reference_cell(cells, key, reference, by)
        if reference_cell is not None and algorithm != reference:
            versus = {m: paired_difference(by_run(cell, m), by_run(reference_cell, m), confidence)
                      for m in PAIRED_METRICS}
        summaries.append(CellSummary(
            algorithm=algorithm, epsilon=epsilon_key / KEY_SCALE,
            threshold=threshold_key / KEY_SCALE, control_horizon=int(control_horizon),
            n_ok=int(statuses.get("ok", 0)), n_failed=int(statuses.get("failed", 0)),
            n_diverged=int(statuses.get("diverged", 0)), metrics=metrics,
            versus_reference=versus, n_solver_failures=_runs_with_solver_failures(cell),
            rejected_replans=_total(cell, "rejected_replans"),
            replan_fallbacks=_total(cell, "replan_fallbacks"),
            setting={by: getattr(setting, "item", lambda: setting)()} if by is not None else {}))
    return summaries


def _sortable(value: Any) -> tuple:
    """Numbers before text, each in its order (a field's values may be either)."""
    return (0, value, "") if isinstance(value, numbers.Real) else (1, 0, str(value))


def _total(cell: pd.DataFrame, column: str) -> int:
    """Sum of a count over the cell's runs (stores made before it: 0)."""
    return int(cell[column].fillna(0).sum()) if column in cell else 0


def _runs_with_solver_failures(cell: pd.DataFrame) -> int:
    if "solver_failures" not in cell:
        return 0
    return int((cell["solver_failures"].fillna(0) > 0).sum())


def _reference_cell(cells: Mapping[tuple, pd.DataFrame], key: tuple,
                    reference: str, by: str | None) -> pd.DataFrame | None:
    algorithm, epsilon_key, threshold_key, control_horizon, setting = key
    exact = cells.get((reference, epsilon_key, threshold_key, control_horizon, setting))
    if exact is not None:
        return exact
    blind = by is None or (reference in ALGORITHMS and ALGORITHMS[reference].ignores(by))
    candidates = [cell for k, cell in cells.items() if k[0] == reference and k[1] == epsilon_key
                  and (blind or k[4] == setting)]
    return max(candidates, key=len) if candidates else None


def summary_frame(summaries: Sequence[CellSummary]) -> pd.DataFrame:
    """The summary table as a DataFrame, one row a cell (``CellSummary.flat``)."""
    frame = pd.DataFrame([s.flat() for s in summaries])
    for column in frame.columns:
        if column.endswith("_pairs"):
            frame[column] = frame[column].astype("Int64")
    return frame


def write_csv(summaries: Sequence[CellSummary], path: Path | str) -> None:
    """The summary table as CSV, one row a cell (undefined values left empty)."""
    summary_frame(summaries).to_csv(path, index=False)


def markdown_table(summaries: Sequence[CellSummary], labels: Mapping[str, str] | None = None) -> str:
    """The summary table in Markdown: the numbers a reader compares.

    Args:
        summaries: cells, in display order.
        labels: algorithm name -> display label (e.g. "mpc-sh" -> "MPC-SH").
    """
    labels = labels or {}
    reference = labels.get(REFERENCE_ALGORITHM, ALGORITHMS[REFERENCE_ALGORITHM].label)
    studied = len({(s.threshold, s.control_horizon) for s in summaries}) > 1
    by = list(dict.fromkeys(path for s in summaries for path in s.setting))
    team = any(m in s.metrics for s in summaries for m in TEAM_METRICS)
    head = ["algorithm", "eps"] + by + (["J_thresh", "H_c"] if studied else []) + [
        "runs ok", "runs with solver failures", "rejected replans (fallbacks)",
        "J/Jbar mean ± std", "J/Jbar 95% CI", "J/Jbar median [5%, 95% of runs]",
        "replans mean", "planning s mean [95% CI]", f"J/Jbar − {reference} [95% CI]"]
    if team:
        head += ["min distance m mean", "close steps mean", "communication rounds mean",
                 "messages mean"]
    rows = []
    for s in summaries:
        cost, replans, time_s = (s.metrics[m] for m in SUMMARY_METRICS)
        diff = s.versus_reference.get("cost_ratio")
        runs_ok = f"{s.n_ok}" + (f" ({s.n_failed} failed)" if s.n_failed else "") + \
            (f" ({s.n_diverged} diverged)" if s.n_diverged else "")
        cells = [labels.get(s.algorithm, s.algorithm), f"{s.epsilon:g}"]
        cells += ["— (not read)" if _ignores(s.algorithm, path) else _shown(s.setting.get(path))
                  for path in by]
        if studied:
            cells += [f"{s.threshold:g}", f"{s.control_horizon}"]
        cells += [runs_ok, f"{s.n_solver_failures}",
                  f"{s.rejected_replans} ({s.replan_fallbacks})",
                  f"{_num(cost.mean)} ± {_num(cost.std)}", _interval(cost),
                  f"{_num(cost.median)} [{_num(cost.quantile_low)}, {_num(cost.quantile_high)}]",
                  _num(replans.mean, 2), f"{_num(time_s.mean)} {_interval(time_s)}",
                  "—" if diff is None else f"{_signed(diff.mean)} {_interval(diff, signed=True)}"]
        if team:
            cells += [_num(s.metrics[m].mean, 3) if m in s.metrics else "—"
                      for m in TEAM_METRICS]
        rows.append(cells)
    return to_markdown(pd.DataFrame(rows, columns=head))


def _ignores(algorithm: str, path: str) -> bool:
    """Whether the registry says ``algorithm`` never reads the field at ``path``."""
    return algorithm in ALGORITHMS and ALGORITHMS[algorithm].ignores(path)


def _shown(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _num(value: float, digits: int = 4) -> str:
    return "nan" if value is None or math.isnan(value) else f"{value:.{digits}g}"


def _signed(value: float) -> str:
    return "nan" if math.isnan(value) else f"{value:+.4f}"


def _interval(est: Estimate, signed: bool = False) -> str:
    if math.isnan(est.ci_low):
        return "[n/a]"
    fmt = _signed if signed else _num
    return f"[{fmt(est.ci_low)}, {fmt(est.ci_high)}]"
