"""The 3-car team in the closed loop: exact at eps = 0, equal to the oracle at eps = 0.3."""

import numpy as np
import pytest

from oracle import run_algorithm_1
from tlqr_drake.core.algorithms import ALGORITHMS
from tlqr_drake.diagrams.closed_loop import shared_planner
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.core.scenario import load_scenario


@pytest.fixture(scope="module")
def team():
    return load_scenario("three_cars")


@pytest.mark.parametrize("name", ["tlqr", "tlqr2"])
def test_without_noise_every_agent_follows_the_joint_nominal(team, name):
    result = simulate(team, name, 0.0, seed=3)
    assert result.num_agents == 3
    np.testing.assert_allclose(result.states, result.nominal_states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, result.nominal_controls, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(result.noise, 0.0)
    assert result.J == pytest.approx(result.Jbar, rel=1e-9)
    assert result.replan_steps == []
    m = result.metrics()
    assert m["communication_rounds"] == 0
    assert m["close_steps"] == 0
    # Noise-free, the team flies the nominal: its closest approach, by numpy.
    xy = result.nominal_states[:, :, :2]
    closest = min(np.linalg.norm(xy[:, i] - xy[:, j], axis=1).min()
                  for i in range(3) for j in range(i + 1, 3))
    assert m["min_interagent_distance"] == pytest.approx(closest, rel=1e-6)
    assert closest > team.interagent_radius


def _check_against_oracle(team, name, epsilon, seed):
    result = simulate(team, name, epsilon, seed=seed)
    oracle = run_algorithm_1(team, ALGORITHMS[name], epsilon, result.noise, shared_planner(team))
    np.testing.assert_allclose(result.states, oracle.states, rtol=0, atol=1e-6)
    np.testing.assert_allclose(result.controls, oracle.controls, rtol=0, atol=1e-6)
    assert result.J == pytest.approx(oracle.J, rel=1e-6)
    assert result.Jbar == pytest.approx(oracle.Jbar, rel=1e-9)
    assert result.replan_steps == oracle.replan_steps
    return result


def test_mt_lqr2_matches_plain_numpy_algorithm_1_at_eps_0_3(team):
    result = _check_against_oracle(team, "tlqr2", 0.3, seed=11)
    # The noise is real and the team communicated only when it replanned.
    assert np.abs(result.states - result.nominal_states).max() > 0.05
    assert 0 < len(result.replan_steps) < team.horizon
    assert result.metrics()["communication_rounds"] == len(result.plan_events)
    assert result.solver_failures == []


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tlqr", "mpc", "mpc-sh"])
def test_other_team_algorithms_match_the_oracle_at_eps_0_3(team, name):
    result = _check_against_oracle(team, name, 0.3, seed=11)
    expected_rounds = 0 if name == "tlqr" else team.horizon
    assert result.metrics()["communication_rounds"] == expected_rounds
