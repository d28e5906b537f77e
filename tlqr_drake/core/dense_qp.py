"""A small dense convex QP solver: a guessed active set checked exactly, else an interior point.

    minimize 0.5 x'Hx + g'x  subject to  lower <= x <= upper,  c_lower <= C x <= c_upper

The SQP's condensed subproblems are small (tens to a few hundred controls) and
change little from one iteration, or one MPC step, to the next, so the set of
active constraints usually carries over. A guess is solved as an equality
constrained QP (one dense KKT solve) and accepted only if it is primal feasible
and its multipliers have the right signs: then it is the exact optimum. A
wrong guess is corrected by a primal active-set method from x = 0 when x = 0 is
feasible (it is for an SQP step from a feasible iterate): one constraint in or
out per KKT solve, so a few changes cost a few solves. If that takes too
long, a Mehrotra predictor-corrector interior point solves the QP from scratch
and its active set is polished the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg.lapack as lapack

#: Interior-point iterations unless the caller gives a limit.
DEFAULT_MAX_ITER = 60
#: Relative tolerance of feasibility, stationarity and complementarity.
DEFAULT_TOLERANCE = 1e-11
#: The interior point's tolerance before its active set is polished.
POLISH_TOLERANCE = 1e-7
#: Active-set corrections tried on the interior point's active set.
POLISH_UPDATES = 3
#: Residuals at which an interior point whose Newton system became singular stops.
ACCEPTABLE = 1e-8


@dataclass
class DenseQp:
    """One QP's data: ``C`` is (rows, n); infinite bounds are absent sides."""

    H: np.ndarray
    g: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    C: np.ndarray
    c_lower: np.ndarray
    c_upper: np.ndarray


@dataclass(frozen=True)
class ActiveSet:
    """Which side of each bound and row holds: -1 lower, +1 upper, 0 neither."""

    bounds: np.ndarray
    rows: np.ndarray


@dataclass(frozen=True)
class QpSolution:
    x: np.ndarray
    active: ActiveSet
    kkt_solves: int
    interior_iterations: int


class QpNotSolved(RuntimeError):
    """The interior point hit its iteration limit or met a singular system."""


def solve(qp: DenseQp, guess: ActiveSet | None = None, max_iter: int = DEFAULT_MAX_ITER,
          tolerance: float = DEFAULT_TOLERANCE) -> QpSolution:
    """The QP's minimizer, from a guessed active set where one is given.

    Tries, in order: the guess itself; a primal active-set method from x = 0
    where x = 0 is feasible (an SQP step from a feasible iterate), starting
    from the constraints that hold there; the interior point.

    Raises:
        QpNotSolved: the interior point did not converge in ``max_iter``.
    """
    solves = 0
    if guess is not None:
        solves += 1
        x, update = _check_active_set(qp, guess, tolerance)
        if update is None:
            return QpSolution(x, guess, solves, 0)
    zero = np.zeros(len(qp.g))
    if _feasible(qp, zero, tolerance):
        found = _primal_active_set(qp, zero, tight_at_zero(qp, tolerance),
                                   min(max_iter, PRIMAL_ITERATIONS), tolerance)
        if found is not None:
            x, active, count = found
            return QpSolution(x, active, solves + count, 0)
        solves += min(max_iter, PRIMAL_ITERATIONS)
    # The interior point only has to find the active set: to a loose
    # tolerance, then polished; to the full tolerance where polishing fails.
    iterations = 0
    for accuracy in (POLISH_TOLERANCE, tolerance):
        x, active, count = _interior_point(qp, max_iter, accuracy)
        iterations += count
        for _ in range(POLISH_UPDATES):
            solves += 1
            polished, update = _check_active_set(qp, active, tolerance)
            if update is None:
                return QpSolution(polished, active, solves, iterations)
            active = update
    return QpSolution(x, active, solves, iterations)


def _feasible(qp: DenseQp, x: np.ndarray, tolerance: float) -> bool:
    Cx = qp.C @ x
    return bool(np.all(x >= qp.lower - tolerance) and np.all(x <= qp.upper + tolerance)
                and np.all(Cx >= qp.c_lower - tolerance) and np.all(Cx <= qp.c_upper + tolerance))


