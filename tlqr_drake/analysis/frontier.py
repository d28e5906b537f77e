"""The replans-versus-cost frontier of a trigger study, and its cheapest MPC-equivalent setting.

A point is one setting (algorithm, trigger rule, scope, threshold, and the
value of any other field the sweeps varied, e.g. ``lqr.R``) at one epsilon:
its mean replans (and, for a team, messages) and its mean J/Jbar with
a 95% bootstrap interval, plus its paired difference to MPC (same runs' noise). A
setting is *MPC-equivalent* at an epsilon when the 95% upper bound of that
paired difference is within ``MARGIN`` (2%) of MPC's mean J/Jbar; the
cheapest is the one with the fewest replans (messages for a team).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import pandas as pd

from tlqr_drake.analysis.aggregate import REFERENCE_ALGORITHM, by_run, estimate, paired_difference
from tlqr_drake.analysis.cells import value_keys
from tlqr_drake.analysis.markdown import to_markdown
from tlqr_drake.core.algorithms import ALGORITHMS, Replan
from tlqr_drake.montecarlo.grid import KEY_SCALE

#: MPC-equivalent: paired difference's 95% upper bound <= MARGIN * MPC's mean J/Jbar.
MARGIN = 0.02
#: The columns that make a setting (``other``: the other varied fields' values).
SETTING = ("algorithm", "trigger", "trigger_scope", "threshold_key", "other")
#: Varied fields the trigger columns already show.
TRIGGER_FIELDS = ("trigger.threshold", "trigger.rule", "trigger.scope")


@dataclass(frozen=True)
class Frontier:
    """Every point of a store's frontier, one row a setting and epsilon.

    Columns: epsilon, algorithm, trigger, trigger_scope, threshold, other (the
    values of the other varied fields the algorithm reads, "" if none), uses_trigger,
    n, replans, messages (NaN for one agent), cost_ratio, cost_low, cost_high,
    diff, diff_low, diff_high (paired with MPC; NaN for MPC), mpc_cost_ratio.
    """

    points: pd.DataFrame
    team: bool

    @property
    def cost_column(self) -> str:
        """What a setting costs: replans for one robot, messages for a team."""
        return "messages" if self.team else "replans"

    def settings(self) -> int:
        """How many trigger settings (rule, scope, threshold, other fields) the study holds."""
        triggered = self.points[self.points["uses_trigger"]]
        return len(triggered.groupby(["trigger", "trigger_scope", "threshold", "other"]))


def _uses_trigger(algorithm: str) -> bool:
    entry = ALGORITHMS.get(algorithm)
    return entry is not None and entry.replan == Replan.EVENT


def frontier(frame: pd.DataFrame, num_agents: int, confidence: float = 0.95) -> Frontier:
    """The frontier points of a runs frame (every trigger, threshold and algorithm).

    Only 'ok' runs count. Algorithms that do not test a trigger (T-LQR, MPC)
    are one point an epsilon whatever trigger their runs recorded.
    """
    team = num_agents > 1
    frame = frame[frame["status"] == "ok"].copy()
    if frame.empty:
        return Frontier(pd.DataFrame(), team)
    frame["epsilon_key"] = value_keys(frame["epsilon"])
    frame["threshold_key"] = value_keys(frame["threshold"])
    frame["uses_trigger"] = frame["algorithm"].map(_uses_trigger)
    frame["other"] = _other_fields(frame, frame["algorithm"])
    # The reference's cell of a setting: MPC at the values of the fields it reads.
    frame["reference_other"] = _other_fields(frame, [REFERENCE_ALGORITHM] * len(frame))
    # A trigger-blind algorithm is one setting whatever its runs recorded.
    for column, blank in (("trigger", ""), ("trigger_scope", ""), ("threshold_key", -1)):
        frame.loc[~frame["uses_trigger"], column] = blank
    rows = []
    for epsilon_key, at_epsilon in frame.groupby("epsilon_key"):
        references = {other: cell for other, cell in at_epsilon[
            at_epsilon["algorithm"] == REFERENCE_ALGORITHM].groupby("other")}
        for setting, cell in at_epsilon.groupby(list(SETTING), sort=False):
            algorithm, trigger, scope, threshold_key, other = setting
            # MPC at the same values of the fields it reads (the same noise, run by run).
            mpc = references.get(cell["reference_other"].iloc[0])
            mpc_cost = by_run(mpc, "cost_ratio") if mpc is not None else pd.Series(
                dtype="float64")
            mpc_mean = float(mpc_cost.mean()) if len(mpc_cost) else math.nan
            cost = estimate(by_run(cell, "cost_ratio"), confidence)
            diff = (paired_difference(by_run(cell, "cost_ratio"), mpc_cost, confidence)
                    if algorithm != REFERENCE_ALGORITHM and len(mpc_cost) else None)
            messages = (float(cell["messages"].astype("float64").mean())
                        if team and "messages" in cell and cell["messages"].notna().any()
                        else math.nan)
            rows.append({
                "epsilon": epsilon_key / KEY_SCALE, "algorithm": algorithm,
                "trigger": trigger, "trigger_scope": scope,
                "threshold": threshold_key / KEY_SCALE if threshold_key >= 0 else math.nan,
                "other": other,
                "uses_trigger": bool(cell["uses_trigger"].iloc[0]), "n": cost.n,
                "replans": float(cell["replans"].astype("float64").mean()),
                "messages": messages, "cost_ratio": cost.mean, "cost_low": cost.ci_low,
                "cost_high": cost.ci_high,
                "diff": diff.mean if diff else math.nan,
                "diff_low": diff.ci_low if diff else math.nan,
                "diff_high": diff.ci_high if diff else math.nan,
                "mpc_cost_ratio": mpc_mean})
    points = pd.DataFrame(rows).sort_values(
        ["epsilon", "uses_trigger", "other", "trigger", "trigger_scope", "threshold"],
        ignore_index=True)
    return Frontier(points, team)


def _other_fields(frame: pd.DataFrame, algorithms) -> pd.Series:
    """Per row, "path=value, ..." of the varied fields besides the trigger's that the
    row's algorithm (``algorithms``, one per row) reads; "" when there are none."""
    fields = [f for f in frame.attrs.get("axes", []) if f not in TRIGGER_FIELDS]
    labels = []
    for k, algorithm in enumerate(algorithms):
        entry = ALGORITHMS.get(algorithm)
        labels.append(", ".join(f"{f}={_shown(frame[f].iloc[k])}" for f in fields
                                if entry is None or not entry.ignores(f)))
    return pd.Series(labels, index=frame.index, dtype=object)


