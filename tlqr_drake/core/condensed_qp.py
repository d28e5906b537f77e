"""The SQP subproblem of one horizon condensed onto the controls, for the dense QP solver.

Each SQP iterate is a rollout, so it satisfies the dynamics; to first order a
control step du moves the states by dx = G du, with G built forward from the
stage Jacobians (dx_{t+1} = A_t dx_t + B_t du_t, dx_0 = 0). Substituting it
leaves a dense QP in the controls alone: its Hessian G' P G sums stage blocks
over (x_t, u_t), the cost's own plus, for Newton steps, the dynamics' curvature
weighted by the costates (Gauss-Newton leaves that out); its constraints are the
control bounds and any row over states and controls (the rate limits; a state
bound becomes a row through G). The horizon's costs and constraints are read
from the nonlinear program (NLP): on the first solve all of them, then what
the planner sets for each solve (the NLP's ``per_solve``), so the bounds set
for a solve are seen; a quadratic cost that couples two steps is condensed
whole, through the sensitivities of its variables.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg.lapack as lapack
import scipy.sparse as sparse
from numba import njit
from pydrake.solvers import LinearCost, QuadraticCost

from tlqr_drake.core import dense_qp, recursions
from tlqr_drake.core.dense_qp import DenseQp
from tlqr_drake.core.batched_penalties import penalty_derivatives, penalty_values
from tlqr_drake.core.jacobians import (convexified, curvature_coordinates, step_derivatives,
                                       step_jacobians, weighted_step_hessians)
from tlqr_drake.core.scenario import Scenario

#: Description prefixes of the NLP's penalty costs and dynamics constraints.
PENALTY_PREFIX = "penalties"
DYNAMICS_PREFIX = "dynamics"


class CondensedQp:
    """The QP of one horizon in the controls, built once from that horizon's NLP.

    Args:
        scenario: the validated scenario.
        nlp: the planner's program of this horizon (``x``, ``u``, ``prog``),
            whose decision variables are its x then its u.
    """

    def __init__(self, scenario: Scenario, nlp):
        self.scenario = scenario
        prog = nlp.prog
        H, M, n = nlp.x.shape
        H -= 1
        m = nlp.u.shape[2]
        self.H, self.M, self.n, self.m = H, M, n, m
        self.num_x, self.num_u = (H + 1) * M * n, H * M * m
        order = prog.FindDecisionVariableIndices(np.concatenate([nlp.x.ravel(), nlp.u.ravel()]))
        if list(order) != list(range(self.num_x + self.num_u)):
            raise ValueError("the NLP's decision variables must be its x then its u")
        index = prog.FindDecisionVariableIndices
        self.quadratic, self.linear, self.penalty_steps = [], [], []
        for binding in prog.GetAllCosts():
            evaluator, name = binding.evaluator(), binding.evaluator().get_description()
            where = np.array(index(binding.variables()))
            if isinstance(evaluator, QuadraticCost):
                self.quadratic.append((evaluator, where, self._stage_groups(where), name))
            elif isinstance(evaluator, LinearCost):
                self.linear.append((evaluator, where))
            elif name.startswith(PENALTY_PREFIX):
                self.penalty_steps.append(step_of(name))
            else:
                raise ValueError(f"solvers: cost {name!r} is neither quadratic nor a "
                                 "penalty; the QP solvers cannot model it")
        self.penalty_steps.sort()
        self.boxes = [(b.evaluator(), np.array(index(b.variables())),
                       b.evaluator().get_description())
                      for b in prog.bounding_box_constraints()
                      if not b.evaluator().get_description().startswith(DYNAMICS_PREFIX)]
        self.rows = [(b.evaluator(), np.array(index(b.variables())),
                      b.evaluator().get_description())
                     for b in (list(prog.linear_constraints())
                               + list(prog.linear_equality_constraints()))
                     if not b.evaluator().get_description().startswith(DYNAMICS_PREFIX)]
        #: descriptions of the terms and bounds each solve may change (read every time)
        self._per_solve = frozenset(nlp.per_solve)
        self._read: dict[tuple[str, int], tuple] = {}  # what was read, by kind and index
        for binding in prog.generic_constraints():
            name = binding.evaluator().get_description()
            if not name.startswith(DYNAMICS_PREFIX):
                raise ValueError(f"solvers: constraint {name!r} is not linear; "
                                 "the QP solvers cannot model it")
        self._blocks_of: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._rows_of: dict[int, np.ndarray] = {}
        self._kept: np.ndarray | None = None  # rows kept in the QP, set by _row_matrices
        self._curved: np.ndarray | None = None  # curvature_coordinates, found on first use

    def _stage_groups(self, where: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """Per step t: the term's positions that are x_t or u_t, and their place in (x_t, u_t)."""
        Mn, Mm = self.M * self.n, self.M * self.m
        is_x = where < self.num_x
        stage = np.where(is_x, where // Mn, (where - self.num_x) // Mm)
        offset = np.where(is_x, where % Mn, Mn + (where - self.num_x) % Mm)
        return [(int(t), np.flatnonzero(stage == t), offset[stage == t])
                for t in np.unique(stage)]

    def begin(self) -> None:
        """Read the NLP's costs and bounds as they are set for this solve.

        Terms and bounds outside the NLP's ``per_solve`` are read on the first
        solve and kept (a horizon's dense Q took tens of microseconds to read
        and compare every solve). A term whose coefficients did not change
        since the last solve keeps its stage blocks (the cost-to-go terminal's
        change).
        """
        self.terms, self.coupled = [], []
        exact = convex = None
        for k, (evaluator, where, groups, name) in enumerate(self.quadratic):
            Q, b, c = self._current(("cost", k), name,
                                    lambda e=evaluator: (e.Q(), e.b(), e.c()))
            cached = self._blocks_of.get(k)
            if cached is None or (cached[0] is not Q and not np.array_equal(cached[0], Q)):
                self._blocks_of[k] = (Q, *self._term_blocks(Q, evaluator.is_convex(), groups),
                                      _SparseRows(Q))
            _, term_exact, term_convex, rows = self._blocks_of[k]
            self.terms.append((rows, b, c, where))
            if term_exact is None:  # couples steps: condensed as a whole
                self.coupled.append((where, Q, Q if evaluator.is_convex() else _psd_part(Q)))
                continue
            exact = term_exact if exact is None else exact + term_exact
            convex = term_convex if convex is None else convex + term_convex
        self.blocks = exact if exact is not None else self._zero_blocks()
        self.convex_blocks = convex if convex is not None else self.blocks
        self.linear_terms = [(evaluator.a(), evaluator.b(), where)
                             for evaluator, where in self.linear]
        self._read_constraints()

    def _current(self, key: tuple[str, int], name: str, read):
        """``read()``'s value: read now if ``name`` is set per solve or never read yet."""
        if key not in self._read or name in self._per_solve:
            self._read[key] = read()
        return self._read[key]

    def _zero_blocks(self) -> np.ndarray:
        W = self.M * (self.n + self.m)
        return np.zeros((self.H + 1, W, W))

    def _term_blocks(self, Q: np.ndarray, convex: bool, groups
                     ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """A quadratic term's Hessian as stage blocks over (x_t, u_t), and its PSD part's;
        (None, None) for a term that couples different steps (a smoothness cost on
        u_t - u_{t-1}, a terminal over (x_T, u_{T-1})), which is condensed whole."""
        exact = self._zero_blocks()
        covered = 0.0
        for t, positions, offset in groups:
            exact[t][np.ix_(offset, offset)] += Q[np.ix_(positions, positions)]
            covered += np.abs(Q[np.ix_(positions, positions)]).sum()
        if covered < np.abs(Q).sum() * (1 - 1e-12):
            return None, None
        if convex:
            return exact, exact
        model = _psd_part(Q)
        blocks = self._zero_blocks()
        for t, positions, offset in groups:
            blocks[t][np.ix_(offset, offset)] += model[np.ix_(positions, positions)]
        return exact, blocks

    def _gradient(self, z: np.ndarray) -> np.ndarray:
        gradient = np.zeros(len(z))
        for Q, b, _, where in self.terms:
            gradient[where] += Q.times(z[where]) + b
        for a, _, where in self.linear_terms:
            gradient[where] += a
        return gradient

    def _read_constraints(self) -> None:
        """Control boxes as bounds; every other bound or linear constraint as rows over z.

        The rows' matrices are rebuilt only when a linear constraint's matrix
        changed; their bounds are read every solve.
        """
        lower, upper = np.full(self.num_u, -np.inf), np.full(self.num_u, np.inf)
        row_lower, row_upper = [], []
        for k, (evaluator, where, name) in enumerate(self.boxes):
            lo, up = self._current(("box", k), name,
                                   lambda e=evaluator: (e.lower_bound(), e.upper_bound()))
            on_u = where >= self.num_x
            u = where[on_u] - self.num_x   # distinct within one box
            lower[u] = np.maximum(lower[u], lo[on_u])
            upper[u] = np.minimum(upper[u], up[on_u])
            row_lower.append(lo[~on_u]), row_upper.append(up[~on_u])
        changed = self._kept is None  # first solve: build them
        for k, (evaluator, where, name) in enumerate(self.rows):
            dense, lo, up = self._current(
                ("row", k), name,
                lambda e=evaluator: (e.GetDenseA(), e.lower_bound(), e.upper_bound()))
            if k not in self._rows_of or (self._rows_of[k] is not dense
                                          and not np.array_equal(self._rows_of[k], dense)):
                self._rows_of[k], changed = dense, True
            row_lower.append(lo), row_upper.append(up)
        if changed:
            self._row_matrices()
        self.lower, self.upper = lower, upper
        self.row_lower = np.concatenate(row_lower)[self._kept]
        self.row_upper = np.concatenate(row_upper)[self._kept]

    def _row_matrices(self) -> None:
        """The rows' x and u parts, without the rows over x_0 alone (dx_0 = 0)."""
        size = self.num_x + self.num_u
        matrices = []
        for evaluator, where, _ in self.boxes:
            x = where[where < self.num_x]
            matrices.append(sparse.csr_matrix((np.ones(len(x)), (np.arange(len(x)), x)),
                                              shape=(len(x), size)))
        for k, (evaluator, where, _) in enumerate(self.rows):
            A = sparse.coo_matrix(self._rows_of[k])
            matrices.append(sparse.csr_matrix((A.data, (A.row, where[A.col])),
                                              shape=(A.shape[0], size)))
        rows = sparse.vstack(matrices).tocsr() if matrices else sparse.csr_matrix((0, size))
        later_x = np.asarray(abs(rows[:, self.M * self.n:self.num_x]).sum(axis=1)).ravel() > 0
        on_u = np.asarray(abs(rows[:, self.num_x:]).sum(axis=1)).ravel() > 0
        self._kept = later_x | on_u
        self.row_touches_later_x = later_x[self._kept]
        self.row_x = rows[self._kept][:, :self.num_x].tocsr()
        self.row_u = rows[self._kept][:, self.num_x:].toarray()  # dense: the QP's own rows

    def objective(self, states: np.ndarray, controls: np.ndarray) -> float:
        """The NLP's objective at a trajectory (read by ``begin``)."""
        z = np.concatenate([states.ravel(), controls.ravel()])
        total = 0.0
        for Q, b, c, where in self.terms:
            zq = z[where]
            total += 0.5 * zq @ Q.times(zq) + b @ zq + c
        for a, b, where in self.linear_terms:
            total += a @ z[where] + b
        if self.penalty_steps:
            total += float(np.sum(penalty_values(self.scenario, states[self.penalty_steps])))
        return float(total)

    def subproblem(self, states: np.ndarray, controls: np.ndarray,
                   exact_hessian: bool = True) -> DenseQp:
        """The QP in the control step du about a rolled-out iterate (states, controls).

        With ``exact_hessian`` the QP's Hessian is the objective's own (Newton's
        step): each stage adds the dynamics' curvature weighted by its costate
        and the penalties' and costs' full Hessians. Where that Hessian is not
        positive definite (far from a minimum), or without ``exact_hessian``,
        it is the Gauss-Newton model: the costs' convex parts through the
        linearized dynamics. (Each stage's exact block made positive semidefinite
        instead was tried there: the quadrotor's warm steps took 6.2 QPs instead
        of 7.0, but the three cars' MPC-SH replans 16.2 instead of 4.7.)
        """
        H, M, n, m = self.H, self.M, self.n, self.m
        Mn, N = M * n, self.num_u
        points = states[:-1].reshape(-1, n), controls.reshape(-1, m)
        if exact_hessian:
            if self._curved is None:
                self._curved = curvature_coordinates(self.scenario, *points)
            _, A, B, second = step_derivatives(self.scenario, *points, self._curved)
        else:
            _, A, B = step_jacobians(self.scenario, *points)
        # C order for the compiled recursions (the probes leave them strided).
        A = np.ascontiguousarray(A).reshape(H, M, n, n)
        B = np.ascontiguousarray(B).reshape(H, M, n, m)
        G = recursions.sensitivities(A, B).reshape(H + 1, Mn, N)
        z = np.concatenate([states.ravel(), controls.ravel()])
        gradient = self._gradient(z)
        grad_x = gradient[:self.num_x].reshape(H + 1, Mn)
        penalty_hessians = None
        if self.penalty_steps:
            steps = self.penalty_steps
            _, pg, penalty_hessians = penalty_derivatives(self.scenario, states[steps])
            grad_x[steps] += pg
        flat = G.reshape(-1, N)
        g = flat.T @ grad_x.ravel() + gradient[self.num_x:]
        u = controls.ravel()
        rows = self.row_u
        if self.row_touches_later_x.any():
            rows = rows + self.row_x @ flat
        value = self.row_u @ u
        if self.row_x.nnz:
            value += self.row_x @ states.ravel()
        qp = DenseQp(None, g, self.lower - u, self.upper - u,
                     rows, self.row_lower - value, self.row_upper - value)
        if exact_hessian:
            blocks = self.blocks.copy()
            if penalty_hessians is not None:
                blocks[self.penalty_steps, :Mn, :Mn] += penalty_hessians
            blocks[:H] += self._dynamics_curvature(A, second, grad_x)
            qp.H = _held_convex(qp, self._condensed_hessian(A, B, G, blocks, exact=True))
            qp.exact_hessian = qp.H is not None
        if qp.H is None:
            blocks = self.convex_blocks.copy()
            if penalty_hessians is not None:
                blocks[self.penalty_steps, :Mn, :Mn] += convexified(penalty_hessians)
            qp.H = self._condensed_hessian(A, B, G, blocks, exact=False)
        return qp

    def _dynamics_curvature(self, A: np.ndarray, second: np.ndarray,
                            grad_x: np.ndarray) -> np.ndarray:
        """Stage blocks (H, W, W) of sum_i lambda_{t+1,i} d2 f_i(x_t, u_t), lambda the costates.

        The costate lambda_t = dJ/dx_t runs backward from the terminal state:
        lambda_t = grad_x_t + A_t' lambda_{t+1}. ``second``: step_derivatives'
        second derivatives at the horizon's points.
        """
        H, M, n, m = self.H, self.M, self.n, self.m
        Mn = M * n
        costate = recursions.costates(A, grad_x.reshape(H + 1, M, n))
        curvature = weighted_step_hessians(second, costate[1:].reshape(-1, n), self._curved,
                                           n + m).reshape(H, M, n + m, n + m)
        blocks = np.zeros((H, Mn + M * m, Mn + M * m))
        for j in range(M):  # agent j's (x, u) block: two ranges of the stage's (x_t, u_t)
            x_at, u_at = slice(j * n, (j + 1) * n), slice(Mn + j * m, Mn + (j + 1) * m)
            for rows, row_at in ((slice(None, n), x_at), (slice(n, None), u_at)):
                blocks[:, row_at, x_at] = curvature[:, j, rows, :n]
                blocks[:, row_at, u_at] = curvature[:, j, rows, n:]
        return blocks

    def _condensed_hessian(self, A: np.ndarray, B: np.ndarray, G: np.ndarray,
                           blocks: np.ndarray, exact: bool) -> np.ndarray:
        """sum_t [G_t; E_t]' P_t [G_t; E_t] for stage blocks P_t over (x_t, u_t)
        (``recursions.condensed_hessian``), plus S' Q S for each term that couples
        steps (S: its variables' sensitivities to the controls; Q's PSD part unless
        ``exact``).

        A, B: (H, M, n, n) and (H, M, n, m), each agent's own step Jacobians.
        """
        H, M, n = self.H, self.M, self.n
        N = self.num_u
        hessian = recursions.condensed_hessian(A, B, G.reshape(H + 1, M, n, N), blocks)
        flat = G.reshape(-1, N)
        for where, Q, convex in self.coupled:
            is_x = where < self.num_x
            S = np.zeros((len(where), N))
            S[is_x] = flat[where[is_x]]
            S[np.flatnonzero(~is_x), where[~is_x] - self.num_x] = 1.0
            hessian += S.T @ (Q if exact else convex) @ S
        return hessian if not self.coupled else 0.5 * (hessian + hessian.T)


#: Relative tolerance at which a bound or row counts as holding at the iterate.
HELD = 1e-9


def _held_convex(qp: DenseQp, hessian: np.ndarray) -> np.ndarray | None:
    """The exact Hessian made convex along the constraints that hold at the iterate, or
    None where it is not convex on the rest (far from a minimum: take Gauss-Newton).

    At a bound or row that holds now and stays active, the step has no
    component along it (du_i = 0, a'du = 0), so curvature added there changes
    neither the QP's step nor its multipliers; where the constraint is
    released, the added curvature only damps the step along it. A strict
    local minimum's Hessian is positive definite on what the active
    constraints leave free, so near one this keeps Newton's step exactly.
    """
    held = dense_qp.tight_at(qp, np.zeros(len(qp.g)), HELD)
    weight = 10.0 * (1.0 + np.abs(np.diag(hessian)).max())
    model = hessian.copy()
    model.flat[::len(model) + 1] += weight * (held.bounds != 0)
    rows = qp.C[held.rows != 0]
    if len(rows):
        model += weight * (rows.T @ rows) / np.maximum(1e-300, (rows * rows).sum(axis=1).max())
    _, info = lapack.dpotrf(model, lower=0, clean=0)
    return model if info == 0 else None


class _SparseRows:
    """A cost term's Q kept by its nonzeros, for Q z in the gradient and the objective.

    The programs' quadratic terms span the whole horizon (the car's stage
    costs: a 144 x 144 Q, the three cars' 432 x 432) but are diagonal or
    block diagonal; a dense product spent 20-50 us a call on zeros.
    """

    def __init__(self, Q: np.ndarray):
        rows, self.columns = np.nonzero(Q)
        self.values = Q[rows, self.columns]
        self.starts = np.searchsorted(rows, np.arange(len(Q) + 1))

    def times(self, z: np.ndarray) -> np.ndarray:
        """Q z."""
        return _sparse_times(self.starts, self.columns, self.values, z)


@njit(cache=True)
def _sparse_times(starts: np.ndarray, columns: np.ndarray, values: np.ndarray,
                  z: np.ndarray) -> np.ndarray:
    out = np.empty(len(starts) - 1)
    for i in range(len(out)):
        total = 0.0
        for k in range(starts[i], starts[i + 1]):
            total += values[k] * z[columns[k]]
        out[i] = total
    return out


def _psd_part(Q: np.ndarray) -> np.ndarray:
    values, vectors = np.linalg.eigh(0.5 * (Q + Q.T))
    return (vectors * np.maximum(values, 0.0)) @ vectors.T


def step_of(description: str) -> int:
    """The step k of a stage cost named like ``penalties[t=k]``."""
    try:
        return int(description.split("t=", 1)[1].split("]", 1)[0])
    except (IndexError, ValueError):
        raise ValueError(f"solvers: cost {description!r} does not name its step "
                         "(penalties[t=k])") from None
