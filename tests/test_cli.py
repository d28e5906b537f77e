"""The command line: simulate's JSON and its errors, the scenario list."""

import argparse
import importlib
import json

import pytest

from tlqr_drake.cli import main
from tlqr_drake.diagrams.simulate import simulate


def test_simulate_json_has_the_documented_keys_and_the_library_numbers(car, tmp_path, capsys):
    figure = tmp_path / "path.png"
    assert main(["simulate", "--scenario", "car", "--algorithm", "tlqr2", "--epsilon", "0.4",
                 "--seed", "3", "--json", "--plot", str(figure)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"J", "Jbar", "cost_ratio", "replans", "replan_steps", "planning_time_s",
            "final_goal_error", "solver_failures"} <= set(out)
    expected = simulate(car, "tlqr2", 0.4, 3).metrics()
    for key in ("J", "Jbar", "cost_ratio", "replans", "replan_steps", "final_goal_error"):
        assert out[key] == expected[key]
    assert figure.stat().st_size > 10_000


def test_threshold_and_horizon_overrides_reach_the_run(car, tmp_path, capsys):
    main(["simulate", "--algorithm", "tlqr2", "--epsilon", "0.3", "--seed", "1",
          "--threshold", "0", "--json", "--plot", str(tmp_path / "a.png")])
    # Threshold 0 fires at every test, k = 1 .. T-1: S_1 = c(x_1, u_0) already
    # carries step 0's noise.
    assert json.loads(capsys.readouterr().out)["replans"] == car.horizon - 1
    main(["simulate", "--algorithm", "mpc-sh", "--epsilon", "0.3", "--seed", "1",
          "--control-horizon", "3", "--json", "--plot", str(tmp_path / "b.png")])
    assert json.loads(capsys.readouterr().out)["J"] == simulate(
        car.replace(control_horizon=3), "mpc-sh", 0.3, 1).J


def test_human_readable_output(tmp_path, capsys):
    assert main(["simulate", "--algorithm", "tlqr", "--epsilon", "0", "--plot",
                 str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out
    assert "J/Jbar            1.0000" in out and "replans           0 at steps []" in out


def _refused(argv, capsys):
    """The exit status and the one stderr line of a refused ``simulate``."""
    try:
        status = main(["simulate", *argv])
    except SystemExit as stop:  # argparse's, in the same one-line form
        status = stop.code
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("tlqr-drake simulate: error: "), lines
    return status, lines[0]


@pytest.mark.parametrize("argv, message", [
    (["--epsilon", "-1"], "argument --epsilon: must be a finite number >= 0 (got -1)"),
    (["--scenario", "nowhere"], "unknown scenario 'nowhere'"),
    (["--horizon", "0"], "control_horizon: must be >= 1 steps, got 0"),
    (["--algorithm", "lqg"], "argument --algorithm: algorithm: unknown 'lqg'; choose one of"),
    (["--seed", "4294967296"],
     "argument --seed: must be an integer in [0, 4294967295], got 4294967296"),
])
def test_bad_input_exits_with_one_message(argv, message, capsys):
    status, line = _refused(argv, capsys)
    assert status == 2 and message in line


def test_scenarios_lists_the_car(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in lines if line.startswith("car ")] == [["car", "car"]]


def test_simulate_takes_a_trigger_and_reports_it_with_messages(tmp_path, capsys):
    assert main(["simulate", "--scenario", "three_cars", "--epsilon", "0.4", "--seed", "5",
                 "--trigger", "spliced", "--threshold", "0.05", "--trigger-scope", "agent",
                 "--json", "--plot", str(tmp_path / "t.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["trigger"], out["trigger_scope"], out["trigger_threshold"]) == (
        "spliced", "agent", 0.05)
    # The same setting as tests/test_trigger_oracle.py, where the oracle agrees.
    assert 0 < out["replans"] < 33
    # Agent scope: plan broadcasts only, M = 3 a round.
    assert out["messages"] == 3 * out["communication_rounds"] > 0


@pytest.mark.parametrize("argv, message", [
    (["--trigger", "often"], "argument --trigger: trigger.rule: unknown 'often'"),
    (["--trigger", "mahalanobis", "--threshold", "1"],
     "trigger.threshold: rule 'mahalanobis' takes a chi-square level in (0, 1), e.g. 0.99, "
     "got 1.0"),
    (["--trigger", "cost-to-go", "--trigger-scope", "agent"], "has no per-agent form"),
])
def test_bad_trigger_exits_with_one_message(argv, message, capsys):
    status, line = _refused(argv, capsys)
    assert status == 2 and message in line


def test_triggers_lists_every_rule_with_its_threshold_and_scopes(capsys):
    assert main(["triggers"]) == 0
    out = capsys.readouterr().out
    for name in ("initial", "spliced", "current", "cost-to-go", "mahalanobis", "state"):
        assert f"\n{name} " in "\n" + out
    assert "threshold: a chi-square level in (0, 1), e.g. 0.99; scope: team, agent" in out
    assert "threshold: a relative cost deviation >= 0, e.g. 0.02 (2%); scope: team\n" in out


def _import_stopped_by_ctrl_c():
    """What a pybind11 module raises when Ctrl-C lands while it initializes."""
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as stop:
            raise ImportError("initialization failed") from stop
    except ImportError as error:
        return error


@pytest.mark.parametrize("where", ["building the parser", "running the command"])
def test_ctrl_c_inside_a_compiled_modules_import_is_one_interrupted_line(
        monkeypatch, capsys, where):
    from tlqr_drake.cli import errors
    cli_main = importlib.import_module("tlqr_drake.cli.main")

    def stopped(*args, **kwargs):
        raise _import_stopped_by_ctrl_c()
    if where == "building the parser":
        monkeypatch.setattr(cli_main, "build_parser", stopped)
        code = cli_main.main(["sweep", "--runs", "1"])
    else:
        code = errors.run_command(argparse.Namespace(command="plot", func=stopped))
    command = "sweep" if where == "building the parser" else "plot"
    assert code == errors.EXIT_INTERRUPTED == 130
    assert capsys.readouterr().err == f"tlqr-drake {command}: interrupted\n"


def test_an_import_error_of_its_own_is_not_taken_for_ctrl_c(monkeypatch):
    cli_main = importlib.import_module("tlqr_drake.cli.main")

    def missing(*args, **kwargs):
        raise ImportError("No module named 'pydrake'")
    monkeypatch.setattr(cli_main, "build_parser", missing)
    with pytest.raises(ImportError, match="pydrake"):
        cli_main.main(["sweep"])


def test_an_error_after_ctrl_c_stopped_an_import_is_the_ctrl_cs(monkeypatch, capsys):
    """numpy interrupted while it imports is left half made: its next use raises
    AttributeError (or RecursionError) with no KeyboardInterrupt in the chain."""
    import os
    import signal
    import time
    cli_main = importlib.import_module("tlqr_drake.cli.main")

    def half_made(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGINT)    # Ctrl-C, while the import runs
            time.sleep(5)
        except KeyboardInterrupt:
            pass                                   # swallowed on the way, as numpy's is
        raise AttributeError("partially initialized module 'numpy' has no attribute 'dtypes'")
    monkeypatch.setattr(cli_main, "build_parser", half_made)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # as a terminal's
    try:
        assert cli_main.main(["simulate", "--scenario", "car"]) == 130
        assert capsys.readouterr().err == "tlqr-drake simulate: interrupted\n"
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # handed back
    finally:
        signal.signal(signal.SIGINT, previous)

    def broken(*args, **kwargs):               # the same error without Ctrl-C is a bug
        raise AttributeError("no attribute 'dtypes'")
    monkeypatch.setattr(cli_main, "build_parser", broken)
    with pytest.raises(AttributeError, match="dtypes"):
        cli_main.main(["simulate", "--scenario", "car"])