def tight_at_zero(qp: DenseQp, tolerance: float) -> ActiveSet:
    """The constraints that hold with equality at x = 0."""
    def side(lower, upper):
        out = np.zeros(len(lower), int)
        out[np.isfinite(upper) & (np.abs(upper) <= tolerance * (1.0 + np.abs(upper)))] = 1
        out[np.isfinite(lower) & (np.abs(lower) <= tolerance * (1.0 + np.abs(lower)))] = -1
        return out
    return ActiveSet(side(qp.lower, qp.upper), side(qp.c_lower, qp.c_upper))


def _primal_active_set(qp: DenseQp, x: np.ndarray, working: ActiveSet, max_iter: int,
                       tolerance: float) -> tuple[np.ndarray, ActiveSet, int] | None:
    """The primal active-set method from a feasible x (Nocedal and Wright, Alg. 16.3).

    Each iteration solves the equality QP of the working set; a step that
    leaves the feasible set stops at the first constraint it meets, which
    joins the set; at a stationary point the constraint with the most
    wrong-signed multiplier leaves it. Returns None after ``max_iter`` solves.
    """
    C = qp.C
    scale = 1.0 + np.abs(qp.g).max(initial=0.0)
    for count in range(1, max_iter + 1):
        y, bound_mult, row_mult = _equality_qp(qp, working)
        if y is None:
            return None
        p = y - x
        if np.abs(p).max(initial=0.0) <= tolerance * (1.0 + np.abs(x).max(initial=0.0)):
            wrong_b = working.bounds * bound_mult
            wrong_r = working.rows * row_mult
            worst_b = int(np.argmin(wrong_b)) if len(wrong_b) else -1
            worst_r = int(np.argmin(wrong_r)) if len(wrong_r) else -1
            value_b = wrong_b[worst_b] if worst_b >= 0 else 0.0
            value_r = wrong_r[worst_r] if worst_r >= 0 else 0.0
            if min(value_b, value_r) >= -tolerance * scale:
                return y, working, count
            bounds, rows = working.bounds.copy(), working.rows.copy()
            if value_b <= value_r:
                bounds[worst_b] = 0
            else:
                rows[worst_r] = 0
            working, x = ActiveSet(bounds, rows), y
            continue
        # Ratio test over the constraints outside the working set.
        free_b, free_r = working.bounds == 0, working.rows == 0
        alpha, block = 1.0, None
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(free_b & (p > 0), (qp.upper - x) / p, np.inf)
            lo = np.where(free_b & (p < 0), (qp.lower - x) / p, np.inf)
            Cp, Cx = C @ p, C @ x
            rup = np.where(free_r & (Cp > 0), (qp.c_upper - Cx) / Cp, np.inf)
            rlo = np.where(free_r & (Cp < 0), (qp.c_lower - Cx) / Cp, np.inf)
        for kind, side, ratios in (("b", 1, up), ("b", -1, lo), ("r", 1, rup), ("r", -1, rlo)):
            if len(ratios) and ratios.min() < alpha:
                alpha, block = max(0.0, float(ratios.min())), (kind, side, int(np.argmin(ratios)))
        x = x + alpha * p
        if block is not None:
            kind, side, i = block
            bounds, rows = working.bounds.copy(), working.rows.copy()
            (bounds if kind == "b" else rows)[i] = side
            working = ActiveSet(bounds, rows)
    return None


#: Primal active-set iterations before the interior point takes over.
PRIMAL_ITERATIONS = 30


