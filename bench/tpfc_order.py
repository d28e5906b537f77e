"""T-PFC's order against converged MPC: the slope of mean(J_T-PFC - J_MPC)/Jbar over eps.

The supplement conjectures T-PFC within O(eps^4) of the optimal policy. This
runs T-PFC and MPC (replans iterated to convergence: SQP to tolerance 1e-10)
on the same noise, run by run, on the shipped car and on two relaxed controls
(rate limits made slack; rate limits slack and bounds x10, nothing active),
stores every run's J, then fits log mean(dJ)/Jbar = a + b log eps with the
library's power-law fit (bootstrap over runs).

    python bench/tpfc_order.py run --variant shipped --epsilons 0.05,0.1,0.2,0.3 \
        --runs 100 --out results/tpfc-order/shipped.json
    python bench/tpfc_order.py table results/tpfc-order/*.json
    python bench/tpfc_order.py margins --variant shipped

The "nothing active" control widens the bounds 10x, and the noise is
eps u_max with u_max the bound: its eps is scaled by 1/10 so that the
absolute noise is the same as the shipped car's at the eps reported.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import tlqr_drake as td
from tlqr_drake.analysis.scaling import MIN_FIT_POINTS, fit_power_law
from tlqr_drake.core.cost_to_go import expand
from tlqr_drake.core.gains import active_controls, tpfc_gains
from tlqr_drake.core.scenario import Scenario, load_scenario
from tlqr_drake.diagrams.closed_loop import first_plan, nominal_plan

CONVERGED_REPLANS = {"replan": {"solver": "sqp",
                                "options": {"max_iterations": 100, "tolerance": 1e-10}}}
SLACK = 1e4  # rate limits this many times the shipped ones never bind
#: The shipped car's steering swings from +pi/12 to -pi/12 in exactly four
#: full-rate steps (4 pi/24 = 2 pi/12), so its nominal sits 9e-4 rad from a
#: vertex of the constraints; a slower rate limit moves it away.
STEERING_RATE_FACTOR = 0.9
VARIANTS = ("shipped", "no-rate-limits", "nothing-active", "steering-rate-0.9")


def variant(name: str) -> tuple[Scenario, float]:
    """The car variant and the factor from the reported eps to the scenario's eps."""
    car = load_scenario("car").replace(solvers=CONVERGED_REPLANS)
    if name == "shipped":
        return car, 1.0
    slack_rates = (SLACK * car.rate_limit).tolist()
    if name == "no-rate-limits":
        return car.replace(rate_limit=slack_rates), 1.0
    if name == "nothing-active":
        return car.replace(rate_limit=slack_rates,
                           control_lower=(10 * car.control_lower).tolist(),
                           control_upper=(10 * car.control_upper).tolist()), 0.1
    if name == "steering-rate-0.9":
        rates = car.rate_limit * np.array([1.0, STEERING_RATE_FACTOR])
        return car.replace(rate_limit=rates.tolist()), 1.0
    raise SystemExit(f"--variant: one of {', '.join(VARIANTS)}; got {name!r}")


def left_active_set(scenario: Scenario, controls: np.ndarray, nominal: np.ndarray) -> bool:
    """Whether a run's applied controls engage or release a bound or rate limit (vs the nominal)."""
    previous = np.zeros(controls.shape[1:])
    run = active_controls(scenario, controls, previous)
    planned = active_controls(scenario, nominal, previous)
    return any(bool(np.any(a != b)) for a, b in zip(run, planned))


def run(args: argparse.Namespace) -> None:
    scenario, factor = variant(args.variant)
    epsilons = [float(e) for e in args.epsilons.split(",")]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {"variant": args.variant, "epsilons": epsilons, "runs": args.runs,
              "replan_solver": CONVERGED_REPLANS["replan"],
              "load": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip(),
              "tpfc": {}, "mpc": {}, "Jbar": None, "changed": {"tpfc": {}, "mpc": {}},
              "control_difference": {}}
    start = time.perf_counter()
    for eps in epsilons:
        controls = {}
        for algorithm in ("tpfc", "mpc"):
            results = [td.simulate(scenario, algorithm, eps * factor, seed)
                       for seed in range(args.runs)]
            record[algorithm][f"{eps:g}"] = [r.J for r in results]
            record["changed"][algorithm][f"{eps:g}"] = [
                left_active_set(scenario, r.controls, r.nominal_controls) for r in results]
            record["Jbar"] = results[0].Jbar
            controls[algorithm] = np.array([r.controls for r in results])
        # Per run and control, the largest |u_T-PFC - u_MPC| over the steps.
        record["control_difference"][f"{eps:g}"] = np.abs(
            controls["tpfc"] - controls["mpc"]).max(axis=1)[:, 0].tolist()
        record["wall_s"] = time.perf_counter() - start
        record["load_after"] = subprocess.run(["uptime"], capture_output=True,
                                              text=True).stdout.strip()
        out.write_text(json.dumps(record))  # after every eps: a killed run keeps its cells
        print(f"{args.variant} eps {eps:g}: {record['wall_s']:.0f} s", flush=True)


