"""States and controls against time: labels and units from the model, bounds, median bands."""

from pathlib import Path

import numpy as np
import pytest

from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.plotting.time_series import QUANTILES, time_series_figure

ROBOTS = Path(__file__).resolve().parent / "robots"


@pytest.fixture(scope="module")
def boxed():
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(ROBOTS))
        pendulum = load_scenario(ROBOTS / "gravity_pendulum.yaml")
    return pendulum.replace(state_lower=[-1.0, -4.0], state_upper=[3.0, 4.0])


def test_panels_are_labelled_in_the_models_units_with_the_bounds_drawn(boxed):
    T = boxed.horizon
    states = np.linspace(0, 1, (T + 1) * 2).reshape(1, T + 1, 1, 2)
    controls = np.full((1, T, 1, 1), 9.81)
    axes = time_series_figure(boxed, {"T-LQR": (states, controls)}).axes
    assert [a.get_ylabel() for a in axes[:3]] == ["theta [rad]", "omega [rad/s]", "tau [N m]"]
    assert all(a.get_xlabel() == "t [s]" for a in axes[:3])
    line = axes[0].lines[0]
    np.testing.assert_allclose(line.get_xdata(), boxed.dt * np.arange(T + 1))
    np.testing.assert_allclose(line.get_ydata(), states[0, :, 0, 0])
    bounds = sorted(l.get_ydata()[0] for l in axes[2].lines[1:])
    assert bounds == [-15.0, 15.0]                            # the control bounds
    assert sorted(l.get_ydata()[0] for l in axes[1].lines[1:]) == [-4.0, 4.0]


def test_several_runs_are_drawn_as_median_and_quantile_band(boxed):
    rng = np.random.default_rng(3)
    T = boxed.horizon
    states = rng.normal(size=(7, T + 1, 1, 2))
    controls = rng.normal(size=(7, T, 1, 1))
    ax = time_series_figure(boxed, {"MPC": (states, controls)}).axes[1]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), np.median(states[:, :, 0, 1], axis=0))
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    low, high = np.quantile(states[:, :, 0, 1], QUANTILES, axis=0)
    assert band.min() == pytest.approx(low.min()) and band.max() == pytest.approx(high.max())
