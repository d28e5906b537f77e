"""The SQP subproblem of one horizon condensed onto the controls, for the dense QP solver.

Each SQP iterate is a rollout, so it satisfies the dynamics; to first order a
control step du moves the states by dx = G du, with G built forward from the
stage Jacobians (dx_{t+1} = A_t dx_t + B_t du_t, dx_0 = 0). Substituting it
leaves a dense QP in the controls alone: its Hessian G' P G sums the cost's
stage blocks (states, controls and their cross terms of each step), its
constraints are the control bounds and any row over states and controls (the
rate limits; a state bound becomes a row through G). The horizon's costs and
constraints are read from the nonlinear program (NLP) once per solve, so
bounds set for a solve and quadratic terms added to the NLP are seen; a cost
that couples two steps is refused.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from pydrake.solvers import LinearCost, QuadraticCost

from tlqr_drake.core.dense_qp import DenseQp
from tlqr_drake.core.jacobians import (convexified, penalty_derivatives, penalty_values,
                                       step_jacobians)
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
        self.boxes = [(b.evaluator(), np.array(index(b.variables())))
                      for b in prog.bounding_box_constraints()
                      if not b.evaluator().get_description().startswith(DYNAMICS_PREFIX)]
        self.rows = [(b.evaluator(), np.array(index(b.variables())))
                     for b in (list(prog.linear_constraints())
                               + list(prog.linear_equality_constraints()))
                     if not b.evaluator().get_description().startswith(DYNAMICS_PREFIX)]
        for binding in prog.generic_constraints():
            name = binding.evaluator().get_description()
            if not name.startswith(DYNAMICS_PREFIX):
                raise ValueError(f"solvers: constraint {name!r} is not linear; "
                                 "the QP solvers cannot model it")
        self._blocks_of: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._rows_of: dict[int, np.ndarray] = {}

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

        A term whose coefficients did not change since the last solve keeps
        its stage blocks (most terms never change; the cost-to-go terminal does).
        """
        self.terms = []
        blocks = np.zeros_like(self._blocks_of[0][1]) if self._blocks_of else None
        for k, (evaluator, where, groups, name) in enumerate(self.quadratic):
            Q, b, c = evaluator.Q(), evaluator.b(), evaluator.c()
            self.terms.append((Q, b, c, where))
            cached = self._blocks_of.get(k)
            if cached is None or not np.array_equal(cached[0], Q):
                self._blocks_of[k] = (Q, self._term_blocks(Q, evaluator.is_convex(), groups,
                                                           name))
            blocks = self._blocks_of[k][1] if blocks is None else blocks + self._blocks_of[k][1]
        self.blocks = blocks if blocks is not None else self._zero_blocks()
        self.linear_terms = [(evaluator.a(), evaluator.b(), where)
                             for evaluator, where in self.linear]
        self._read_constraints()

    def _zero_blocks(self) -> np.ndarray:
        W = self.M * (self.n + self.m)
        return np.zeros((self.H + 1, W, W))

    def _term_blocks(self, Q: np.ndarray, convex: bool, groups, name: str) -> np.ndarray:
        """A quadratic term's Hessian as stage blocks over (x_t, u_t); PSD part if not convex."""
        blocks = self._zero_blocks()
        model = Q if convex else _psd_part(Q)
        covered = 0.0
        for t, positions, offset in groups:
            blocks[t][np.ix_(offset, offset)] += model[np.ix_(positions, positions)]
            covered += np.abs(Q[np.ix_(positions, positions)]).sum()
        if covered < np.abs(Q).sum() * (1 - 1e-12):
            raise ValueError(f"solvers: cost {name!r} couples different steps; the "
                             "condensed QP needs costs of one step's states and controls")
        return blocks

    def _gradient(self, z: np.ndarray) -> np.ndarray:
        gradient = np.zeros(len(z))
        for Q, b, _, where in self.terms:
            gradient[where] += Q @ z[where] + b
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
        for evaluator, where in self.boxes:
            lo, up = evaluator.lower_bound(), evaluator.upper_bound()
            on_u = where >= self.num_x
            np.maximum.at(lower, where[on_u] - self.num_x, lo[on_u])
            np.minimum.at(upper, where[on_u] - self.num_x, up[on_u])
            row_lower.append(lo[~on_u]), row_upper.append(up[~on_u])
        changed = not self._rows_of
        for k, (evaluator, where) in enumerate(self.rows):
            dense = evaluator.GetDenseA()
            if k not in self._rows_of or not np.array_equal(self._rows_of[k], dense):
                self._rows_of[k], changed = dense, True
            row_lower.append(evaluator.lower_bound()), row_upper.append(evaluator.upper_bound())
        if changed:
            self._row_matrices()
        self.lower, self.upper = lower, upper
        self.row_lower = np.concatenate(row_lower)[self._kept]
        self.row_upper = np.concatenate(row_upper)[self._kept]

    def _row_matrices(self) -> None:
        """The rows' x and u parts, without the rows over x_0 alone (dx_0 = 0)."""
        size = self.num_x + self.num_u
        matrices = []
        for evaluator, where in self.boxes:
            x = where[where < self.num_x]
            matrices.append(sparse.csr_matrix((np.ones(len(x)), (np.arange(len(x)), x)),
                                              shape=(len(x), size)))
        for k, (evaluator, where) in enumerate(self.rows):
            A = sparse.coo_matrix(self._rows_of[k])
            matrices.append(sparse.csr_matrix((A.data, (A.row, where[A.col])),
                                              shape=(A.shape[0], size)))
        rows = sparse.vstack(matrices).tocsr() if matrices else sparse.csr_matrix((0, size))
        later_x = np.asarray(abs(rows[:, self.M * self.n:self.num_x]).sum(axis=1)).ravel() > 0
        on_u = np.asarray(abs(rows[:, self.num_x:]).sum(axis=1)).ravel() > 0
        self._kept = later_x | on_u
        self.row_touches_later_x = later_x[self._kept]
        self.row_x = rows[self._kept][:, :self.num_x].tocsr()
        self.row_u = rows[self._kept][:, self.num_x:].tocsr()
        self.row_u_dense = self.row_u.toarray()

    def objective(self, states: np.ndarray, controls: np.ndarray) -> float:
        """The NLP's objective at a trajectory (read by ``begin``)."""
        z = np.concatenate([states.ravel(), controls.ravel()])
        total = 0.0
        for Q, b, c, where in self.terms:
            zq = z[where]
            total += 0.5 * zq @ (Q @ zq) + b @ zq + c
        for a, b, where in self.linear_terms:
            total += a @ z[where] + b
        if self.penalty_steps:
            total += float(np.sum(penalty_values(self.scenario, states[self.penalty_steps])))
        return float(total)

    def subproblem(self, states: np.ndarray, controls: np.ndarray) -> DenseQp:
        """The QP in the control step du about a rolled-out iterate (states, controls)."""
        H, M, n, m = self.H, self.M, self.n, self.m
        Mn, Mm, N = M * n, M * m, self.num_u
        _, A, B = step_jacobians(self.scenario, states[:-1].reshape(-1, n),
                                 controls.reshape(-1, m))
        A, B = A.reshape(H, M, n, n), B.reshape(H, M, n, m)
        G = np.zeros((H + 1, M, n, N))
        agents = np.arange(M)
        for t in range(H):
            end = t * Mm
            G[t + 1, :, :, :end] = A[t] @ G[t, :, :, :end]
            for j in agents:
                G[t + 1, j, :, end + j * m:end + (j + 1) * m] = B[t, j]
        G = G.reshape(H + 1, Mn, N)
        blocks = self.blocks.copy()
        z = np.concatenate([states.ravel(), controls.ravel()])
        gradient = self._gradient(z)
        grad_x = gradient[:self.num_x].reshape(H + 1, Mn)
        if self.penalty_steps:
            steps = self.penalty_steps
            _, pg, ph = penalty_derivatives(self.scenario, states[steps])
            grad_x[steps] += pg
            blocks[steps, :Mn, :Mn] += convexified(ph)
        Pxx, Pxu, Puu = blocks[:, :Mn, :Mn], blocks[:H, :Mn, Mn:], blocks[:H, Mn:, Mn:]
        flat = G.reshape(-1, N)
        hessian = flat.T @ (Pxx @ G).reshape(-1, N)
        cross = (G[:H].transpose(0, 2, 1) @ Pxu).transpose(1, 0, 2).reshape(N, N)
        hessian += cross + cross.T
        hessian = hessian.reshape(H, Mm, H, Mm)
        hessian[np.arange(H), :, np.arange(H), :] += Puu
        hessian = hessian.reshape(N, N)
        g = flat.T @ grad_x.ravel() + gradient[self.num_x:]
        u = controls.ravel()
        rows = self.row_u_dense
        if self.row_touches_later_x.any():
            rows = rows + self.row_x @ flat
        value = self.row_x @ states.ravel() + self.row_u @ u
        return DenseQp(0.5 * (hessian + hessian.T), g, self.lower - u, self.upper - u,
                       rows, self.row_lower - value, self.row_upper - value)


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
