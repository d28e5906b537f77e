"""Solvers that never fail silently (issue 18, part 2), on a test-only pendulum that overflows.

``tests/robots/gravity_pendulum.py``: gravity, a holding torque, and a cubic
velocity term (``fragility``) that makes fast swings run to inf, as the
issue's two-link arm did when Drake's ``UpdateCoefficients(): condition
'beq.allFinite()' failed`` ended its workers.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tlqr_drake.analysis.report import report_markdown
from tlqr_drake.cli import main
from tlqr_drake.core import costs
from tlqr_drake.core.planner import NOMINAL_LADDER, PlanningError, rollout
from tlqr_drake.core.replan_guard import continuation, guarded_replan, plan_problem
from tlqr_drake.core.run_status import judge_run
from tlqr_drake.core.scenario import SolverSpec, load_scenario
from tlqr_drake.diagrams.closed_loop import first_plan, nominal_plan, shared_planner
from tlqr_drake.montecarlo.store import ResultsStore

ROBOTS = Path(__file__).resolve().parent / "robots"


@pytest.fixture(scope="module")
def pendulum():
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(ROBOTS))
        yield load_scenario(ROBOTS / "gravity_pendulum.yaml")


def test_the_planners_objective_is_the_numpy_cost_with_the_reference_control(pendulum):
    nominal = nominal_plan(pendulum)
    k = 5
    states, controls = nominal.states[k:], nominal.controls[k:]
    expected = costs.trajectory_stage_costs(states, controls, pendulum).sum()
    assert shared_planner(pendulum).objective(k, states, controls) == pytest.approx(
        expected, rel=1e-12)
    # W^u acts on u - u_ref: holding the torque m g l at the goal costs nothing
    assert costs.stage_cost(pendulum.goals, np.full((1, 1), 9.81), pendulum) == 0.0
    # and the nominal ends holding about that torque
    assert nominal.controls[-1, 0, 0] == pytest.approx(9.81, abs=0.5)


def test_the_plan_in_force_continued_from_its_own_state_is_its_tail(pendulum):
    nominal, k = nominal_plan(pendulum), 7
    states, controls = continuation(shared_planner(pendulum), nominal, k, nominal.states[k],
                                    nominal.controls[k - 1], pendulum.horizon - k)
    np.testing.assert_allclose(states, nominal.states[k:], atol=1e-12)
    np.testing.assert_allclose(controls, nominal.controls[k:], atol=1e-12)


def test_a_plan_costlier_than_continuing_the_plan_in_force_is_rejected(pendulum):
    planner, nominal, k = shared_planner(pendulum), nominal_plan(pendulum), 7
    x, u_prev, H = nominal.states[k], nominal.controls[k - 1], pendulum.horizon - k
    bar = planner.objective(k, nominal.states[k:], nominal.controls[k:])
    replan = planner.replan(nominal, k, x, u_prev, H, "lqr", 0.0)
    assert plan_problem(planner, replan, x, u_prev, bar) == ""
    pushed = replan.controls + 0.5
    worse = dataclasses.replace(replan, controls=pushed, states=rollout(pendulum, x, pushed))
    cost = planner.objective(k, worse.states, worse.controls)
    assert cost > bar
    assert plan_problem(planner, worse, x, u_prev, bar) == (
        f"its cost {cost:.6g} is above the {bar:.6g} of continuing the plan in force")
    off = dataclasses.replace(replan, states=replan.states + 1e-3)
    assert plan_problem(planner, off, x, u_prev, bar) == (
        "it does not start at the measured state")


def test_a_replan_whose_rollout_overflows_is_caught_and_the_plan_in_force_kept(pendulum):
    fragile = pendulum.replace(parameters={"fragility": 1.0})
    planner, k = shared_planner(fragile), 5
    in_force = first_plan(fragile, fragile.horizon, None)           # MPC's: open loop
    x = np.array([[0.5, 6.0]])      # dt kappa omega^2 = 1.8: every rollout runs away
    outcome = guarded_replan(planner, in_force, k, x, np.zeros((1, 1)), fragile.horizon - k,
                             None, 0.0)
    assert (outcome.adopted, outcome.fallback, outcome.plan) == (False, True, in_force)
    assert outcome.rejected == (
        "sqp failed on a 35-step plan: the step function or its Jacobians are not finite "
        "along the iterate (an overflow?)")
    assert outcome.message.startswith(f"replan rejected ({outcome.rejected}); fallback snopt "
                                      "rejected (snopt failed on a 35-step plan:")
    assert outcome.message.endswith("the plan in force is kept")


def test_when_the_initial_solver_fails_the_ladder_finds_the_nominal(pendulum):
    starved = pendulum.replace(solvers={"initial": {"solver": "ipopt",
                                                    "options": {"max_iter": 1}}})
    plan = shared_planner(starved).nominal()
    assert plan.solver == "ladder: sqp from a rollout guess" == f"ladder: {NOMINAL_LADDER[0].name}"
    direct = nominal_plan(pendulum)                           # sqp, configured
    assert plan.cost == pytest.approx(direct.cost, rel=1e-6)


def test_when_every_solver_fails_one_line_names_them_and_what_to_change(pendulum):
    # x_1 = x_0 + dt omega_0 leaves theta <= 0.02 whatever the torque: infeasible.
    boxed = pendulum.replace(state_upper=[0.02, 5.0], state_lower=[-1.0, -5.0],
                             agents=[{"start": [0.0, 1.0], "goal": [0.01, 0.0]}])
    with pytest.raises(PlanningError) as caught:
        shared_planner(boxed).nominal()
    line = str(caught.value)
    assert "\n" not in line and caught.value.status == "LadderExhausted"
    assert line.startswith("nominal: no solver found a 40-step plan; tried sqp (")
    for rung in NOMINAL_LADDER:
        assert f"{rung.name} (" in line
    assert "solvers.initial" in line and "longer horizon" in line


def test_a_sweep_of_the_fragile_pendulum_stores_every_run_and_exits_with_status_5(
        tmp_path, monkeypatch, capsys):
    monkeypatch.syspath_prepend(str(ROBOTS))
    fragile = tmp_path / "fragile_pendulum.yaml"
    fragile.write_text((ROBOTS / "gravity_pendulum.yaml").read_text().replace(
        "fragility: 0.0", "fragility: 0.5").replace("horizon: 40", "horizon: 20"))
    status = main(["sweep", "--scenario", str(fragile), "--algorithms", "tlqr2,mpc",
                   "--epsilons", "1", "--runs", "2", "--workers", "0", "--no-progress",
                   "--no-figures", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    scenario = load_scenario(fragile)
    with ResultsStore(tmp_path / "out" / "results.sqlite", readonly=True) as store:
        rows = store.runs()
    assert len(rows) == 4 and {r["status"] for r in rows} <= {"ok", "diverged"}
    for row in rows:   # the stored status and reason are the rule's, from the stored metrics
        assert (row["status"], row["error"]) == judge_run(row["metrics"], scenario)
        for name in ("rejected_replans", "replan_fallbacks", "solver_failures"):
            assert row[name] == row["metrics"][name]
        assert row["replan_fallbacks"] == row["rejected_replans"] >= row["solver_failures"]
    diverged = [r for r in rows if r["status"] == "diverged"]
    # the overflow is met and survived: replans rejected, runs stored, none crashed
    assert 0 < len(diverged) < len(rows)
    assert all(r["rejected_replans"] > 0 for r in diverged)
    assert status == 5
    assert (f"warning: {len(diverged)} run(s) diverged ({len(diverged)}x cost not finite"
            in err) and err.rstrip().endswith("exit status 5")


def test_naming_another_solver_in_the_yaml_drops_the_default_solvers_options(car):
    # The issue: `initial: {solver: snopt}` kept Ipopt's spral options and failed.
    text = car.text + "solvers:\n  initial: {solver: snopt}\n  replan: {solver: ipopt}\n"
    from tlqr_drake.core.scenario import parse_scenario
    scenario = parse_scenario(text, "car_snopt")
    assert scenario.solvers.initial == SolverSpec("snopt", {})
    assert scenario.solvers.replan == SolverSpec(
        "ipopt", {"spral_scaling": "none", "spral_nemin": 8})   # Ipopt's own defaults
    assert shared_planner(scenario).nominal().solver == "snopt"


def test_animate_takes_the_solver_options(car, tmp_path, monkeypatch):
    import tlqr_drake.cli.animate as animate
    seen = []

    def record(scenario, *args, **kwargs):
        seen.append(scenario.solvers)
        raise PlanningError("stop here", "Test", [])

    monkeypatch.setattr(animate, "simulated_runs", record)
    assert main(["animate", "--scenario", "car", "--replan-solver", "snopt",
                 "--initial-solver", "sqp", "--out", str(tmp_path / "a.html")]) == 2
    assert (seen[0].initial, seen[0].replan) == (SolverSpec("sqp", {}), SolverSpec("snopt", {}))


def test_a_sweep_says_which_rung_of_the_ladder_found_the_nominal(tmp_path, monkeypatch,
                                                                 capsys):
    monkeypatch.syspath_prepend(str(ROBOTS))
    starved = tmp_path / "starved_pendulum.yaml"
    starved.write_text((ROBOTS / "gravity_pendulum.yaml").read_text().replace(
        "initial: {solver: sqp}", "initial: {solver: ipopt, options: {max_iter: 1}}").replace(
        "horizon: 40", "horizon: 20"))
    out = tmp_path / "out"
    assert main(["sweep", "--scenario", str(starved), "--algorithms", "tlqr2",
                 "--epsilons", "0.2", "--runs", "1", "--workers", "0", "--no-progress",
                 "--no-figures", "--out", str(out)]) == 0
    line = ("nominal plan found by ladder: sqp from a rollout guess; the configured "
            "solvers.initial failed: naming the ladder's solver there skips the failing solve")
    assert line in capsys.readouterr().err
    report = report_markdown(out / "results.sqlite", out)      # the report's text, no figures
    assert f"- {line}" in report
    header = next(l for l in report.splitlines() if l.startswith("| algorithm |"))
    assert "| rejected replans (fallbacks) |" in header
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        tlqr2 = next(r for r in store.runs() if r["algorithm"] == "tlqr2")
    row = next(l for l in report.splitlines() if l.startswith("| T-LQR2 |"))
    assert row.split("|")[5].strip() == (f"{tlqr2['rejected_replans']} "
                                         f"({tlqr2['replan_fallbacks']})")


def test_state_bounds_hold_every_planned_state_and_simulated_excursions_are_counted(pendulum):
    from tlqr_drake.diagrams.simulate import simulate

    free = nominal_plan(pendulum)
    top = 0.9 * float(free.states[:, 0, 1].max())      # below the free swing's fastest
    boxed = pendulum.replace(state_lower=[-1.0, -top], state_upper=[2.0, top])
    plan = nominal_plan(boxed)
    assert plan.states[1:, 0, 1].max() <= top + 1e-6
    assert plan.states[1:, 0, 1].max() == pytest.approx(top, rel=1e-3)   # the bound binds
    result = simulate(boxed, "tlqr", 0.5, 3)
    states = result.states
    outside = int(np.sum(np.any((states < boxed.state_lower) | (states > boxed.state_upper),
                                axis=-1)))
    metrics = result.metrics()
    assert metrics["state_bound_violations"] == outside > 0


def test_a_variant_naming_another_solver_drops_the_old_solvers_options(car):
    rti = car.replace(solvers={"replan": {"solver": "rti"}})       # was sqp, max_iterations 2
    assert rti.solvers.replan == SolverSpec("rti", {})
    ipopt = car.replace(solvers={"replan": {"solver": "ipopt"}})
    assert ipopt.solvers.replan.options == {"spral_scaling": "none", "spral_nemin": 8}
    kept = car.replace(solvers={"replan": {"options": {"max_iterations": 3}}})
    assert kept.solvers.replan == SolverSpec("sqp", {"max_iterations": 3})


def test_a_plan_whose_states_do_not_follow_its_controls_is_rejected(pendulum):
    planner, nominal, k = shared_planner(pendulum), nominal_plan(pendulum), 7
    x, u_prev, H = nominal.states[k], nominal.controls[k - 1], pendulum.horizon - k
    replan = planner.replan(nominal, k, x, u_prev, H, "lqr", 0.0)
    states = replan.states.copy()
    states[5, 0, 1] += 1e-3                          # one state off the dynamics
    assert plan_problem(planner, dataclasses.replace(replan, states=states), x, u_prev,
                        np.inf) == "its states do not follow its controls through the dynamics"


def test_a_plan_outside_the_control_or_state_bounds_is_rejected(pendulum):
    planner, nominal, k = shared_planner(pendulum), nominal_plan(pendulum), 7
    x, u_prev, H = nominal.states[k], nominal.controls[k - 1], pendulum.horizon - k
    replan = planner.replan(nominal, k, x, u_prev, H, "lqr", 0.0)
    over = replan.controls.copy()
    over[3] = pendulum.control_upper + 1.0
    loud = dataclasses.replace(replan, controls=over, states=rollout(pendulum, x, over))
    assert plan_problem(planner, loud, x, u_prev, np.inf) == (
        "its controls leave the control bounds")
    top = 0.5 * float(replan.states[1:, 0, 1].max())
    boxed = pendulum.replace(state_lower=[-1.0, -10.0], state_upper=[2.0, top])
    assert plan_problem(shared_planner(boxed), replan, x, u_prev, np.inf) == (
        "its states leave the state bounds")
