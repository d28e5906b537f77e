"""A robot from outside the package: module:attribute in the YAML, a sweep in a subprocess."""

import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tlqr_drake.cli import main
from tlqr_drake import RobotModel, ScenarioError, load_scenario, parse_scenario, register_model

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "own_robot"
SCENARIO = EXAMPLE / "planar_quadrotor.yaml"


def _cli(args, cwd, pythonpath):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(pythonpath), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "tlqr_drake.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def _sweep(tmp_path, workers):
    tmp_path.mkdir(exist_ok=True)
    done = _cli(["sweep", "--scenario", str(SCENARIO), "--algorithms", "tlqr,mpc-sh",
                 "--epsilons", "0,0.1", "--runs", "1", "--workers", str(workers),
                 "--no-progress", "--no-figures", "--out", "out"],
                cwd=tmp_path, pythonpath=[str(EXAMPLE)])
    assert done.returncode == 0, done.stderr
    with sqlite3.connect(tmp_path / "out" / "results.sqlite") as db:
        return dict(((a, e), (s, r)) for a, e, s, r in db.execute(
            "SELECT algorithm, epsilon, status, cost_ratio FROM runs"))


def test_a_sweep_and_report_of_the_example_robot_run_from_outside_the_package(
        tmp_path, monkeypatch, capsys):
    rows = _sweep(tmp_path, workers=0)
    assert {status for status, _ in rows.values()} == {"ok"} and len(rows) == 4
    assert rows[("tlqr", 0.0)][1] == pytest.approx(1.0, abs=1e-9)  # no noise: J = Jbar
    assert rows[("tlqr", 0.1)][1] > 1.0
    # The module is not on this process's path, and reading its store never imports
    # it: the report draws the robot from the description the sweep stored.
    monkeypatch.delitem(sys.modules, "planar_quadrotor", raising=False)
    assert main(["report", str(tmp_path / "out")]) == 0
    assert "planar_quadrotor" not in sys.modules
    assert "| T-LQR | 0.1 | 1 |" in (tmp_path / "out" / "report.md").read_text()
    assert (tmp_path / "out" / "paths.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_spawned_workers_import_the_model_from_the_path_the_yaml_names(tmp_path):
    in_process = _sweep(tmp_path / "inline", workers=0)
    on_workers = _sweep(tmp_path / "pool", workers=2)
    assert on_workers == in_process


def test_without_the_module_on_the_path_the_error_names_the_robot_field(tmp_path, monkeypatch,
                                                                       capsys):
    monkeypatch.delitem(sys.modules, "planar_quadrotor", raising=False)
    copy = tmp_path / "copy.yaml"          # text not parsed before (parsing is cached)
    copy.write_text(SCENARIO.read_text() + "# a copy\n")
    assert main(["sweep", "--scenario", str(copy), "--runs", "1",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "robot: cannot import module 'planar_quadrotor'" in err
    assert "PYTHONPATH" in err and not (tmp_path / "out").exists()


def test_the_imported_model_steps_like_the_equations_it_documents(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    scenario = load_scenario(SCENARIO)
    mass, inertia, arm, gravity = scenario.parameters
    x = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    u = np.array([3.0, 2.0])
    dt = scenario.dt
    vx = 0.4 - dt * 5.0 * np.sin(0.3) / mass
    vz = 0.5 + dt * (5.0 * np.cos(0.3) / mass - gravity)
    w = 0.6 + dt * arm * 1.0 / inertia
    expected = [0.1 + dt * vx, 0.2 + dt * vz, 0.3 + dt * w, vx, vz, w]
    assert scenario.model.step(x, u, scenario.parameters, dt) == pytest.approx(expected)


def test_the_ode_form_is_the_hand_step_under_semi_implicit_euler_and_close_under_rk4(
        monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    hand = load_scenario(SCENARIO)
    ode = load_scenario(EXAMPLE / "planar_quadrotor_ode.yaml")
    assert ode.model.integrator.method == "rk4" and ode.model.integrator.substeps == 2
    semi = ode.replace(integrator={"method": "semi_implicit_euler", "substeps": 1})
    rng = np.random.default_rng(4)
    for _ in range(10):
        x, u = rng.normal(size=6), rng.uniform(0, 5, 2)
        stepped = hand.model.step(x, u, hand.parameters, hand.dt)
        np.testing.assert_allclose(semi.model.step(x, u, semi.parameters, semi.dt), stepped,
                                   rtol=0, atol=1e-14)
        # rk4 (2 substeps) is the exact flow to its fourth order; the hand step is first order.
        exact = solve_ivp(lambda t, s: ode.model.derivatives(s, u, ode.parameters),
                          (0.0, ode.dt), x, rtol=1e-12, atol=1e-12).y[:, -1]
        rk4 = ode.model.step(x, u, ode.parameters, ode.dt)
        error, hand_error = np.abs(rk4 - exact).max(), np.abs(stepped - exact).max()
        assert error < 1e-4 and error < hand_error / 100


@pytest.mark.parametrize("robot, message", [
    ("os:path", "is a module, not a RobotModel"),
    ("tlqr_drake:no_such_model", "module 'tlqr_drake' has no attribute 'no_such_model'"),
    (":CAR", "is not of the form module:attribute"),
    ("no_such_module_xyz:MODEL", "cannot import module 'no_such_module_xyz'"),
    ("segway", "unknown model 'segway'"),
])
def test_a_bad_robot_reference_is_one_error_naming_the_field(robot, message):
    text = SCENARIO.read_text().replace("robot: planar_quadrotor:PLANAR_QUADROTOR",
                                        f"robot: {robot}")
    with pytest.raises(ScenarioError, match="robot: ") as error:
        parse_scenario(text, "bad_robot")
    assert message in str(error.value)


def test_register_model_makes_a_name_usable_and_refuses_a_second_model_under_it(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLE))
    from planar_quadrotor import PLANAR_QUADROTOR

    assert register_model(PLANAR_QUADROTOR) is PLANAR_QUADROTOR
    assert register_model(PLANAR_QUADROTOR) is PLANAR_QUADROTOR      # same object: no-op
    text = SCENARIO.read_text().replace("planar_quadrotor:PLANAR_QUADROTOR", "planar_quadrotor")
    assert parse_scenario(text, "registered").model is PLANAR_QUADROTOR
    other = RobotModel("planar_quadrotor", ("x",), ("u",), (), lambda x, u, p, dt: x + dt * u)
    with pytest.raises(ValueError, match="already registered as 'planar_quadrotor'"):
        register_model(other)
