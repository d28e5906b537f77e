"""Predicted 2-sigma ellipses drawn where the covariance puts them."""

import numpy as np
import pytest
from matplotlib.patches import Ellipse

from tlqr_drake.core.predict import Prediction, predict
from tlqr_drake.diagrams.closed_loop import nominal_plan
from tlqr_drake.plotting.paths import draw_covariance_tube, new_figure


def test_ellipse_axes_are_two_sigma_along_the_covariances_eigenvectors(car):
    T, n = 3, car.model.num_states
    covariance = np.zeros((T + 1, n, n))
    rotation = np.array([[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])
    covariance[1:, :2, :2] = rotation @ np.diag([0.09, 0.01]) @ rotation.T
    mean = np.zeros((T + 1, 1, n))
    mean[:, 0, 0] = [0.0, 1.0, 2.0, 3.0]
    ax = new_figure().subplots()
    draw_covariance_tube(ax, car, Prediction(0.1, 1.0, 1.0, 0.0, mean, covariance))
    ellipses = [p for p in ax.patches if isinstance(p, Ellipse)]
    assert len(ellipses) == T  # one per step after the start
    e = ellipses[0]
    assert e.center == pytest.approx((1.0, 0.0))
    assert (e.width, e.height) == pytest.approx((2 * 2 * 0.3, 2 * 2 * 0.1))
    assert np.radians(e.angle) % np.pi == pytest.approx(0.5)


def test_tube_grows_with_noise_and_follows_the_nominal(car):
    # Bounds x10, rate limits slack: no clip, so Sigma ~ eps^2 and the mean moves
    # off the nominal only at second order (the curvature).
    free = car.replace(rate_limit=(1e4 * car.rate_limit).tolist(),
                       control_lower=(10 * car.control_lower).tolist(),
                       control_upper=(10 * car.control_upper).tolist())
    nominal = nominal_plan(free)
    low, high = predict(free, "tpfc", [0.005, 0.02], nominal)
    spread = [np.trace(p.agent_covariances(0, [0, 1])[-1]) for p in (low, high)]
    assert spread[1] == pytest.approx(16 * spread[0], rel=1e-9)
    shift = [np.abs(p.mean_states - nominal.states).max() for p in (low, high)]
    assert shift[1] == pytest.approx(16 * shift[0], rel=1e-6)
    # On the shipped car T-LQR's clips at its bounds shift the mean at first order.
    car_nominal = nominal_plan(car)
    low, high = predict(car, "tlqr", [0.005, 0.02], car_nominal)
    shift = [np.abs(p.mean_states - car_nominal.states).max() for p in (low, high)]
    assert 3.5 < shift[1] / shift[0] < 8
