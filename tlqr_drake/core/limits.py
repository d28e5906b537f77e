"""The paper's Constrain(): control bounds and per-step rate limits, before noise."""

from __future__ import annotations

import numpy as np
from numba import njit


def constrain(u: np.ndarray, previous: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              rate_limit: np.ndarray | None) -> np.ndarray:
    """Clip u to [lower, upper] and to |u - previous| <= rate_limit."""
    if rate_limit is not None:
        lower = np.maximum(lower, previous - rate_limit)
        upper = np.minimum(upper, previous + rate_limit)
    return np.minimum(np.maximum(u, lower), upper)  # np.clip's result, at a third of its cost


def constrain_sequence(controls: np.ndarray, previous: np.ndarray, lower: np.ndarray,
                       upper: np.ndarray, rate_limit: np.ndarray | None) -> np.ndarray:
    """Constrain a plan's controls (H, ..., m) step by step from ``previous``.

    Solvers meet bounds only to their tolerance (1e-8 here); projecting the
    plan makes it exactly what the tracking controller would apply. The SQP
    projects every line-search trial, so this runs several times a replan:
    the step-by-step recursion is compiled (``_constrain_steps``), bit for bit
    ``constrain`` applied step after step.
    """
    controls = np.asarray(controls, dtype=np.float64)
    if rate_limit is None or len(controls) == 0:
        return constrain(controls, previous, lower, upper, None)
    shape = controls.shape
    flat = _kernel_vector(controls, shape).reshape(shape[0], -1)
    out = np.empty_like(flat)
    bounds = (_kernel_vector(a, shape[-1:] if np.ndim(a) <= 1 else shape[1:])
              for a in (lower, upper, rate_limit))
    _constrain_steps(flat, _kernel_vector(previous, shape[1:]), *bounds, out)
    return out.reshape(shape)


def _kernel_vector(a, shape: tuple) -> np.ndarray:
    """``a`` broadcast to ``shape`` as a flat, writable, C-ordered float64 array (the
    kernel's one specialization); no copy where it is one already."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape != shape or not (a.flags.c_contiguous and a.flags.writeable):
        a = np.broadcast_to(a, shape).astype(np.float64)
    return a.reshape(-1)


@njit(cache=True)
def _constrain_steps(controls: np.ndarray, previous: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, rate: np.ndarray, out: np.ndarray) -> None:
    """out[t] = constrain(controls[t], out[t - 1], ...) for t = 0..H-1 (out[-1]: previous),
    each entry clipped as numpy's maximum and minimum would (NaN propagates; ties
    give the second argument, so signed zeros come out as ``constrain``'s).

    Entries are flattened in C order; a bound with fewer entries than a step
    (one per input, shared by the agents) repeats along it.
    """
    H, k = controls.shape
    for t in range(H):
        for i in range(k):
            before = previous[i] if t == 0 else out[t - 1, i]
            lo = scalar_maximum(lower[i % lower.size], before - rate[i % rate.size])
            up = scalar_minimum(upper[i % upper.size], before + rate[i % rate.size])
            out[t, i] = scalar_minimum(scalar_maximum(controls[t, i], lo), up)


@njit(cache=True)
def scalar_maximum(a: float, b: float) -> float:
    """np.maximum on two floats, bit for bit: NaN propagates, b where a == b (-0.0, 0.0)."""
    return a if (a > b or a != a) else b


@njit(cache=True)
def scalar_minimum(a: float, b: float) -> float:
    """np.minimum on two floats, bit for bit: NaN propagates, b where a == b."""
    return a if (a < b or a != a) else b