def _equality_qp(qp: DenseQp, active: ActiveSet):
    """The equality QP of an active set: its point and the bounds' and rows' multipliers.

    An active row whose variables are all held at bounds is implied by them
    (the car's rate limit between two steps at their bounds): it is left out
    of the solve, with multiplier zero. Returns (None, None, None) if singular.
    """
    H, g, C = qp.H, qp.g, qp.C
    fixed = active.bounds != 0
    free = ~fixed
    x = np.where(active.bounds > 0, qp.upper, np.where(active.bounds < 0, qp.lower, 0.0))
    on = np.flatnonzero(active.rows)
    if len(on):
        on = on[np.abs(C[np.ix_(on, free)]).max(axis=1, initial=0.0) > 0]
    A = C[on]
    target = np.where(active.rows[on] > 0, qp.c_upper[on], qp.c_lower[on])
    if not (np.all(np.isfinite(x[fixed])) and np.all(np.isfinite(target))):
        return None, None, None
    k = int(free.sum())
    kkt = np.zeros((k + len(on), k + len(on)))
    if fixed.any():
        free_at, fixed_at = np.flatnonzero(free), np.flatnonzero(fixed)
        rhs = np.concatenate([-(g[free_at] + H[free_at][:, fixed_at] @ x[fixed_at]),
                              target - A[:, fixed_at] @ x[fixed_at]])
        A_free = A[:, free_at]
        kkt[:k, :k] = H[free_at][:, free_at]
    else:
        rhs, A_free = np.concatenate([-g, target]), A
        kkt[:k, :k] = H
    kkt[:k, k:] = A_free.T
    kkt[k:, :k] = A_free
    try:
        solution = np.linalg.solve(kkt, rhs)
    except np.linalg.LinAlgError:
        return None, None, None
    if not np.all(np.isfinite(solution)):
        return None, None, None
    x[free] = solution[:k]
    row_multipliers = np.zeros(len(active.rows))
    row_multipliers[on] = solution[k:]
    bound_multipliers = np.where(fixed, -(H @ x + g + C.T @ row_multipliers), 0.0)
    return x, bound_multipliers, row_multipliers


def _check_active_set(qp: DenseQp, active: ActiveSet, tolerance: float
                      ) -> tuple[np.ndarray | None, ActiveSet | None]:
    """The equality QP's solution, and None if it is the optimum, else the next guess."""
    x, bound_multipliers, row_multipliers = _equality_qp(qp, active)
    if x is None:
        return None, _reset(qp)
    scale = 1.0 + np.abs(qp.g).max(initial=0.0)
    primal = tolerance * (1.0 + np.abs(x).max(initial=0.0))
    Cx = qp.C @ x
    bounds, rows = active.bounds.copy(), active.rows.copy()
    # Leave a constraint whose multiplier has the wrong sign; take up a violated one.
    bounds[bounds * bound_multipliers < -tolerance * scale] = 0
    rows[rows * row_multipliers < -tolerance * scale] = 0
    bounds[x > qp.upper + primal] = 1
    bounds[x < qp.lower - primal] = -1
    rows[Cx > qp.c_upper + primal] = 1
    rows[Cx < qp.c_lower - primal] = -1
    if np.array_equal(bounds, active.bounds) and np.array_equal(rows, active.rows):
        return x, None
    return x, ActiveSet(bounds, rows)


def _reset(qp: DenseQp) -> ActiveSet:
    return ActiveSet(np.zeros(len(qp.g), int), np.zeros(qp.C.shape[0], int))


