"""``tlqr-drake check``: a good robot passes; each common step-function mistake gets its one line.

The same line is what ``simulate`` and ``sweep`` print for that scenario (the
scenario is refused when it loads, before anything runs).
"""

import math

import numpy as np
import pytest

from tlqr_drake import RobotModel, load_scenario, register_model
from tlqr_drake.cli import main
from tlqr_drake.cli.check import check_points, jacobian_routes


def _register(name, step):
    return register_model(RobotModel(name, ("x", "y", "theta", "phi"), ("v", "omega"),
                                     ("wheelbase",), step))


def _math_cos(x, u, p, dt):
    return np.array([x[0] + u[0] * math.cos(x[2]) * dt, x[1] + u[0] * np.sin(x[2]) * dt,
                     x[2] + u[0] / p[0] * np.tan(x[3]) * dt, x[3] + u[1] * dt])


def _python_if(x, u, p, dt):
    speed = u[0] if x[3] < 0.5 else 0.5 * u[0]   # a Formula's truth value
    return np.array([x[0] + speed * np.cos(x[2]) * dt, x[1] + speed * np.sin(x[2]) * dt,
                     x[2] + speed / p[0] * np.tan(x[3]) * dt, x[3] + u[1] * dt])


def _dtype_float(x, u, p, dt):
    return np.array([x[0] + u[0] * np.cos(x[2]) * dt, x[1] + u[0] * np.sin(x[2]) * dt,
                     x[2] + u[0] / p[0] * np.tan(x[3]) * dt, x[3] + u[1] * dt], dtype=float)


def _abs_speed(x, u, p, dt):
    """Runs on every type, but np.abs is not analytic: the complex step goes wrong."""
    return np.array([x[0] + np.abs(u[0]) * np.cos(x[2]) * dt,
                     x[1] + np.abs(u[0]) * np.sin(x[2]) * dt,
                     x[2] + u[0] / p[0] * np.tan(x[3]) * dt, x[3] + u[1] * dt])


MISTAKES = {
    "check_math_cos": (_math_cos,
                       "robot 'check_math_cos': the step function calls a math.* function "
                       "(math.cos, math.sqrt, ...) on AutoDiffXd values; use the numpy one "
                       "(np.cos, np.sqrt), which works on every scalar type (TypeError: must "
                       "be real number, not pydrake.autodiffutils.AutoDiffXd)"),
    "check_python_if": (_python_if,
                        "robot 'check_python_if': the step function branches on the state "
                        "with a Python if/and/or/min/max (a comparison of symbolic values is a "
                        "Formula, not a bool); write it without branching on the state (a "
                        "smooth expression), or make a fixed choice a parameter (RuntimeError: "
                        "You should not call `__bool__` / `__nonzero__` on `Formula`."),
    "check_dtype_float": (_dtype_float,
                          "robot 'check_dtype_float': the step function converts AutoDiffXd "
                          "values to float (np.array(..., dtype=float), np.zeros(n) filled in "
                          "entry by entry, or float(...)); build the result with np.array([...]) "
                          "and no dtype (TypeError: float() argument must be a string or a "
                          "real number, not 'pydrake.autodiffutils.AutoDiffXd')"),
}
for _name, (_step, _) in MISTAKES.items():
    _register(_name, _step)
_register("check_abs_speed", _abs_speed)


def _scenario_file(tmp_path, robot):
    path = tmp_path / f"{robot}.yaml"
    path.write_text(load_scenario("car").text.replace("robot: car", f"robot: {robot}"))
    return str(path)


@pytest.mark.parametrize("robot", sorted(MISTAKES))
def test_each_common_mistake_is_named_in_one_line_by_check_simulate_and_sweep(
        robot, tmp_path, capsys):
    path, expected = _scenario_file(tmp_path, robot), MISTAKES[robot][1]
    for command, argv in (("check", ["check", path]),
                          ("simulate", ["simulate", "--scenario", path]),
                          ("sweep", ["sweep", "--scenario", path, "--out",
                                     str(tmp_path / "out"), "--workers", "0"])):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err
        assert err.startswith(f"tlqr-drake {command}: error: ") and expected in err, err
    assert not (tmp_path / "out").exists()


def test_check_car_passes_every_check(capsys):
    assert main(["check", "car", "--points", "4"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "check car: every check passed"
    assert [line.split()[0] for line in out[1:-1]] == ["ok"] * 7
    assert "nominal solved by ipopt" in out[-2]


def test_a_non_analytic_step_fails_the_jacobian_check_with_exit_status_1(tmp_path, capsys):
    assert main(["check", _scenario_file(tmp_path, "check_abs_speed"), "--no-nominal",
                 "--points", "6"]) == 1
    out = capsys.readouterr().out
    assert "FAIL  complex step Jacobians DIFFER from AutoDiffXd's" in out
    assert "ok    symbolic Jacobians agree" in out
    assert out.splitlines()[-1].endswith("1 check(s) failed")


def test_jacobian_routes_agree_for_the_plant_acrobot():
    acrobot = load_scenario("acrobot")
    states, controls = check_points(acrobot, 3, seed=1)
    routes = jacobian_routes(acrobot, states, controls)
    assert sorted(routes) == ["AutoDiffXd", "central differences"]
    np.testing.assert_allclose(routes["central differences"], routes["AutoDiffXd"], atol=1e-6)
    # The random points lie near the start and goal (10% of the span, at least 0.1).
    assert np.abs(states - acrobot.starts[0]).min(axis=0).max() < 1.0
