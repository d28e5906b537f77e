"""The planner's OCP in CasADi (fatrop, Ipopt, sqpmethod + hpipm) beside ours, one process.

Same problem for every solver: the robot's own step function and the package's
stage and terminal costs evaluated on CasADi symbols, the scenario's control
bounds and rate limits (the first against the previous control), x_0 fixed.
CasADi's problem is written once, stage by stage, the form fatrop and hpipm
need: one variable vector per step, every constraint a function of one step's
(x_k, u_k), the rate limit through the previous control carried as an
augmented state, p_{k+1} = u_k. Each CasADi solver is called as a compiled
``Opti.to_function`` (no Opti bookkeeping in the timing).

Timed, medians over repeats, then over ``--rounds`` in which every solver is
measured once in a rotated order (so a change of the machine's load falls on all
alike): the cold nominal (guess: standing still, zero
controls) and warm MPC steps (re-solves from the states of one SNOPT MPC run at
eps = 0.4, each warm-started from the previous solution shifted). Ours:
``ours_default`` is SQP iterated to convergence (condensed QP), ``ours_rti`` one
QP per replan (no nominal of its own), ``ours_snopt`` SNOPT. A peer that fails
is reported in one line and its figures are null.

Needs the optional extra: pip install -e '.[peers]'.

Run: .venv/bin/python bench/bench_peers.py --scenario car [--repeats N] [--steps K] [--json]
     .venv/bin/python bench/bench_peers.py --from-json docs/bench/peers-car.json
"""

from __future__ import annotations

import os

# Before numpy and CasADi load their BLAS: threads that spin after each call
# would take the second core from the solver being timed.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

from tlqr_drake.core import costs  # noqa: E402
from tlqr_drake.core.planner import NominalPlanner  # noqa: E402
from tlqr_drake.core.scenario import Scenario, load_scenario  # noqa: E402
from tlqr_drake.core.solver_options import stdout_silenced  # noqa: E402
from tlqr_drake.diagrams.simulate import simulate  # noqa: E402

from speed_table import ratio_or_none, ratio_of  # noqa: E402

ca.GlobalOptions.setNumpyMode(-1)  # the legacy numpy-on-casadi behaviour, silently

PEERS = ("casadi_fatrop", "casadi_ipopt", "casadi_sqp_hpipm")
OURS = {"ours_default": {"solver": "sqp", "options": {}},
        "ours_rti": {"solver": "rti", "options": {}},
        "ours_snopt": {"solver": "snopt", "options": {}}}
EPSILON = 0.4
TOLERANCE = 1e-8
#: A nominal this far (relative) above the best solver's cost did not converge.
CONVERGED = 1e-6


def stage_functions(s: Scenario) -> tuple[ca.Function, ca.Function, ca.Function]:
    """The team's step F(x, u), stage cost L(x, u) and terminal cost Lf(x), on stacked vectors."""
    M, n, m = s.num_agents, s.model.num_states, s.model.num_inputs
    x, u = ca.SX.sym("x", M * n), ca.SX.sym("u", M * m)
    X = np.array([[x[j * n + i] for i in range(n)] for j in range(M)], dtype=object)
    U = np.array([[u[j * m + i] for i in range(m)] for j in range(M)], dtype=object)
    step = ca.vertcat(*[e for j in range(M)
                        for e in s.model.step(X[j], U[j], s.parameters, s.dt)])
    return (ca.Function("F", [x, u], [step]),
            ca.Function("L", [x, u], [costs.stage_cost(X, U, s)]),
            ca.Function("Lf", [x], [costs.terminal_cost(X, s)]))