def _interior_point(qp: DenseQp, max_iter: int, tolerance: float
                    ) -> tuple[np.ndarray, ActiveSet, int]:
    """Mehrotra's predictor-corrector on G x + s = h, s >= 0, with multipliers z >= 0.

    G stacks the finite sides: x <= upper, -x <= -lower, C x <= c_upper, -C x <= -c_lower;
    G'WG is formed as a diagonal plus C' W C, never as the stack.
    """
    # Multipliers of order one: the cost weights (thousands) otherwise double
    # the iterations from the standard start z = 1.
    scale = 1.0 / max(1.0, float(np.abs(qp.g).max(initial=0.0)))
    H, g, C = scale * qp.H, scale * qp.g, qp.C
    n, rows = len(g), C.shape[0]
    bu, bl = np.flatnonzero(np.isfinite(qp.upper)), np.flatnonzero(np.isfinite(qp.lower))
    ru, rl = np.flatnonzero(np.isfinite(qp.c_upper)), np.flatnonzero(np.isfinite(qp.c_lower))
    a, b, c = len(bu), len(bu) + len(bl), len(bu) + len(bl) + len(ru)
    h = np.concatenate([qp.upper[bu], -qp.lower[bl], qp.c_upper[ru], -qp.c_lower[rl]])
    m = len(h)
    if m == 0:
        return np.linalg.solve(H, -g), _reset(qp), 1

    def G(x):
        Cx = C @ x
        return np.concatenate([x[bu], -x[bl], Cx[ru], -Cx[rl]])

    def fold(v, sign):
        """Per variable and per row sums of the stacked sides' entries."""
        d, r = np.zeros(n), np.zeros(rows)
        d[bu] = v[:a]
        d[bl] += sign * v[a:b]
        r[ru] = v[b:c]
        r[rl] += sign * v[c:]
        return d, r

    def Gt(v):
        d, r = fold(v, -1.0)
        return d + C.T @ r

    # C' W C over the columns the rows touch (dense: the rows are few and short).
    touched = np.flatnonzero(np.abs(C).max(axis=0, initial=0.0) > 0)
    C_touched = C[:, touched]
    block = np.ix_(touched, touched)
    x, s, z = np.zeros(n), np.ones(m), np.ones(m)
    scale_d = 1.0 + np.abs(g).max()
    scale_p = 1.0 + np.abs(h).max()
    for iteration in range(0, max_iter + 1):
        r_d = H @ x + g + Gt(z)
        r_p = G(x) + s - h
        mu = s @ z / m
        # The duality gap s'z bounds how far the objective is from its optimum.
        gap_scale = 1.0 + abs(0.5 * x @ (H @ x) + g @ x)
        if (np.abs(r_d).max() <= tolerance * scale_d and np.abs(r_p).max() <= tolerance * scale_p
                and s @ z <= tolerance * gap_scale):
            break
        d, r = fold(z / s, 1.0)
        K = H.copy()
        K[block] += (C_touched.T * r) @ C_touched
        K[np.diag_indices(n)] += d
        factor, info = lapack.dpotrf(K, lower=0, clean=0)
        if info != 0:
            # Near the optimum z/s spans many decades; close enough is accepted.
            if (np.abs(r_d).max() <= ACCEPTABLE * scale_d
                    and np.abs(r_p).max() <= ACCEPTABLE * scale_p
                    and s @ z <= ACCEPTABLE * gap_scale):
                break
            raise QpNotSolved("the interior point's Newton system is singular") from None

        def direction(r_c):
            dx = lapack.dpotrs(factor, -r_d - Gt((z * r_p - r_c) / s), lower=0)[0]
            ds = -r_p - G(dx)
            return dx, ds, (-r_c - z * ds) / s

        dx, ds, dz = direction(s * z)
        if iteration == 0:
            # Mehrotra's start: the affine step's point, pushed into the interior.
            x, s, z = x + dx, np.maximum(1.0, np.abs(s + ds)), np.maximum(1.0, np.abs(z + dz))
            continue
        alpha = min(1.0, _step(s, ds), _step(z, dz))
        mu_affine = (s + alpha * ds) @ (z + alpha * dz) / m
        sigma = (mu_affine / mu) ** 3
        dx, ds, dz = direction(s * z + ds * dz - sigma * mu)
        alpha = min(1.0, 0.995 * min(_step(s, ds), _step(z, dz)))
        x, s, z = x + alpha * dx, s + alpha * ds, z + alpha * dz
    else:
        raise QpNotSolved(f"the interior point did not converge in {max_iter} iterations")
    side = z > s
    bounds = np.zeros(n, int)
    bounds[bu[side[:a]]] = 1
    bounds[bl[side[a:b]]] = -1
    row_side = np.zeros(rows, int)
    row_side[ru[side[b:c]]] = 1
    row_side[rl[side[c:]]] = -1
    return x, ActiveSet(bounds, row_side), iteration


def _step(v: np.ndarray, dv: np.ndarray) -> float:
    """The largest step in [0, inf) keeping v + step * dv >= 0 (inf if none limits)."""
    ratios = np.where(dv < 0, v / np.where(dv < 0, -dv, 1.0), np.inf)
    return float(ratios.min())
