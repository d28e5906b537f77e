"""The dense convex QP of a condensed SQP step, solved by DAQP (a dual active-set solver).

    minimize 0.5 x'Hx + g'x  subject to  lower <= x <= upper,  c_lower <= C x <= c_upper

The SQP's condensed subproblems are small (tens to a few hundred controls),
strictly convex, and change little from one iteration, or one MPC step, to the
next, so the set of active constraints usually carries over. DAQP (Arnström,
Bemporad and Axehill) takes that set as its warm start and needs one or two
active-set changes where a cold start takes tens; it treats the bounds as simple
bounds, so their rows cost nothing in its factorizations.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

#: DAQP's iteration limit (active-set changes) unless the caller gives one.
DEFAULT_MAX_ITER = 1000
#: Constraint violation DAQP accepts (its default, 1e-6, is coarser than the
#: SQP's tolerance on the cost).
PRIMAL_TOLERANCE = 1e-10
#: DAQP's infinity: a bound beyond it is absent.
INFINITY = 1e30
#: DAQP's constraint flags (its ``sense``): active, and at the lower side.
ACTIVE, LOWER = 1, 2
#: DAQP's exit flag of an optimal solution.
OPTIMAL = 1


@dataclass
class DenseQp:
    """One QP's data: ``C`` is (rows, n); infinite bounds are absent sides.

    ``exact_hessian``: H is the SQP objective's own Hessian (a Newton step),
    not the Gauss-Newton model.
    """

    H: np.ndarray
    g: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    C: np.ndarray
    c_lower: np.ndarray
    c_upper: np.ndarray
    exact_hessian: bool = False


@dataclass(frozen=True)
class ActiveSet:
    """Which side of each bound and row holds: -1 lower, +1 upper, 0 neither."""

    bounds: np.ndarray
    rows: np.ndarray


@dataclass(frozen=True)
class QpSolution:
    x: np.ndarray
    active: ActiveSet
    iterations: int


class QpNotSolved(RuntimeError):
    """DAQP stopped without an optimum (iteration limit, cycling, infeasible)."""


def solve(qp: DenseQp, guess: ActiveSet | None = None,
          max_iter: int = DEFAULT_MAX_ITER) -> QpSolution:
    """The QP's minimizer, warm started from ``guess`` (else from the constraints
    that hold at x = 0, which for an SQP step are those holding at the iterate).
    Each round of rows starts from the active set the last round ended with.

    The rows enter DAQP only as they are needed: first those of the warm
    start, then each row the solution violates, until none is (most rate
    limits never bind, and every row DAQP holds costs it a dense product per
    solve). A solution of the kept rows that meets the others is the QP's.

    Raises:
        QpNotSolved: DAQP's exit flag was not optimal; the message names it.
    """
    n = len(qp.g)
    start = guess if guess is not None else tight_at(qp, np.zeros(n), HOLDS)
    above = qp.c_upper + PRIMAL_TOLERANCE * (1.0 + np.abs(qp.c_upper))  # inf stays inf
    below = qp.c_lower - PRIMAL_TOLERANCE * (1.0 + np.abs(qp.c_lower))
    is_kept = start.rows != 0
    iterations = 0
    while True:
        kept = np.flatnonzero(is_kept)
        x, multipliers, count = _solve_rows(qp, start, kept, max_iter)
        iterations += count
        rows = np.zeros(len(qp.C), int)
        rows[kept] = multipliers[n:]
        start = ActiveSet(multipliers[:n], rows)  # a next round starts where this one ended
        Cx = qp.C @ x
        # Rows DAQP held meet its own tolerance; only a new row can end the loop's work.
        violated = ((Cx > above) | (Cx < below)) & ~is_kept
        if not violated.any():
            break
        is_kept |= violated
    return QpSolution(x, start, iterations)


def _solve_rows(qp: DenseQp, start: ActiveSet, kept: np.ndarray, max_iter: int
                ) -> tuple[np.ndarray, np.ndarray, int]:
    """DAQP on the bounds and the ``kept`` rows: x, the multipliers' signs, iterations."""
    upper = np.minimum(np.concatenate([qp.upper, qp.c_upper[kept]]), INFINITY)
    lower = np.maximum(np.concatenate([qp.lower, qp.c_lower[kept]]), -INFINITY)
    side = np.concatenate([start.bounds, start.rows[kept]])
    sense = np.where(side < 0, ACTIVE | LOWER, np.where(side > 0, ACTIVE, 0)).astype(np.int32)
    # A side that is absent cannot hold: DAQP must not start with it active.
    sense[((side > 0) & (upper >= INFINITY)) | ((side < 0) & (lower <= -INFINITY))] = 0
    C = qp.C[kept]
    x, exitflag, info = _daqp(qp, C, upper, lower, sense, max_iter)
    if exitflag != OPTIMAL and sense.any():
        # A guessed set DAQP cannot start from (dependent rows: a rate limit
        # between two controls held at their bounds): start it cold instead.
        x, exitflag, info = _daqp(qp, C, upper, lower, np.zeros_like(sense), max_iter)
    if exitflag != OPTIMAL:
        raise QpNotSolved(f"DAQP exit flag {exitflag} after {info['iterations']} iterations"
                          f" ({EXIT_FLAGS.get(exitflag, 'unknown')})")
    return (np.asarray(x), np.sign(np.asarray(info["lam"])).astype(int),
            int(info["iterations"]))


def _daqp(qp: DenseQp, C: np.ndarray, upper: np.ndarray, lower: np.ndarray,
          sense: np.ndarray, max_iter: int):
    x, _, exitflag, info = daqp.solve(np.ascontiguousarray(qp.H), np.ascontiguousarray(qp.g),
                                      np.ascontiguousarray(C), upper, lower, sense.copy(),
                                      primal_tol=PRIMAL_TOLERANCE, iter_limit=max_iter)
    return x, exitflag, info


#: DAQP's exit flags other than optimal, by value.
EXIT_FLAGS = {2: "soft optimum", -1: "infeasible", -2: "cycling", -3: "unbounded",
              -4: "iteration limit", -5: "not convex", -6: "initial active set overdetermined"}


#: Relative tolerance at which a bound or row counts as holding.
HOLDS = 1e-9


def tight_at(qp: DenseQp, x: np.ndarray, tolerance: float) -> ActiveSet:
    """The constraints that hold with equality at x (relative ``tolerance``)."""
    def side(value, lower, upper):
        out = np.zeros(len(lower), int)
        out[np.isfinite(upper) & (np.abs(upper - value) <= tolerance * (1.0 + np.abs(upper)))] = 1
        out[np.isfinite(lower) & (np.abs(lower - value) <= tolerance * (1.0 + np.abs(lower)))] = -1
        return out
    return ActiveSet(side(x, qp.lower, qp.upper), side(qp.C @ x, qp.c_lower, qp.c_upper))
