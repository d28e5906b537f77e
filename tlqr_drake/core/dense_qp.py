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
#: A fixed bound's multiplier this far (relative to the gradient) on the wrong
#: side releases it.
DUAL_TOLERANCE = 1e-9
#: Held bounds from which they are fixed first: below, DAQP's warm start costs
#: less than the reduction's own Python (captured QPs of converged MPC steps:
#: the car, 30 held of 68, 1.7x slower fixed; the three cars, 100 of 204, 2.4x faster).
FIX_AT = 64
#: Solves of the QP with the warm start's bounds fixed, each releasing those
#: whose multipliers have the wrong sign, before DAQP solves the whole QP.
FIXING_ROUNDS = 3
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

    When the warm start holds at least FIX_AT bounds, they are first kept
    fixed: DAQP pays a factorization update for every constraint it starts
    with, and with half the controls on a bound (the three cars: about 100 of
    204) the QP in the free controls alone is several times cheaper. Its
    solution is the QP's when the fixed bounds' multipliers have the signs of
    their sides; otherwise those are released and the smaller QP solved again,
    up to FIXING_ROUNDS times, before DAQP solves the whole QP from the last
    active set.

    Raises:
        QpNotSolved: DAQP's exit flag was not optimal; the message names it.
    """
    n = len(qp.g)
    start = guess if guess is not None else tight_at(qp, np.zeros(n), HOLDS)
    held = np.where((start.bounds < 0) & np.isfinite(qp.lower), -1,
                    np.where((start.bounds > 0) & np.isfinite(qp.upper), 1, 0))
    iterations, active = 0, start
    for _ in range(FIXING_ROUNDS if (held != 0).sum() >= FIX_AT else 0):
        fixed = held != 0
        if fixed.all():
            break
        try:
            x, active, count, wrong = _solve_fixing(qp, held, active, max_iter)
        except QpNotSolved:  # the fixed bounds leave the rows no room: solve it whole
            break
        iterations += count
        if not wrong.any():
            return QpSolution(x, active, iterations)
        held[wrong] = 0
    solution = _solve_with_rows(qp, active, max_iter)[0]
    return QpSolution(solution.x, solution.active, iterations + solution.iterations)


def _solve_fixing(qp: DenseQp, held: np.ndarray, start: ActiveSet, max_iter: int
                  ) -> tuple[np.ndarray, ActiveSet, int, np.ndarray]:
    """The QP with the ``held`` bounds fixed (-1 lower, +1 upper): x, its active set,
    DAQP's iterations, and which held bounds have a multiplier on the wrong side."""
    n = len(qp.g)
    fixed, free = held != 0, held == 0
    x = np.zeros(n)
    x[fixed] = np.where(held[fixed] < 0, qp.lower[fixed], qp.upper[fixed])
    moved = qp.C[:, fixed] @ x[fixed]
    reduced = DenseQp(qp.H[np.ix_(free, free)],
                      qp.g[free] + qp.H[np.ix_(free, fixed)] @ x[fixed],
                      qp.lower[free], qp.upper[free], qp.C[:, free],
                      qp.c_lower - moved, qp.c_upper - moved)
    part, row_multipliers = _solve_with_rows(
        reduced, ActiveSet(start.bounds[free], start.rows), max_iter)
    x[free] = part.x
    # Stationarity, H x + g + C'y + lambda = 0, gives the fixed bounds' multipliers.
    multipliers = -(qp.H[fixed] @ x + qp.g[fixed] + qp.C[:, fixed].T @ row_multipliers)
    wrong = np.zeros(n, bool)
    wrong[fixed] = held[fixed] * multipliers < -DUAL_TOLERANCE * (1.0 + np.abs(qp.g).max())
    bounds = held.copy()
    bounds[free] = part.active.bounds
    bounds[wrong] = 0
    return x, ActiveSet(bounds, part.active.rows), part.iterations, wrong


def _solve_with_rows(qp: DenseQp, start: ActiveSet, max_iter: int
                     ) -> tuple[QpSolution, np.ndarray]:
    """DAQP with rows entering only as they are needed, and the rows' multipliers.

    First the rows of the warm start, then each row the solution violates,
    until none is (most rate limits never bind, and every row DAQP holds
    costs it a dense product per solve); each round starts from the active
    set the last one ended with. A solution of the kept rows that meets the
    others is the QP's.
    """
    n = len(qp.g)
    above = qp.c_upper + PRIMAL_TOLERANCE * (1.0 + np.abs(qp.c_upper))  # inf stays inf
    below = qp.c_lower - PRIMAL_TOLERANCE * (1.0 + np.abs(qp.c_lower))
    is_kept = start.rows != 0
    iterations = 0
    while True:
        kept = np.flatnonzero(is_kept)
        x, multipliers, count = _solve_rows(qp, start, kept, max_iter)
        iterations += count
        row_multipliers = np.zeros(len(qp.C))
        row_multipliers[kept] = multipliers[n:]
        signs = np.sign(multipliers).astype(int)
        start = ActiveSet(signs[:n], np.sign(row_multipliers).astype(int))
        Cx = qp.C @ x
        # Rows DAQP held meet its own tolerance; only a new row can end the loop's work.
        violated = ((Cx > above) | (Cx < below)) & ~is_kept
        if not violated.any():
            return QpSolution(x, start, iterations), row_multipliers
        is_kept |= violated


def _solve_rows(qp: DenseQp, start: ActiveSet, kept: np.ndarray, max_iter: int
                ) -> tuple[np.ndarray, np.ndarray, int]:
    """DAQP on the bounds and the ``kept`` rows: x, the multipliers, iterations."""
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
    return np.asarray(x), np.asarray(info["lam"], dtype=float), int(info["iterations"])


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
