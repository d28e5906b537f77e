"""Shared fixtures: headless plotting and the car scenario."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402

from tlqr_drake.core.scenario import load_scenario  # noqa: E402


@pytest.fixture(scope="session")
def car():
    return load_scenario("car")
