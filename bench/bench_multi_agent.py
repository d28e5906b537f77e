"""How the team's joint plan scales: Ipopt and SNOPT on 3 cars, a whole MPC run, 1-5 cars.

Prints figures, asserts nothing (timings on shared machines are noisy: read
the medians as ranges). The 1-5 car teams stand on a ring with each goal
diametrically opposite its start, so every pair must negotiate the centre;
they are written here as YAML text and parsed like any scenario file.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from tlqr_drake.core import costs, metrics
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.core.planner import NominalPlanner, PlanningError, rollout
from tlqr_drake.core.scenario import Scenario, load_scenario, parse_scenario


def ring_team_yaml(num_agents: int, radius: float = 3.0, center: tuple = (5.0, 5.0),
                   heading_offset: float = 0.1) -> str:
    """YAML of a car team on a ring, each goal opposite its start.

    Args:
        num_agents: team size M.
        radius: ring radius [m]; starts sit at angles 2 pi j / M.
        center: ring centre [m].
        heading_offset: each car faces its goal turned by this much [rad], so
            head-on pairs are not exactly symmetric (a saddle for the solver).
    """
    base = load_scenario("three_cars").text
    head, rest = base.split("agents:\n", 1)
    lines = ["agents:"]
    for j in range(num_agents):
        angle = 2 * np.pi * j / num_agents
        start = np.array(center) + radius * np.array([np.cos(angle), np.sin(angle)])
        goal = 2 * np.array(center) - start
        heading = float(np.arctan2(*(goal - start)[::-1]) + heading_offset)
        lines.append(f"  - start: [{start[0]:.6f}, {start[1]:.6f}, {heading:.6f}, 0.0]")
        lines.append(f"    goal: [{goal[0]:.6f}, {goal[1]:.6f}, {heading:.6f}, 0.0]")
    return head + "\n".join(lines) + "\n" + rest[rest.index("control_lower:"):]


def _cold_guess(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The planner's default guess: every agent held at its start, zero controls."""
    H, M, m = scenario.horizon, scenario.num_agents, scenario.model.num_inputs
    return np.repeat(scenario.starts[None], H + 1, axis=0), np.zeros((H, M, m))


def time_solves(scenario: Scenario, repeats: int) -> dict:
    """Median solve times [s] from the cold guess (Ipopt, SNOPT) and SNOPT warm."""
    planner = NominalPlanner(scenario)
    start = time.perf_counter()
    planner.program(scenario.horizon)
    build = time.perf_counter() - start
    guess_x, guess_u = _cold_guess(scenario)
    u_prev = np.zeros_like(guess_u[0])
    out = {"build_s": build}
    solutions = {}
    for label, role in (("ipopt", "initial"), ("snopt", "replan")):
        times = []
        for _ in range(repeats):
            try:
                controls, elapsed = planner.solve(scenario.starts, u_prev, scenario.horizon,
                                                  guess_x, guess_u, role)[:2]
            except PlanningError as error:
                out[label + "_error"] = error.status
                break
            times.append(elapsed)
        if times:
            out[label + "_s"] = statistics.median(times)
            solutions[label] = controls
    if "ipopt" in solutions:
        controls = solutions["ipopt"]
        states = rollout(scenario, scenario.starts, controls)
        times = [planner.solve(scenario.starts, u_prev, scenario.horizon, states, controls,
                               "replan").wall_time_s for _ in range(repeats)]
        out["snopt_warm_s"] = statistics.median(times)
    for label, controls in solutions.items():
        states = rollout(scenario, scenario.starts, controls)
        out[label + "_cost"] = float(costs.trajectory_stage_costs(states, controls, scenario).sum())
        out[label + "_min_distance"] = metrics.min_interagent_distance(states, (0, 1))
        out[label + "_goal_error"] = metrics.final_goal_error(states, scenario.goals, (0, 1))
    return out


def time_mpc_run(scenario: Scenario, epsilon: float, repeats: int) -> dict:
    """Median wall time of whole MPC runs (the nominal is solved once, cached)."""
    walls, planning, rounds = [], [], []
    for seed in range(repeats):
        result = simulate(scenario, "mpc", epsilon, seed)
        walls.append(result.wall_time_s)
        planning.append(float(result.planning_time_per_step[1:].sum()))
        rounds.append(len(result.plan_events))
    return {"wall_s": statistics.median(walls), "replan_s": statistics.median(planning),
            "rounds": statistics.median(rounds)}


def _fmt(row: dict, key: str, scale: float = 1e3, digits: int = 0) -> str:
    value = row.get(key)
    if value is None:
        return row.get(key.replace("_s", "_error"), "-")
    return f"{value * scale:.{digits}f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5, help="solves per median")
    parser.add_argument("--mpc-runs", type=int, default=3, help="MPC runs per median")
    parser.add_argument("--epsilon", type=float, default=0.4, help="noise of the MPC runs")
    parser.add_argument("--max-agents", type=int, default=5)
    args = parser.parse_args()

    team = load_scenario("three_cars")
    row = time_solves(team, args.repeats)
    print(f"three_cars joint plan (T = {team.horizon}, medians of {args.repeats}):")
    print(f"  program build      {row['build_s'] * 1e3:8.0f} ms")
    for label in ("ipopt", "snopt"):
        print(f"  {label} cold         {_fmt(row, label + '_s'):>8} ms   "
              f"J = {row.get(label + '_cost', float('nan')):.1f}  "
              f"min distance {row.get(label + '_min_distance', float('nan')):.3f} m  "
              f"goal error {row.get(label + '_goal_error', float('nan')):.3f} m")
    print(f"  snopt warm         {_fmt(row, 'snopt_warm_s'):>8} ms   (from the Ipopt optimum)")
    mpc = time_mpc_run(team, args.epsilon, args.mpc_runs)
    print(f"  MPC run, eps = {args.epsilon:g}: wall {mpc['wall_s']:.2f} s, of which "
          f"replanning {mpc['replan_s']:.2f} s, {mpc['rounds']:.0f} communication rounds "
          f"(medians of {args.mpc_runs} seeds)")

    print(f"\nring teams (radius 3 m, goals opposite, medians of {args.repeats}):")
    print(f"{'M':>2} {'vars':>6} {'build ms':>9} {'ipopt ms':>9} {'snopt ms':>9} "
          f"{'warm ms':>8} {'J ipopt':>10} {'J snopt':>10} {'min d [m]':>9} {'goal err':>9}")
    for M in range(1, args.max_agents + 1):
        scenario = parse_scenario(ring_team_yaml(M), name=f"ring_{M}")
        r = time_solves(scenario, args.repeats)
        num_vars = NominalPlanner(scenario).program(scenario.horizon).prog.num_vars()
        print(f"{M:>2} {num_vars:>6} {r['build_s'] * 1e3:>9.0f} {_fmt(r, 'ipopt_s'):>9} "
              f"{_fmt(r, 'snopt_s'):>9} {_fmt(r, 'snopt_warm_s'):>8} "
              f"{r.get('ipopt_cost', float('nan')):>10.1f} "
              f"{r.get('snopt_cost', float('nan')):>10.1f} "
              f"{r.get('ipopt_min_distance', float('nan')):>9.3f} "
              f"{r.get('ipopt_goal_error', float('nan')):>9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