class StageOcp:
    """One horizon's OCP, stage-wise, as a function (x0, u_prev, guess) -> (z, u, cost).

    z_k = (x_k, p_k) with p_k the previous control where the scenario has rate
    limits, x_k alone otherwise.
    """

    def __init__(self, scenario: Scenario, horizon: int, method: str, functions):
        s, H = scenario, horizon
        M = s.num_agents
        nx, nu = M * s.model.num_states, M * s.model.num_inputs
        self.rate = s.rate_limit is not None
        nz = nx + (nu if self.rate else 0)
        self.nx, self.nu, self.nz, self.H = nx, nu, nz, H
        F, L, Lf = functions
        opti = ca.Opti()
        x0, u_prev = opti.parameter(nx), opti.parameter(nu)
        Z, U = [], []
        for k in range(H + 1):  # declared stage by stage: z_0, u_0, z_1, ...
            Z.append(opti.variable(nz))
            if k < H:
                U.append(opti.variable(nu))
        lo, hi = np.tile(s.control_lower, M), np.tile(s.control_upper, M)
        cost = 0
        for k in range(H):
            x = Z[k][:nx]
            nxt = F(x, U[k])
            opti.subject_to(Z[k + 1] == (ca.vertcat(nxt, U[k]) if self.rate else nxt))
            if k == 0:
                opti.subject_to(Z[0] == (ca.vertcat(x0, u_prev) if self.rate else x0))
            opti.subject_to(opti.bounded(lo, U[k], hi))
            if self.rate:
                du = np.tile(s.rate_limit, M)
                opti.subject_to(opti.bounded(-du, U[k] - Z[k][nx:], du))
            cost += L(x, U[k])
        cost += Lf(Z[H][:nx])
        opti.minimize(cost)
        opti.solver(*self._solver(method, H, nz, nu))
        guesses = [*Z, *U]
        self.function = opti.to_function(
            "solve", [x0, u_prev, *guesses], [ca.horzcat(*Z), ca.horzcat(*U), cost])

    def _solver(self, method: str, H: int, nz: int, nu: int) -> tuple[str, dict, dict]:
        quiet = {"print_time": False, "expand": True}
        if method == "casadi_fatrop":
            return "fatrop", {**quiet, "structure_detection": "auto",
                              "fatrop": {"print_level": 0, "tol": TOLERANCE}}, {}
        if method == "casadi_ipopt":
            return "ipopt", quiet, {"print_level": 0, "sb": "yes", "tol": TOLERANCE}
        first = nz + 2 * nu if self.rate else nz + nu  # x_0 (and p_0) fixed, then the bounds
        per_step = 2 * nu if self.rate else nu
        structure = {"N": H, "nx": [nz] * (H + 1), "nu": [nu] * H + [0],
                     "ng": [first] + [per_step] * (H - 1) + [0]}
        return "sqpmethod", {**quiet, "qpsol": "hpipm", "max_iter": 100,
                             "tol_pr": TOLERANCE, "tol_du": TOLERANCE,
                             "print_header": False, "print_iteration": False,
                             "print_status": False,
                             "qpsol_options": {**structure, "error_on_fail": False}}, {}

    def solve(self, x0: np.ndarray, u_prev: np.ndarray, guess_x: np.ndarray,
              guess_u: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
        """(states (H + 1, nx), controls (H, nu), cost, wall time [s]) of one solve."""
        p = np.repeat(u_prev[None], self.H + 1, axis=0)
        p[1:] = guess_u
        z = np.hstack([guess_x, p]) if self.rate else guess_x
        args = [x0, u_prev, *z, *guess_u]
        with stdout_silenced():
            start = time.perf_counter()
            Z, U, cost = self.function(*args)
            elapsed = time.perf_counter() - start
        Z, U = np.array(Z).T.reshape(self.H + 1, -1), np.array(U).T.reshape(self.H, -1)
        return Z[:, :self.nx], U, float(cost), elapsed


def peer_figures(scenario: Scenario, method: str, repeats: int, states, controls,
                 steps: int) -> dict:
    """Median cold nominal [ms] and its cost, median warm step [ms]."""
    H = scenario.horizon
    functions = stage_functions(scenario)
    ocp = StageOcp(scenario, H, method, functions)
    x0 = scenario.starts.ravel()
    still = np.repeat(x0[None], H + 1, axis=0)
    nominal = [ocp.solve(x0, np.zeros(ocp.nu), still, np.zeros((H, ocp.nu)))
               for _ in range(repeats)]
    x_plan, u_plan, cost, _ = nominal[-1]
    _check(u_plan, cost, scenario, method)
    warm = []
    for k in range(1, steps + 1):
        tail = StageOcp(scenario, H - k, method, functions)
        guess_x = np.vstack([states[k].ravel()[None], x_plan[2:]])
        start = (states[k].ravel(), controls[k - 1].ravel(), guess_x, u_plan[1:])
        tail.solve(*start)  # the first call allocates the solver's memory: time the second
        x_plan, u_plan, cost, elapsed = tail.solve(*start)
        _check(u_plan, cost, scenario, method)
        warm.append(elapsed)
    return {"nominal_ms": 1e3 * statistics.median(t for *_, t in nominal),
            "nominal_cost": nominal[-1][2], "mpc_step_ms": 1e3 * statistics.median(warm)}


def _check(controls: np.ndarray, cost: float, scenario: Scenario, method: str) -> None:
    """A solve that returned without converging (fatrop and hpipm say so only in stats)."""
    bounds = np.tile(scenario.control_upper, scenario.num_agents)
    if not (np.isfinite(cost) and np.all(np.abs(controls) <= bounds * (1 + 1e-6) + 1e-9)):
        raise RuntimeError(f"{method} returned an infeasible plan (cost {cost:g})")


def our_figures(scenario: Scenario, name: str, repeats: int, states, controls,
                steps: int) -> dict:
    """The same figures for our planner with this replan solver (nominal by ``sqp`` for rti)."""
    H, M, m = scenario.horizon, scenario.num_agents, scenario.model.num_inputs
    spec = OURS[name]
    initial = OURS["ours_default"] if spec["solver"] == "rti" else spec
    planner = NominalPlanner(scenario.replace(solvers={"initial": initial, "replan": spec}))
    plan = planner.nominal(feedback=False)
    still = np.repeat(scenario.starts[None], H + 1, axis=0)
    cold = [planner.solve(scenario.starts, np.zeros((M, m)), H, still, np.zeros((H, M, m)),
                          "initial").wall_time_s for _ in range(repeats)]
    def warm_steps() -> list[float]:
        previous, times = plan, []
        for k in range(1, steps + 1):
            previous = planner.replan(previous, k, states[k], controls[k - 1], H - k, False,
                                      0.0)
            times.append(previous.solve_time_s)
        return times
    # As for CasADi (each start solved twice, the second timed): the first pass
    # builds every horizon's programs and condensed QP, the second is timed.
    warm_steps()
    warm = warm_steps()
    is_rti = spec["solver"] == "rti"
    return {"nominal_ms": None if is_rti else 1e3 * statistics.median(cold),
            "nominal_cost": None if is_rti else plan.cost,
            "mpc_step_ms": 1e3 * statistics.median(warm)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="car")
    parser.add_argument("--repeats", type=int, default=5, help="cold nominal solves")
    parser.add_argument("--steps", type=int, default=10, help="warm MPC steps timed")
    parser.add_argument("--rounds", type=int, default=3,
                        help="every solver measured once a round; medians over rounds")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--from-json", type=Path, default=None,
                        help="print the Markdown table of a stored --json output")
    args = parser.parse_args()
    if args.from_json is not None:
        print(markdown_table(json.loads(args.from_json.read_text())))
        return 0
    scenario = load_scenario(args.scenario)
    snopt = scenario.replace(solvers={"replan": OURS["ours_snopt"]})
    run = simulate(snopt, "mpc", EPSILON, seed=0)  # the states the warm steps start from
    states, controls = run.states, run.controls
    load = os.getloadavg()[0]
    names = [*PEERS, *OURS]
    rounds = []
    for index in range(args.rounds):
        # Every solver once a round, the order rotated: a change of the machine's
        # load during the run falls on all of them alike.
        shift = index % len(names)
        rows = {}
        for name in names[shift:] + names[:shift]:
            rows[name] = measure(name, scenario, args, states, controls,
                                 report=index == 0)
        rounds.append(rows)
    rows = {name: {key: _median([r[name][key] for r in rounds]) for key in rounds[0][name]}
            for name in names}
    costs_found = [r["nominal_cost"] for r in rows.values() if r["nominal_cost"] is not None]
    best = min(costs_found)
    for name, row in rows.items():
        cost = row["nominal_cost"]
        if cost is not None and cost > best * (1 + CONVERGED):
            print(f"{name} stopped at cost {cost:.6g} on {scenario.name}, "
                  f"{100 * (cost / best - 1):.2g}% above the best: not converged", file=sys.stderr)
    out = {"scenario": scenario.name,
           **{key: {name: row[key] for name, row in rows.items()}
              for key in ("nominal_ms", "nominal_cost", "mpc_step_ms")},
           "load_1min": [load, os.getloadavg()[0]], "cpus": os.cpu_count(),
           "casadi": ca.__version__, "repeats": args.repeats, "steps": args.steps,
           "rounds": args.rounds, "epsilon": EPSILON,
           # Every round's figure, to show the spread the medians hide, and the
           # median over rounds of each round's ratio to fatrop's (the two timed
           # seconds apart, so a change of the machine's speed between rounds
           # cancels).
           "by_round": {key: {name: [r[name][key] for r in rounds] for name in names}
                        for key in ("nominal_ms", "mpc_step_ms")},
           "ratio_to_fatrop": {
               key: {name: _median([ratio_or_none(r[name][key], r["casadi_fatrop"][key])
                                    for r in rounds]) for name in names}
               for key in ("nominal_ms", "mpc_step_ms")}}
    print(json.dumps(out) if args.json else markdown_table(out))
    return 0


