"""The car OCP in CasADi (Opti, multiple shooting, Ipopt with exact Hessians) beside ours.

Same problem: the robot's own step function evaluated on CasADi symbols, the
scenario's quadratic cost, control bounds and rate limits (the first against
the previous control), x_0 fixed. Timed in one process, medians over repeats:
the cold nominal (guess: standing still, zero controls) and warm MPC steps
(re-solves from the states of one SNOPT MPC run at eps = 0.4, each warm-started
from the previous solution shifted), for CasADi's Ipopt, CasADi's own SQP
(``sqpmethod`` with OSQP) where it converges, and our
SNOPT, sqp and rti. Needs the optional extra: pip install -e '.[peers]'.

Run: .venv/bin/python bench/bench_peers.py [--repeats N] [--steps K] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

from tlqr_drake.core.planner import NominalPlanner
from bench_planner import variant
from tlqr_drake.core.scenario import Scenario, load_scenario
from tlqr_drake.diagrams.simulate import simulate

ca.GlobalOptions.setNumpyMode(-1)  # the legacy numpy-on-casadi behaviour, silently


class CasadiOcp:
    """One horizon's OCP in Opti, with x_0 and the previous control as parameters."""

    def __init__(self, scenario: Scenario, horizon: int, method: str):
        s, n, m = scenario, scenario.model.num_states, scenario.model.num_inputs
        opti = ca.Opti()
        self.X = opti.variable(n, horizon + 1)
        self.U = opti.variable(m, horizon)
        self.x0 = opti.parameter(n)
        self.u_prev = opti.parameter(m)
        goal = s.goals[0]
        cost = 0
        for t in range(horizon):
            x = np.array([self.X[i, t] for i in range(n)], dtype=object)
            u = np.array([self.U[i, t] for i in range(m)], dtype=object)
            opti.subject_to(self.X[:, t + 1] == ca.vertcat(*s.model.step(
                x, u, s.parameters, s.dt)))
            e = self.X[:, t] - goal
            cost += ca.mtimes([e.T, s.state_weight, e]) + ca.mtimes(
                [self.U[:, t].T, s.control_weight, self.U[:, t]])
        e = self.X[:, horizon] - goal
        cost += ca.mtimes([e.T, s.terminal_weight, e])
        opti.minimize(cost)
        opti.subject_to(self.X[:, 0] == self.x0)
        for t in range(horizon):
            opti.subject_to(opti.bounded(s.control_lower, self.U[:, t], s.control_upper))
        if s.rate_limit is not None:
            previous = self.u_prev
            for t in range(horizon):
                opti.subject_to(opti.bounded(-s.rate_limit, self.U[:, t] - previous,
                                             s.rate_limit))
                previous = self.U[:, t]
        if method == "ipopt":
            opti.solver("ipopt", {"print_time": False},
                        {"print_level": 0, "sb": "yes", "tol": 1e-8})
        else:
            opti.solver("sqpmethod", {"print_time": False, "print_header": False,
                                      "print_iteration": False, "print_status": False,
                                      "qpsol": "osqp", "max_iter": 200,
                                      "qpsol_options": {"error_on_fail": False,
                                                        "osqp": {"verbose": False,
                                                                 "eps_abs": 1e-8,
                                                                 "eps_rel": 1e-8}}})
        self.opti = opti

    def solve(self, x0, u_prev, guess_x, guess_u):
        """(controls (H, m), wall time [s], cost) of one solve."""
        o = self.opti
        o.set_value(self.x0, x0)
        o.set_value(self.u_prev, u_prev)
        o.set_initial(self.X, guess_x.T)
        o.set_initial(self.U, guess_u.T)
        start = time.perf_counter()
        solution = o.solve()
        elapsed = time.perf_counter() - start
        self.states = np.atleast_2d(np.array(solution.value(self.X))).reshape(
            self.X.shape).T
        controls = np.atleast_2d(np.array(solution.value(self.U))).reshape(self.U.shape).T
        return controls, elapsed, float(solution.value(o.f))


def casadi_times(scenario, method, repeats, states, controls, steps):
    """Median cold nominal [ms], its cost, and the median warm step [ms]."""
    H, m = scenario.horizon, scenario.model.num_inputs
    ocp = CasadiOcp(scenario, H, method)
    still = np.repeat(scenario.starts[0][None], H + 1, axis=0)
    cold, cost = [], None
    for _ in range(repeats):
        u, elapsed, cost = ocp.solve(scenario.starts[0], np.zeros(m), still, np.zeros((H, m)))
        cold.append(elapsed)
    tails = [CasadiOcp(scenario, H - k, method) for k in range(1, steps + 1)]
    warm, previous_u, previous_x = [], u, ocp.states
    for k, tail in enumerate(tails, start=1):
        guess_x = np.vstack([states[k][None], previous_x[2:]])
        # Opti builds its solver on the first solve: time the second.
        tail.solve(states[k], controls[k - 1], guess_x, previous_u[1:])
        u, elapsed, _ = tail.solve(states[k], controls[k - 1], guess_x, previous_u[1:])
        warm.append(elapsed)
        previous_u, previous_x = u, tail.states
    return 1e3 * statistics.median(cold), cost, 1e3 * statistics.median(warm)


