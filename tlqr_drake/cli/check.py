"""``tlqr-drake check SCENARIO``: is this robot's model fit for planning, linearization and simulation?

Loading the scenario already evaluates the step on every scalar type the
framework uses and names the common mistakes in one line (core/model_check.py).
Then, at every agent's start and goal and at random points near them (controls
drawn inside the bounds), the step must give finite values and finite
Jacobians, and the Jacobians of every route must agree: AutoDiffXd (the LQR
gains), the complex step (the SQP's batched linearization), symbolic
differentiation (the planner's constraints; not for a MultibodyPlant) and
central differences of the float step (an independent check on all three).
Last, the nominal plan must solve.

Exit status: 0 every check passed; 1 a check failed (the lines say which);
2 the scenario was refused when it loaded (a one-line error, for a step that
fails on a scalar type: the cause).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tlqr_drake.cli import options
from tlqr_drake.cli.errors import EXIT_INPUT, CommandError
from tlqr_drake.core.gains import linearize
from tlqr_drake.core.jacobians import step_jacobians
from tlqr_drake.core.model_check import scalar_types
from tlqr_drake.core.planner import NominalPlanner, PlanningError
from tlqr_drake.core.scenario import Scenario, load_scenario

#: Largest relative difference (to max(1, |J|)) between exact Jacobian routes.
EXACT_TOLERANCE = 1e-8
#: The same against central differences (truncation and rounding, step 1e-6).
DIFFERENCE_TOLERANCE = 1e-5
#: Central difference step, relative to max(1, |z_i|).
DIFFERENCE_STEP = 1e-6


def configure(command: str, parser: argparse.ArgumentParser) -> None:
    """The options of ``check``."""
    parser.description = __doc__.split("\n\n", 1)[1]
    parser.formatter_class = options.DescribedHelpFormatter
    parser.add_argument("scenario", help="shipped name or YAML path")
    parser.add_argument("--points", type=options.non_negative_int, default=20,
                        help="random points near the starts and goals")
    parser.add_argument("--seed", type=options.seed, default=0,
                        help="seed of the random points")
    parser.add_argument("--no-nominal", action="store_true", help="skip the nominal solve")
    parser.set_defaults(func=check_command)


def check_points(scenario: Scenario, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """States: every start and goal, then ``count`` near them; controls inside the bounds.

    A random state is a start or goal plus normal noise of 10% of the start-goal
    span per state (at least 0.1), so it stays where the robot is meant to go.
    """
    rng = np.random.default_rng(seed)
    anchors = np.concatenate([scenario.starts, scenario.goals])
    spread = 0.1 * np.maximum(np.abs(scenario.goals - scenario.starts).max(axis=0), 1.0)
    random = anchors[rng.integers(len(anchors), size=count)] + rng.normal(
        0.0, 1.0, (count, anchors.shape[1])) * spread
    states = np.concatenate([anchors, random])
    controls = rng.uniform(scenario.control_lower, scenario.control_upper,
                           (len(states), scenario.model.num_inputs))
    return states, controls


def _symbolic_jacobian(scenario: Scenario):
    from pydrake.symbolic import Evaluate, Jacobian, MakeVectorVariable

    n, m = scenario.model.num_states, scenario.model.num_inputs
    z = MakeVectorVariable(n + m, "z")
    with np.errstate(invalid="ignore"):
        jacobian = Jacobian(np.asarray(scenario.model.step(
            z[:n], z[n:], scenario.parameters, scenario.dt)), z)
    return lambda x, u: Evaluate(jacobian, dict(zip(z, np.concatenate([x, u]))))


def _central_differences(scenario: Scenario, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    z = np.concatenate([x, u])
    n = len(x)
    columns = []
    for i in range(len(z)):
        h = DIFFERENCE_STEP * max(1.0, abs(z[i]))
        plus, minus = z.copy(), z.copy()
        plus[i] += h
        minus[i] -= h
        step = [scenario.model.step(p[:n], p[n:], scenario.parameters, scenario.dt)
                for p in (plus, minus)]
        columns.append((np.asarray(step[0]) - np.asarray(step[1])) / (2 * h))
    return np.array(columns).T


def jacobian_routes(scenario: Scenario, states: np.ndarray, controls: np.ndarray
                    ) -> dict[str, np.ndarray]:
    """[A, B] at every point by each route the framework (and the check) uses: (N, n, n + m)."""
    routes = {"AutoDiffXd": np.array([np.hstack(linearize(scenario, x, u))
                                      for x, u in zip(states, controls)])}
    if scenario.model.symbolic:
        _, A, B = step_jacobians(scenario, states, controls)
        routes["complex step"] = np.concatenate([A, B], axis=2)
        symbolic = _symbolic_jacobian(scenario)
        routes["symbolic"] = np.array([symbolic(x, u) for x, u in zip(states, controls)])
    routes["central differences"] = np.array([_central_differences(scenario, x, u)
                                              for x, u in zip(states, controls)])
    return routes


def run_checks(scenario: Scenario, points: int, seed: int, nominal: bool) -> list[tuple[bool, str]]:
    """(passed, line) for each check, in the order they are made."""
    lines = []
    model = scenario.model
    source = (f"MultibodyPlant {model.model_url}" if model.model_url else
              "continuous-time model" if model.continuous else "discrete step function")
    if model.continuous:
        source += f", {model.integrator.method} x {model.integrator.substeps} per dt"
    lines.append((True, f"robot {model.name!r}: {source}; evaluated on "
                        f"{', '.join(scalar_types(model))} values"))
    states, controls = check_points(scenario, points, seed)
    where = f"{len(scenario.starts) + len(scenario.goals)} starts/goals and {points} points near them"
    values = np.array([scenario.model.step(x, u, scenario.parameters, scenario.dt)
                       for x, u in zip(states, controls)], dtype=float)
    bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
    lines.append((not bad.size, f"finite steps at {where}" if not bad.size else
                  f"non-finite step at x = {states[bad[0]].tolist()}, "
                  f"u = {controls[bad[0]].tolist()}"))
    routes = jacobian_routes(scenario, states, controls)
    reference = routes["AutoDiffXd"]
    finite = bool(np.all(np.isfinite(reference)))
    lines.append((finite, "finite AutoDiffXd Jacobians at every point" if finite else
                  "non-finite AutoDiffXd Jacobians"))
    scale = np.maximum(1.0, np.abs(reference))
    for name, jacobian in routes.items():
        if name == "AutoDiffXd":
            continue
        tolerance = DIFFERENCE_TOLERANCE if name == "central differences" else EXACT_TOLERANCE
        difference = float(np.max(np.abs(jacobian - reference) / scale))
        passed = difference <= tolerance
        hint = "" if passed or name != "complex step" else (
            " (np.abs, np.maximum, np.real or comparisons break the complex step: write "
            "the step with analytic functions)")
        lines.append((passed, f"{name} Jacobians {'agree with' if passed else 'DIFFER from'} "
                              f"AutoDiffXd's: max relative difference {difference:.1e} "
                              f"(tolerance {tolerance:g}){hint}"))
    if nominal:
        start = time.perf_counter()
        try:
            plan = NominalPlanner(scenario).nominal(feedback=None)
            error = float(np.abs(plan.states[-1] - scenario.goals).max())
            lines.append((True, f"nominal solved by {plan.solver} in "
                                f"{time.perf_counter() - start:.2f} s: cost {plan.cost:.6g}, "
                                f"largest final state error {error:.3g}"))
        except PlanningError as failure:
            lines.append((False, f"nominal failed after {time.perf_counter() - start:.2f} s: "
                                 f"{failure}"))
    return lines


def check_command(args: argparse.Namespace) -> int:
    """Load (the scalar-type probe), check, print one line a check."""
    try:
        scenario = load_scenario(args.scenario)
    except ValueError as error:
        raise CommandError("check", str(error), EXIT_INPUT) from None
    lines = run_checks(scenario, args.points, args.seed, not args.no_nominal)
    print(f"check {scenario.name}")
    for passed, line in lines:
        print(f"  {'ok  ' if passed else 'FAIL'}  {line}")
    failed = sum(not passed for passed, _ in lines)
    print(f"check {scenario.name}: " + ("every check passed" if not failed else
                                         f"{failed} check(s) failed"))
    return 1 if failed else 0
