"""Discretizations of a continuous-time model xdot = f(x, u, p): the step every path uses.

A continuous-time robot (``RobotModel(..., derivatives=f)``) becomes a discrete
step x_next = step(x, u, p, dt) here, once, so the planner's symbolic
constraints, the autodiff/complex-step linearizations and the simulated robot
all integrate with the same method and the same substeps. Like a hand-written
step, the integrators use only arithmetic, so they run on float, AutoDiffXd,
symbolic Expression, complex and batched (object-array) values alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

DerivativesFunction = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

#: The methods a scenario's ``integrator.method`` may name.
INTEGRATORS = ("euler", "semi_implicit_euler", "rk4")


@dataclass(frozen=True)
class Integrator:
    """How a continuous-time model is stepped over one dt.

    Attributes:
        method: ``euler`` (explicit, first order), ``semi_implicit_euler``
            (velocities first, then configurations with the new velocities;
            first order, symplectic for mechanical systems) or ``rk4``
            (classical Runge-Kutta, fourth order).
        substeps: equal substeps per dt (h = dt / substeps).
    """

    method: str = "rk4"
    substeps: int = 1

    def problem(self, configuration_size: int | None) -> str:
        """Why this integrator cannot step the model ('' when it can)."""
        if self.method not in INTEGRATORS:
            return f"integrator.method: {self.method!r} not in {INTEGRATORS}"
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            return f"integrator.substeps: must be an integer >= 1, got {self.substeps!r}"
        if self.method == "semi_implicit_euler" and configuration_size is None:
            return ("integrator.method: semi_implicit_euler needs the model's "
                    "configuration_size (which leading states are q, the rest v)")
        return ""


def _vector(entries) -> np.ndarray:
    """A state vector from its entries; batched entries (1-D arrays) stay one per slot."""
    entries = list(entries)
    if any(isinstance(e, np.ndarray) for e in entries):
        out = np.empty(len(entries), dtype=object)
        out[:] = entries
        return out
    return np.array(entries)


def _axpy(x: np.ndarray, h, k: np.ndarray) -> np.ndarray:
    return _vector(xi + h * ki for xi, ki in zip(x, k))


class DiscretizedStep:
    """x_next = step(x, u, p, dt): ``substeps`` steps of ``integrator`` on ``derivatives``.

    Args:
        derivatives: xdot = f(x, u, p).
        integrator: the method and substeps.
        configuration_size: how many leading states are the configuration q
            (semi_implicit_euler only).
    """

    def __init__(self, derivatives: DerivativesFunction, integrator: Integrator,
                 configuration_size: int | None = None):
        problem = integrator.problem(configuration_size)
        if problem:
            raise ValueError(problem)
        self.derivatives = derivatives
        self.integrator = integrator
        self.configuration_size = configuration_size
        self._one_step = {"euler": self._euler, "semi_implicit_euler": self._semi_implicit,
                          "rk4": self._rk4}[integrator.method]

    def __call__(self, x: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float) -> np.ndarray:
        h = dt / self.integrator.substeps
        x = _vector(x)
        for _ in range(self.integrator.substeps):
            x = self._one_step(x, u, p, h)
        return x

    def _f(self, x, u, p) -> np.ndarray:
        return _vector(self.derivatives(x, u, p))

    def _euler(self, x, u, p, h):
        return _axpy(x, h, self._f(x, u, p))

    def _semi_implicit(self, x, u, p, h):
        nq = self.configuration_size
        velocities = _axpy(x[nq:], h, self._f(x, u, p)[nq:])
        moved = _vector(list(x[:nq]) + list(velocities))
        configurations = _axpy(x[:nq], h, self._f(moved, u, p)[:nq])
        return _vector(list(configurations) + list(velocities))

    def _rk4(self, x, u, p, h):
        k1 = self._f(x, u, p)
        k2 = self._f(_axpy(x, h / 2, k1), u, p)
        k3 = self._f(_axpy(x, h / 2, k2), u, p)
        k4 = self._f(_axpy(x, h, k3), u, p)
        return _vector(xi + h / 6 * (a + 2 * b + 2 * c + d)
                       for xi, a, b, c, d in zip(x, k1, k2, k3, k4))