def ours(scenario, solver, repeats, states, controls, steps):
    """The same figures for our planner with ``solver`` (initial and replan)."""
    H, m = scenario.horizon, scenario.model.num_inputs
    initial = "sqp" if solver.startswith(("rti", "sqp")) else solver
    planner = NominalPlanner(variant(variant(scenario, "initial", initial), "replan", solver))
    plan = planner.nominal(feedback=False)
    still = np.repeat(scenario.starts[None], H + 1, axis=0)
    cold = [planner.solve(scenario.starts, np.zeros((1, m)), H, still, np.zeros((H, 1, m)),
                          "initial")[1] for _ in range(repeats)]
    for k in range(1, steps + 1):  # build the tail programs outside the timing
        planner.program(H - k), planner.qp_program(H - k)
    warm, previous = [], plan
    for k in range(1, steps + 1):
        new = planner.replan(previous, k, states[k][None], controls[k - 1][None], H - k,
                             False, 0.0)
        warm.append(new.solve_time_s)
        previous = new
    return 1e3 * statistics.median(cold), plan.cost, 1e3 * statistics.median(warm)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=10, help="warm MPC steps timed")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--from-json", type=Path, default=None,
                        help="print the Markdown table of a stored --json output")
    args = parser.parse_args()
    if args.from_json is not None:
        print_table(json.loads(args.from_json.read_text()))
        return 0
    car = load_scenario("car")
    run = simulate(car, "mpc", 0.4, seed=0)  # the states the warm steps start from
    states, controls = run.states[:, 0], run.controls[:, 0]
    load = os.getloadavg()[0]
    rows = {}
    for name, method in (("casadi_ipopt_exact_hessian", "ipopt"),
                         ("casadi_sqpmethod", "sqpmethod")):
        try:
            rows[name] = casadi_times(car, method, args.repeats, states, controls,
                                      args.steps)
        except RuntimeError as error:  # a peer method that does not converge
            rows[name] = (float("nan"), float("nan"), float("nan"))
            print(f"{name} failed: {str(error).strip().splitlines()[-1]}", file=sys.stderr)
    for solver in ("snopt", "sqp", "sqp:2", "rti"):
        rows[f"ours_{solver}"] = ours(car, solver, args.repeats, states, controls,
                                      args.steps)
    for solver in ("sqp:2", "rti"):  # replan settings: their nominal is sqp's
        rows[f"ours_{solver}"] = (float("nan"), float("nan"), rows[f"ours_{solver}"][2])
    out = {"nominal_ms": {k: v[0] for k, v in rows.items()},
           "nominal_cost": {k: v[1] for k, v in rows.items()},
           "mpc_step_ms": {k: v[2] for k, v in rows.items()},
           "load_1min": [load, os.getloadavg()[0]], "casadi": ca.__version__,
           "repeats": args.repeats, "steps": args.steps}
    ref = rows["casadi_ipopt_exact_hessian"]
    out["ratio_to_casadi_ipopt"] = {
        k: {"nominal": v[0] / ref[0], "mpc_step": v[2] / ref[2]} for k, v in rows.items()}
    if args.json:
        print(json.dumps(out))
        return 0
    print_table(out)
    return 0


def print_table(out: dict) -> None:
    """The Markdown table of one run's output."""
    print(f"car, medians (nominal: {out['repeats']} cold solves; MPC: {out['steps']} warm "
          f"steps), load {out['load_1min'][0]:.2f}, CasADi {out['casadi']}")
    print("| solver | nominal, cold | cost | warm MPC step | vs CasADi Ipopt (nominal, step) |")
    print("|---|---|---|---|---|")
    for k, nominal in out["nominal_ms"].items():
        cost, step = out["nominal_cost"][k], out["mpc_step_ms"][k]
        r = out["ratio_to_casadi_ipopt"][k]
        print(f"| {k} | {nominal:.1f} ms | {cost:.2f} | {step:.2f} ms | "
              f"{r['nominal']:.2f}x, {r['mpc_step']:.2f}x |")


if __name__ == "__main__":
    sys.exit(main())