def table(args: argparse.Namespace) -> None:
    print("| car variant | runs | ε fitted | mean (J_T-PFC − J_MPC)/J̄ at each ε | median | "
          "largest run's share of the sum | slope of the mean [95% CI] |")
    print("|---|---|---|---|---|---|---|")
    records = [json.loads(Path(path).read_text()) for path in args.files]
    for record in records:
        gaps = run_gaps(record)
        fit = fit_power_law(gaps, record["variant"], max_epsilon=max(gaps))
        means = ", ".join(f"{e:g}: {gaps[e].mean():.2e}" for e in sorted(gaps))
        medians = ", ".join(f"{np.median(gaps[e]):.1e}" for e in sorted(gaps))
        shares = ", ".join(f"{gaps[e].max() / gaps[e].sum():.0%}" for e in sorted(gaps))
        print(f"| {record['variant']} | {record['runs']} | {fitted(fit)} | {means} | {medians} | "
              f"{shares} | {fit.slope_text()} |")
    split = [r for r in records if "changed" in r]
    if not split:
        return
    print()
    print("| car variant | runs whose MPC left the nominal's active set, at each ε | "
          "their share of the sum | slope over them [95% CI] (ε fitted) | "
          "slope over the others [95% CI] (ε fitted) |")
    print("|---|---|---|---|---|")
    for record in split:
        gaps = run_gaps(record)
        changed = {float(e): np.array(c, bool) for e, c in record["changed"]["mpc"].items()}
        counts = ", ".join(f"{e:g}: {changed[e].sum()}" for e in sorted(gaps))
        shares = ", ".join(f"{gaps[e][changed[e]].sum() / gaps[e].sum():.0%}"
                           for e in sorted(gaps))
        slopes = []
        for keep in (True, False):
            part = {e: gaps[e][changed[e] == keep] for e in gaps
                    if (changed[e] == keep).sum() >= MIN_SUBSET_RUNS}
            fit = fit_power_law(part, record["variant"], max_epsilon=max(gaps)) if part else None
            slopes.append("-" if fit is None else f"{fit.slope_text()} ({fitted(fit)})")
        print(f"| {record['variant']} | {counts} (of {record['runs']}) | {shares} | "
              f"{slopes[0]} | {slopes[1]} |")
    print()
    print("| car variant | runs | median over runs of max_t abs(u_T-PFC − u_MPC), "
          "each control, at each ε | growth exponent |")
    print("|---|---|---|---|")
    for record in (r for r in split if "control_difference" in r):
        changed = {float(e): np.array(c, bool) for e, c in record["changed"]["mpc"].items()}
        difference = {float(e): np.array(d) for e, d in record["control_difference"].items()}
        epsilons = sorted(difference)
        for keep, which in ((True, "left the active set"), (False, "kept it")):
            medians = np.array([np.median(difference[e][changed[e] == keep], axis=0)
                                if (changed[e] == keep).sum() >= MIN_SUBSET_RUNS
                                else np.full(difference[e].shape[1], np.nan)
                                for e in epsilons])
            ok = np.all(np.isfinite(medians), axis=1)
            x = np.log(np.array(epsilons)[ok])
            growth = (", ".join(f"{np.polyfit(x, np.log(col[ok]), 1)[0]:.2f}" for col in medians.T)
                      if ok.sum() >= MIN_FIT_POINTS else "-")
            cells = "; ".join(f"{e:g}: " + ", ".join(f"{v:.2g}" for v in row)
                              for e, row in zip(epsilons, medians) if np.all(np.isfinite(row)))
            print(f"| {record['variant']} | {which} | {cells} | {growth} |")


#: A subset of a cell's runs enters a split fit with at least this many runs.
MIN_SUBSET_RUNS = 10


def run_gaps(record: dict) -> dict[float, np.ndarray]:
    """(J_T-PFC - J_MPC)/Jbar per run, by eps."""
    return {float(e): (np.array(record["tpfc"][e]) - np.array(record["mpc"][e])) / record["Jbar"]
            for e in record["tpfc"]}


def fitted(fit) -> str:
    return ", ".join(f"{e:g}" for e in fit.epsilons[fit.used]) or "-"


