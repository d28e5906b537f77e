"""Derivatives of a robot's step, batched over a horizon (the penalties' own, in closed
form, are in batched_penalties).

A robot contributes only its step function, written with numpy operations that
act element-wise. Handing it "batched scalars" (an object array whose entries
are 1-D arrays, one value per sample) evaluates it once for a whole horizon and
every derivative direction at the same time (columns that share no output in one
direction: ``column_groups``). Derivatives come from the complex
step f'(z) = Im f(z + i h) / h, exact to rounding for the analytic functions the
models use (no subtractive cancellation, unlike finite differences), and checked
against Drake's AutoDiffXd by the tests. A step that takes no complex numbers
(a MultibodyPlant's, ``RobotModel.symbolic`` False) is differentiated by
AutoDiffXd instead, one sample at a time.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.symbolic import Expression, Variable

from tlqr_drake.core.scenario import Scenario

#: The complex step h: tiny, since nothing is subtracted.
COMPLEX_STEP = 1e-20


def batched_scalars(values: np.ndarray) -> np.ndarray:
    """An object array over the trailing axes of ``values`` (N, *shape).

    Entry ``[i, ...]`` is the 1-D array ``values[:, i, ...]``: code written for
    one sample (``x[0] * np.cos(x[2])``) then computes all N samples at once.
    """
    out = np.empty(values.shape[1:], dtype=object)
    if values.ndim == 2:
        out[:] = list(values.T)
    else:
        for index in np.ndindex(*values.shape[1:]):
            out[index] = values[(slice(None),) + index]
    return out


def _stack(outputs, size: int) -> np.ndarray:
    """(N, k) from a step's k outputs, each an (N,) array or a constant."""
    array = np.asarray(outputs)
    if array.dtype != object and array.ndim == 2 and array.shape[1] == size:
        return array.T
    return np.stack([np.broadcast_to(np.asarray(o), (size,)) for o in outputs], axis=1)