def _shown(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def is_frontier_study(frame: pd.DataFrame) -> bool:
    """Whether a store holds several trigger settings (rules, scopes, thresholds or
    values of another varied field)."""
    triggered = frame[frame["algorithm"].map(_uses_trigger)]
    if triggered.empty or "trigger" not in triggered:
        return False
    return len(triggered.groupby(["trigger", "trigger_scope", value_keys(triggered["threshold"]),
                                  _other_fields(triggered, triggered["algorithm"])])) > 1


def cheapest_equivalent(result: Frontier, margin: float = MARGIN) -> pd.DataFrame:
    """Per epsilon: the MPC-equivalent trigger setting with the fewest replans (messages).

    Columns: epsilon, the chosen point's columns (NaN / empty when none
    qualifies), qualifying (how many settings qualified), mpc_cost (MPC's
    replans or messages at that epsilon).
    """
    points, cost = result.points, result.cost_column
    rows = []
    for epsilon, at_epsilon in points.groupby("epsilon"):
        mpc = at_epsilon[at_epsilon["algorithm"] == REFERENCE_ALGORITHM]
        triggered = at_epsilon[at_epsilon["uses_trigger"]]
        ok = triggered[triggered["diff_high"] <= margin * triggered["mpc_cost_ratio"]]
        row: dict[str, Any] = {"epsilon": epsilon, "qualifying": len(ok),
                               "settings": len(triggered),
                               "mpc_cost": float(mpc[cost].iloc[0]) if len(mpc) else math.nan}
        if len(ok):
            row.update(ok.sort_values([cost, "cost_ratio"]).iloc[0].to_dict())
            row["epsilon"] = epsilon
        rows.append(row)
    return pd.DataFrame(rows)


def _interval(low: float, high: float, signed: bool = False) -> str:
    if math.isnan(low):
        return "[n/a]"
    fmt = "{:+.4f}" if signed else "{:.4f}"
    return f"[{fmt.format(low)}, {fmt.format(high)}]"


def _setting_label(point: Mapping[str, Any]) -> str:
    other = f", {point['other']}" if point.get("other") else ""
    if not point["uses_trigger"]:
        return f"{point['algorithm']}{other}"
    scope = "" if point["trigger_scope"] == "team" else f" ({point['trigger_scope']})"
    return f"{point['trigger']}{scope}{other}"


def frontier_markdown(result: Frontier, margin: float = MARGIN) -> str:
    """Per epsilon, every setting: replans, messages, J/Jbar [95% CI], paired difference."""
    points = result.points
    head = ["eps", "setting", "threshold", "runs", "replans"] + (
        ["messages"] if result.team else []) + [
        "J/Jbar [95% CI]", "J/Jbar − MPC [95% CI]", f"within +{margin:.0%} of MPC"]
    rows = []
    for _, p in points.iterrows():
        equivalent = (not math.isnan(p["diff_high"])
                      and p["diff_high"] <= margin * p["mpc_cost_ratio"])
        rows.append(
            [f"{p['epsilon']:g}", _setting_label(p),
             "—" if math.isnan(p["threshold"]) else f"{p['threshold']:g}", f"{p['n']}",
             f"{p['replans']:.2f}"] + ([f"{p['messages']:.1f}"] if result.team else []) + [
             f"{p['cost_ratio']:.4f} {_interval(p['cost_low'], p['cost_high'])}",
             "—" if math.isnan(p["diff"]) else
             f"{p['diff']:+.4f} {_interval(p['diff_low'], p['diff_high'], True)}",
             "—" if p["algorithm"] == REFERENCE_ALGORITHM else ("yes" if equivalent else "no")])
    return to_markdown(pd.DataFrame(rows, columns=head))


def cheapest_markdown(result: Frontier, margin: float = MARGIN) -> str:
    """Per epsilon, the cheapest MPC-equivalent setting, or that none qualifies."""
    cost = result.cost_column
    table = cheapest_equivalent(result, margin)
    head = ["eps", "cheapest MPC-equivalent setting", "threshold", cost,
            f"MPC {cost}", f"share of MPC's {cost}", "J/Jbar [95% CI]",
            "J/Jbar − MPC [95% CI]", "settings qualifying"]
    rows = []
    for _, r in table.iterrows():
        if not r["qualifying"]:
            rows.append([f"{r['epsilon']:g}", "none qualifies", "—", "—",
                         f"{r['mpc_cost']:.1f}", "—", "—", "—",
                         f"0 of {int(r['settings'])}"])
            continue
        rows.append([
            f"{r['epsilon']:g}", _setting_label(r), f"{r['threshold']:g}", f"{r[cost]:.2f}",
            f"{r['mpc_cost']:.1f}", f"{r[cost] / r['mpc_cost']:.0%}",
            f"{r['cost_ratio']:.4f} {_interval(r['cost_low'], r['cost_high'])}",
            f"{r['diff']:+.4f} {_interval(r['diff_low'], r['diff_high'], True)}",
            f"{int(r['qualifying'])} of {int(r['settings'])}"])
    return to_markdown(pd.DataFrame(rows, columns=head))