def margins(args: argparse.Namespace) -> None:
    """The nominal's closest constraints: inactive ones by slack, active ones by multiplier."""
    scenario, _ = variant(args.variant)
    nominal = nominal_plan(scenario)
    u = nominal.controls[:, 0]
    lower, upper, rate = scenario.control_lower, scenario.control_upper, scenario.rate_limit
    previous = np.zeros((1, u.shape[1]))
    at_bound, at_rate = (a[:, 0] for a in active_controls(scenario, nominal.controls, previous))
    steps = np.diff(np.vstack([previous, u]), axis=0)
    local = expand(scenario, nominal.states, nominal.controls)
    law = tpfc_gains(local, at_bound, at_rate)
    G, n = law.cost_to_go.gradient, local.num_states
    Q_u = np.array([local.c_z[t][n:] + G[t + 1] @ local.f_z[t][:, n:]
                    for t in range(len(u))])
    nu = -law.cost_to_go.previous_control_gradient
    mu = -(Q_u + nu[:-1] - nu[1:])
    rows = []
    for t, i in np.ndindex(u.shape):
        if at_bound[t, i]:
            rows.append(("bound, active", t, i, abs(mu[t, i]), "multiplier"))
        elif at_rate[t, i]:
            rows.append(("rate limit, active", t, i, abs(nu[t, i]), "multiplier"))
        else:
            rows.append(("bound, inactive", t, i,
                         min(u[t, i] - lower[i], upper[i] - u[t, i]), "slack"))
        if not at_rate[t, i] and rate is not None:
            rows.append(("rate limit, inactive", t, i, rate[i] - abs(steps[t, i]), "slack"))
    for kind in ("slack", "multiplier"):
        print(f"{args.variant}: smallest {kind}s")
        for what, t, i, value, _ in sorted((r for r in rows if r[4] == kind),
                                           key=lambda r: r[3])[:args.show]:
            print(f"  step {t:2d} control {i}: {what}, {kind} {value:.3g}")
    _, t, i, slack, _ = min((r for r in rows if r[0] == "bound, inactive"), key=lambda r: r[3])
    crossing(scenario, t, i, slack, args)


def crossing(scenario: Scenario, t: int, i: int, slack: float, args: argparse.Namespace) -> None:
    """How far T-PFC's unclipped control at (t, i) moves at eps, and one run's active-set changes."""
    plan = first_plan(scenario, scenario.horizon, "tpfc")
    raw = []
    for seed in range(args.runs):
        r = td.simulate(scenario, "tpfc", args.epsilon, seed)
        du = (-plan.gains[t, 0] @ (r.states[t, 0] - plan.states[t, 0])
              - plan.previous_gains[t, 0] @ (r.controls[t - 1, 0] - plan.controls[t - 1, 0]))
        raw.append(du[i])
    raw = np.array(raw)
    side = np.sign(plan.controls[t, 0, i] - 0.5 * (scenario.control_lower[i]
                                                   + scenario.control_upper[i]))
    print(f"T-PFC's unclipped deviation of control {i} at step {t}, {args.runs} runs at eps "
          f"{args.epsilon:g}: std {raw.std():.3g} ({raw.std() / args.epsilon:.3g} eps), the "
          f"slack is {slack / raw.std():.2f} std; {np.mean(side * raw > slack):.0%} of the runs "
          "pass it")
    mpc = td.simulate(scenario, "mpc", args.epsilon, args.seed)
    previous = np.zeros(mpc.controls.shape[1:])
    names = ("bound", "rate limit")
    changes = [f"step {k} control {c} {name} {'engaged' if run[k, 0, c] else 'released'}"
               for name, run, planned in zip(names, active_controls(scenario, mpc.controls,
                                                                    previous),
                                             active_controls(scenario, plan.controls, previous))
               for k, c in zip(*np.nonzero(run[:, 0] != planned[:, 0]))]
    tpfc = td.simulate(scenario, "tpfc", args.epsilon, args.seed)
    difference = np.abs(tpfc.controls - mpc.controls)[:, 0]
    print(f"seed {args.seed} at eps {args.epsilon:g}, MPC against the nominal: "
          + ("; ".join(sorted(changes, key=lambda c: int(c.split()[1]))) or "no change"))
    print(f"  largest |u_T-PFC - u_MPC| per control: "
          + ", ".join(f"{difference[:, c].max():.2g} at step {difference[:, c].argmax()}"
                      for c in range(difference.shape[1])))


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    r = commands.add_parser("run")
    r.add_argument("--variant", default="shipped")
    r.add_argument("--epsilons", default="0.05,0.1,0.2,0.3")
    r.add_argument("--runs", type=int, default=100)
    r.add_argument("--out", required=True)
    t = commands.add_parser("table")
    t.add_argument("files", nargs="+")
    g = commands.add_parser("margins")
    g.add_argument("--variant", default="shipped")
    g.add_argument("--show", type=int, default=4)
    g.add_argument("--epsilon", type=float, default=0.01)
    g.add_argument("--runs", type=int, default=200)
    g.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    {"run": run, "table": table, "margins": margins}[args.command](args)


if __name__ == "__main__":
    main(sys.argv[1:])