def batched_step(scenario: Scenario, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """x_next for N samples at once: states (N, n), controls (N, m) -> (N, n)."""
    if not scenario.model.symbolic:  # a plant's step takes one sample at a time
        return np.array([scenario.model.step(x, u, scenario.parameters, scenario.dt)
                         for x, u in zip(states, controls)], dtype=float).reshape(states.shape)
    out = scenario.model.step(batched_scalars(states), batched_scalars(controls),
                              scenario.parameters, scenario.dt)
    return _stack(out, len(states))


def team_step(scenario: Scenario, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Every agent's next state (M, n) from (M, n) and (M, m): for one agent the plain
    step call (cheaper than batching), for a team one batched call."""
    if len(states) == 1:
        return np.asarray(scenario.model.step(states[0], controls[0], scenario.parameters,
                                              scenario.dt))[None]
    return batched_step(scenario, states, controls)


def step_jacobians(scenario: Scenario, states: np.ndarray, controls: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """f, A = df/dx and B = df/du at N points in one call of the step function.

    Args:
        states: (N, n), controls: (N, m).
    Returns:
        f (N, n), A (N, n, n), B (N, n, m).
    """
    if not scenario.model.symbolic:
        return _autodiff_step_jacobians(scenario, states, controls)
    N, n = states.shape
    z = np.concatenate([states, controls], axis=1)
    groups = column_groups(scenario)
    G = len(groups.directions)
    probes = (z[:, None, :] + 1j * COMPLEX_STEP * groups.directions[None]).reshape(N * G, -1)
    out = batched_step(scenario, probes[:, :n], probes[:, n:]).reshape(N, G, n)
    jacobian = groups.jacobian(out)
    return out.real[:, 0], jacobian[:, :, :n], jacobian[:, :, n:]


class ColumnGroups(NamedTuple):
    """Columns of the step's Jacobian that share no row, probed together.

    A complex-step probe along e_a + e_b gives, in each output, the derivative
    along the one of a, b that output depends on, bit for bit what the probe
    along that column alone gives (the output's arithmetic sees the same
    inputs). The car's six columns need three probes, the quadrotor's sixteen
    five. Which output depends on which input is read from the step's symbolic
    form, so a dependence is never missed, wherever the iterate is.

    Attributes:
        directions: (G, k), each group's columns set to 1.
        group: (k,) each column's group.
        rows, columns: where the Jacobian may be nonzero (its structure).
    """

    directions: np.ndarray
    group: np.ndarray
    rows: np.ndarray
    columns: np.ndarray

    def jacobian(self, out: np.ndarray) -> np.ndarray:
        """(N, n, k) from the probes' outputs ``out`` (N, G, n)."""
        N, _, n = out.shape
        jacobian = np.zeros((N, n, len(self.group)))
        jacobian[:, self.rows, self.columns] = (
            out.imag[:, self.group[self.columns], self.rows] / COMPLEX_STEP)
        return jacobian


def column_groups(scenario: Scenario) -> ColumnGroups:
    """The scenario's ColumnGroups (built once per step function, parameters and dt)."""
    key = (scenario.model.step, scenario.model.num_states, scenario.model.num_inputs,
           tuple(np.asarray(scenario.parameters, dtype=float).ravel()), float(scenario.dt))
    try:
        return _column_groups(*key)
    except TypeError:  # a step object that cannot be a cache key: built each call
        return _column_groups.__wrapped__(*key)


@functools.lru_cache(maxsize=64)
def _column_groups(step, n: int, m: int, parameters: tuple, dt: float) -> ColumnGroups:
    k = n + m
    variables = [Variable(f"z{c}") for c in range(k)]
    index = {v.get_id(): c for c, v in enumerate(variables)}
    z = np.array(variables, dtype=object)
    try:
        with np.errstate(all="ignore"):
            outputs = np.asarray(step(z[:n], z[n:], np.array(parameters), dt), dtype=object)
    except Exception:  # noqa: BLE001 - no symbolic form: every column on its own
        outputs = None
    if outputs is None or outputs.size != n:
        everything = np.nonzero(np.ones((n, k), bool))
        return ColumnGroups(np.eye(k), np.arange(k), *everything)
    depends = np.zeros((n, k), bool)
    for i, output in enumerate(outputs.ravel()):
        found = (output.GetVariables() if isinstance(output, Expression)
                 else [output] if isinstance(output, Variable) else [])  # else a constant
        for variable in found:
            depends[i, index[variable.get_id()]] = True
    group, used = np.empty(k, int), []       # greedy: first group whose rows are free
    for c in range(k):
        for g, rows in enumerate(used):
            if not (rows & depends[:, c]).any():
                used[g] = rows | depends[:, c]
                group[c] = g
                break
        else:
            group[c] = len(used)
            used.append(depends[:, c].copy())
    directions = np.zeros((len(used), k))
    directions[group, np.arange(k)] = 1.0
    rows, columns = np.nonzero(depends)
    return ColumnGroups(directions, group, rows, columns)


#: Relative forward step over the complex-step Jacobians that gives the dynamics'
#: curvature (error ~ step relative: it shapes Newton's steps, not the optimum).
CURVATURE_STEP = 1e-7


def curvature_coordinates(scenario: Scenario, states: np.ndarray,
                          controls: np.ndarray) -> np.ndarray:
    """The coordinates of z = (x, u) the step's Jacobian depends on: the only rows and
    columns where the step has second derivatives (the car's heading and speed).

    Probed at up to four of the given points, each moved at random (fixed
    seed) so no coincidental zero hides a dependence.

    Args:
        states: (N, n), controls: (N, m): points where the step is defined.
    """
    n = states.shape[1]
    z = np.concatenate([states, controls], axis=1)[:4]
    k = z.shape[1]
    z = z + 1e-2 * (1.0 + np.abs(z)) * np.random.default_rng(0).standard_normal(z.shape)
    shifts = np.eye(k)[None] * (1e-3 * (1.0 + np.abs(z)))[:, :, None]
    points = np.concatenate([z, (z[:, None, :] + shifts).reshape(-1, k)])
    _, A, B = step_jacobians(scenario, points[:, :n], points[:, n:])
    jacobian = np.concatenate([A, B], axis=2)
    base, moved = jacobian[:len(z)], jacobian[len(z):].reshape(len(z), k, n, k)
    change = np.abs(moved - base[:, None]).max(axis=(0, 2, 3))
    return np.flatnonzero(change > 1e-10 * (1.0 + np.abs(jacobian).max()))


def step_derivatives(scenario: Scenario, states: np.ndarray, controls: np.ndarray,
                     coordinates: np.ndarray) -> tuple[np.ndarray, ...]:
    """step_jacobians' f, A, B and the step's second derivatives over ``coordinates``:
    every probe in one batched call of the step.

    The second derivatives are forward differences of complex-step Jacobians:
    the Jacobian's column a at the point moved by h along coordinate b. They
    are symmetric in (a, b), so only the pairs a >= b are probed (the
    quadrotor's six curved coordinates: 21 probes a point instead of 36).

    Args:
        states: (N, n), controls: (N, m); coordinates: (q,) indices into z = (x, u)
            (curvature_coordinates).
    Returns:
        f (N, n), A (N, n, n), B (N, n, m), and second (N, n, q, q):
        second[s, i, a, b] = d2 f_i / dz_a dz_b at z_s, symmetric in (a, b).
    """
    N, n = states.shape
    k, q = n + controls.shape[1], len(coordinates)
    z = np.concatenate([states, controls], axis=1)
    h = CURVATURE_STEP * np.maximum(1.0, np.abs(z[:, coordinates]))        # (N, q)
    if not scenario.model.symbolic:
        shifted = np.repeat(z[:, None, :], q, axis=1)                      # (N, q, k)
        shifted[:, np.arange(q), coordinates] += h
        shifted = shifted.reshape(N * q, k)
        f, A, B = step_jacobians(scenario, np.concatenate([states, shifted[:, :n]]),
                                 np.concatenate([controls, shifted[:, n:]]))
        jacobian = np.concatenate([A, B], axis=2)
        moved = jacobian[N:].reshape(N, q, n, k)[..., coordinates]         # (N, b, i, a)
        change = (moved - jacobian[:N, None][..., coordinates]) / h[:, :, None, None]
        second = change.transpose(0, 2, 3, 1)                              # (N, i, a, b)
        return f[:N], A[:N], B[:N], 0.5 * (second + second.transpose(0, 1, 3, 2))
    moves, columns = _pairs(q)  # b <= a: move along b, differentiate along a
    P = len(moves)
    shifted = np.repeat(z[:, None, :], P, axis=1)                          # (N, P, k)
    shifted[:, np.arange(P), coordinates[moves]] += h[:, moves]
    directions = np.zeros((P, k), complex)
    directions[np.arange(P), coordinates[columns]] = 1j * COMPLEX_STEP
    groups = column_groups(scenario)
    G = len(groups.directions)
    probes = np.concatenate([
        (z[:, None, :] + 1j * COMPLEX_STEP * groups.directions[None]).reshape(N * G, k),
        (shifted + directions[None]).reshape(N * P, k)])
    out = batched_step(scenario, probes[:, :n], probes[:, n:])
    base = out[:N * G].reshape(N, G, n)
    jacobian = groups.jacobian(base)                                       # (N, n, k)
    moved = out[N * G:].imag.reshape(N, P, n) / COMPLEX_STEP               # (N, P, i)
    pairs = (moved - jacobian[:, :, coordinates[columns]].transpose(0, 2, 1)) / h[:, moves, None]
    second = np.empty((N, n, q, q))
    second[:, :, columns, moves] = pairs.transpose(0, 2, 1)
    second[:, :, moves, columns] = pairs.transpose(0, 2, 1)
    return base.real[:, 0], jacobian[:, :, :n], jacobian[:, :, n:], second


@functools.lru_cache(maxsize=16)
def _pairs(q: int) -> tuple[np.ndarray, np.ndarray]:
    """np.triu_indices(q), made once (it costs tens of microseconds a call)."""
    return np.triu_indices(q)


def weighted_step_hessians(second: np.ndarray, weights: np.ndarray, coordinates: np.ndarray,
                           size: int) -> np.ndarray:
    """sum_i w_i d2 f_i / dz2 over z = (x, u) at N points: the dynamics' curvature
    weighted by the costates, the term Gauss-Newton leaves out of an SQP Hessian.

    Args:
        second (N, n, q, q): step_derivatives' second derivatives over
            ``coordinates`` (curvature_coordinates: elsewhere they are zero).
        weights: (N, n); size: k = n + m, the length of z.
    Returns:
        (N, k, k), symmetric, zero outside the coordinates' rows and columns.
    """
    out = np.zeros((len(weights), size, size))
    if len(coordinates):
        out[:, coordinates[:, None], coordinates[None, :]] = np.einsum(
            "siab,si->sab", second, weights)
    return out


def _autodiff_step_jacobians(scenario: Scenario, states: np.ndarray, controls: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """step_jacobians by AutoDiffXd, one sample at a time (a step without complex numbers)."""
    n = states.shape[1]
    f = np.empty(states.shape)
    jacobian = np.empty((len(states), n, n + controls.shape[1]))
    for k, z in enumerate(np.concatenate([states, controls], axis=1)):
        ad = InitializeAutoDiff(z)[:, 0]
        out = np.asarray(scenario.model.step(ad[:n], ad[n:], scenario.parameters, scenario.dt))
        f[k], jacobian[k] = ExtractValue(out)[:, 0], ExtractGradient(out)
    return f, jacobian[:, :, :n], jacobian[:, :, n:]


def convexified(hessians: np.ndarray) -> np.ndarray:
    """Each symmetric (k, k) block with its negative eigenvalues set to zero."""
    values, vectors = np.linalg.eigh(hessians)
    return np.einsum("nij,nj,nkj->nik", vectors, np.maximum(values, 0.0), vectors)

