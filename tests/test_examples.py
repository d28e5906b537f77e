"""The examples' shared command line prints the library's numbers and draws."""

import runpy
import sys
from pathlib import Path

import pytest

from tlqr_drake.core.algorithms import PAPER_ALGORITHMS
from tlqr_drake.diagrams.simulate import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_car_example_prints_each_algorithms_cost_ratio(car, tmp_path, capsys, monkeypatch):
    out = tmp_path / "paths.png"
    monkeypatch.setattr(sys, "argv", ["car.py", "--epsilon", "0.2", "--seed", "4",
                                      "--out", str(out)])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(EXAMPLES / "car.py"), run_name="__main__")
    assert done.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    printed = {line.split()[0]: float(line.split()[1]) for line in lines[1:5]}
    assert list(printed) == list(PAPER_ALGORITHMS)
    for name, ratio in printed.items():
        assert ratio == pytest.approx(simulate(car, name, 0.2, 4).metrics()["cost_ratio"],
                                      abs=5e-5)
    assert out.stat().st_size > 10_000