def measure(name: str, scenario: Scenario, args, states, controls, report: bool) -> dict:
    """One solver's figures; a peer that fails is one line (``report``: said once)."""
    if name in OURS:
        return our_figures(scenario, name, args.repeats, states, controls, args.steps)
    try:
        return peer_figures(scenario, name, args.repeats, states, controls, args.steps)
    except RuntimeError as error:
        if report:
            print(f"{name} failed on {scenario.name}: {one_line(error)}", file=sys.stderr)
        return {"nominal_ms": None, "nominal_cost": None, "mpc_step_ms": None}


def _median(values: list) -> float | None:
    """The median of the rounds that gave a figure (None if none did)."""
    given = [v for v in values if v is not None]
    return statistics.median(given) if given else None


def one_line(error: Exception) -> str:
    """CasADi's message without its file locations and advice (often a page long)."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    told = [line for line in lines
            if not line.startswith((".../", "Error in", "Note ", "These ", "Use "))]
    return (told or lines or [type(error).__name__])[0][:200]


def markdown_table(out: dict) -> str:
    """One run's table: times, ratios to fatrop's, the nominal's cost."""
    def ms(value):
        return "-" if value is None else f"{value:.2f} ms"

    def ratio(key, name):
        value = ratio_of(out, key, name)
        return "-" if value is None else f"{value:.2f}x"

    lines = [f"{out['scenario']}: medians ({out['repeats']} cold nominals, {out['steps']} warm "
             f"MPC steps at eps {out['epsilon']}; {out.get('rounds', 1)} rounds), "
             f"load {out['load_1min'][0]:.2f} -> "
             f"{out['load_1min'][1]:.2f} on {out['cpus']} CPUs, CasADi {out['casadi']}",
             "",
             "| solver | nominal, cold | / fatrop | nominal cost | warm MPC step | / fatrop |",
             "|---|---|---|---|---|---|"]
    for name in out["nominal_ms"]:
        nominal, step = out["nominal_ms"][name], out["mpc_step_ms"][name]
        cost = out["nominal_cost"][name]
        lines.append(f"| {name} | {ms(nominal)} | {ratio('nominal_ms', name)} | "
                     + ("-" if cost is None else f"{cost:.4f}")
                     + f" | {ms(step)} | {ratio('mpc_step_ms', name)} |")
    return "\n".join(lines)



if __name__ == "__main__":
    sys.exit(main())
