"""SQP and real-time-iteration (RTI) solves of the planner's OCP, through a QP.

Two forms of the same subproblem, chosen by the ``qp_solver`` option:

- ``condensed`` (the default): the QP in the controls alone
  (``core/condensed_qp.py``), solved by DAQP's dense dual active-set method
  (``core/dense_qp.py``), whose active set carries over from one iteration to
  the next.
- ``clarabel`` / ``osqp``: the QP of one horizon as a Drake program, built once
  from the nonlinear program (NLP) of the same horizon and updated in place. It
  shares the NLP's quadratic and linear cost evaluators and its bound and linear
  constraints; the dynamics become one sparse linear equality, refreshed from a
  batched linearization of the step function; the non-convex penalties become
  convexified second-order models, one per stage.

Iterates stay feasible: each QP gives a control step, a backtracking search
over the rolled-out trajectory's cost (the NLP's own objective) picks its
length, and every trial is projected onto the control bounds and rate limits
(``constrain_sequence``), so the solve ends on controls the planner's own
projection leaves as they are, with their rollout already made. ``sqp``
iterates to a tolerance; ``rti`` takes one step from the warm start (the
shifted previous plan), the real-time iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse
from pydrake.solvers import (ClarabelSolver, LinearCost, MathematicalProgram, OsqpSolver,
                             QuadraticCost, SolutionResult, SolverOptions)

from tlqr_drake.core import dense_qp
from tlqr_drake.core.blas import use_one_blas_thread
from tlqr_drake.core.condensed_qp import (DYNAMICS_PREFIX, PENALTY_PREFIX, CondensedQp,
                                          step_of)
from tlqr_drake.core.batched_penalties import penalty_derivatives, penalty_values
from tlqr_drake.core.jacobians import convexified, step_jacobians, team_step
from tlqr_drake.core.limits import constrain_sequence
from tlqr_drake.core.scenario import Scenario
from tlqr_drake.core.tracked_guess import tracked_rollout

#: The dense solver of the condensed QP, by option value ``qp_solver``.
CONDENSED = "condensed"
#: Drake QP solvers by option value ``qp_solver`` (scenario.QP_SOLVERS).
QP_SOLVER_CLASSES = {"clarabel": ClarabelSolver, "osqp": OsqpSolver}
#: The options the condensed solver takes (any other is refused by name).
CONDENSED_OPTIONS = ("max_iter",)


class SqpFailure(RuntimeError):
    """A QP failed or no step length lowered the cost; carries a status."""

    def __init__(self, message: str, status: str):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class SqpSettings:
    """How the QP family iterates.

    Attributes:
        max_iterations: QPs per solve (1 is the real-time iteration).
        tolerance: stop when no control moves more than this (in its units)
            or the cost falls by less than ``tolerance`` relative.
        backtracks: step halvings tried before a step is rejected.
        qp_solver: ``condensed``, ``clarabel`` or ``osqp``.
        qp_options: passed to the QP solver's SolverOptions as given
            (``condensed``: ``max_iter``, DAQP's limit on active-set changes).
        exact_hessian: the condensed QP's Hessian is the objective's own
            (Newton steps: a few QPs to the tolerance where Gauss-Newton takes
            tens on the quadrotor), falling back to Gauss-Newton where it is
            not positive definite; False: Gauss-Newton throughout (the only
            model the Drake QP solvers take, and ``rti``'s default: its one
            step starts from a shifted plan, where the exact Hessian is
            rarely convex).
    """

    max_iterations: int
    #: 1e-12: MPC's per-run J then equals SNOPT's (tight tolerances) to 1e-5
    #: relative on the car (bench/bench_mpc_agreement.py, eps 0.1-1); at 1e-8 it
    #: stopped in flat valleys, up to 1.5e-4 off, at 1e-10 up to 1.5e-5.
    tolerance: float = 1e-12
    backtracks: int = 8
    qp_solver: str = CONDENSED
    qp_options: tuple[tuple[str, float | int | str], ...] = ()
    exact_hessian: bool = True


class DrakeQp:
    """The QP of one horizon as a Drake program, built once from that horizon's NLP.

    Args:
        scenario: the validated scenario.
        nlp: the planner's program of this horizon (``x``, ``u``, ``prog``).
    """

    def __init__(self, scenario: Scenario, nlp):
        self.scenario = scenario
        self.nlp = nlp
        H, M, n = nlp.x.shape[0] - 1, nlp.x.shape[1], nlp.x.shape[2]
        m = nlp.u.shape[2]
        prog = MathematicalProgram()
        self.x = prog.NewContinuousVariables((H + 1) * M * n, "x").reshape(H + 1, M, n)
        self.u = prog.NewContinuousVariables(H * M * m, "u").reshape(H, M, m)
        self.prog = prog
        self.variables = np.concatenate([self.x.ravel(), self.u.ravel()])
        nlp_order = nlp.prog.FindDecisionVariableIndices(
            np.concatenate([nlp.x.ravel(), nlp.u.ravel()]))
        if list(nlp_order) != list(range(len(self.variables))):
            raise ValueError("the NLP's decision variables must be its x then its u")

        def mine(binding):
            return self.variables[nlp.prog.FindDecisionVariableIndices(binding.variables())]

        # Quadratic and linear costs: the NLP's own evaluators, shared.
        self.costs = []
        self.penalty_steps: list[int] = []  # the steps whose states the NLP penalizes
        for binding in nlp.prog.GetAllCosts():
            evaluator = binding.evaluator()
            name = evaluator.get_description()
            if isinstance(evaluator, (QuadraticCost, LinearCost)):
                self.costs.append(prog.AddCost(evaluator, mine(binding)))
            elif name.startswith(PENALTY_PREFIX):
                self.penalty_steps.append(step_of(name))
            else:
                raise ValueError(f"solvers: cost {name!r} is neither quadratic nor a "
                                 "penalty; the QP solvers cannot model it")
        # Bounds and linear constraints, shared; the dynamics are replaced.
        for binding in (list(nlp.prog.bounding_box_constraints())
                        + list(nlp.prog.linear_constraints())
                        + list(nlp.prog.linear_equality_constraints())):
            evaluator = binding.evaluator()
            if not evaluator.get_description().startswith(DYNAMICS_PREFIX):
                prog.AddConstraint(evaluator, mine(binding))
        for binding in nlp.prog.generic_constraints():
            name = binding.evaluator().get_description()
            if not name.startswith(DYNAMICS_PREFIX):
                raise ValueError(f"solvers: constraint {name!r} is not linear; "
                                 "the QP solvers cannot model it")
        self._dynamics_pattern(H, M, n, m)
        self.dynamics = prog.AddLinearEqualityConstraint(
            self._matrix(np.zeros((H, M, n, n)), np.zeros((H, M, n, m))),
            np.zeros(H * M * n), self.variables)
        self.dynamics.evaluator().set_description("dynamics_linearized")
        self.penalty_steps.sort()
        self.penalty_models = []
        if self.penalty_steps:
            k = M * n
            for t in self.penalty_steps:
                binding = prog.AddQuadraticCost(np.zeros((k, k)), np.zeros(k), 0.0,
                                                self.x[t].ravel(), is_convex=True)
                binding.evaluator().set_description(f"penalty_model[t={t}]")
                self.penalty_models.append(binding)

        def terms(bindings):
            return [(b.evaluator(), np.array(prog.FindDecisionVariableIndices(b.variables())))
                    for b in bindings]

        self._shared_terms = terms(self.costs)
        self._penalty_terms = terms(self.penalty_models)
        # A shared quadratic cost may be made non-convex by a later update (the
        # cost-to-go terminal): the QP then holds a convexified model in its place.
        self._swaps = {index: None for index, b in enumerate(self.costs)
                       if isinstance(b.evaluator(), QuadraticCost)}

    def _dynamics_pattern(self, H: int, M: int, n: int, m: int) -> None:
        """The fixed sparsity of rows x[t+1] - A_t x[t] - B_t u[t] (t, agent, i)."""
        t = np.arange(H)[:, None, None, None]
        j = np.arange(M)[None, :, None, None]
        i = np.arange(n)[None, None, :, None]
        row = (t * M + j) * n + i
        num_x = (H + 1) * M * n
        rows = np.concatenate([
            row.ravel(), np.broadcast_to(row, (H, M, n, n)).ravel(),
            np.broadcast_to(row, (H, M, n, m)).ravel()])
        cols = np.concatenate([
            (((t + 1) * M + j) * n + i).ravel(),
            np.broadcast_to((t * M + j) * n + np.arange(n), (H, M, n, n)).ravel(),
            np.broadcast_to(num_x + (t * M + j) * m + np.arange(m), (H, M, n, m)).ravel()])
        self._shape = (H * M * n, len(self.variables))
        slots = sparse.coo_matrix((np.arange(1.0, len(rows) + 1), (rows, cols)),
                                  shape=self._shape).tocsc()
        self._slot_order = slots.data.astype(int) - 1
        self._indices, self._indptr = slots.indices, slots.indptr
        self._ones = np.ones(H * M * n)

    def _matrix(self, A: np.ndarray, B: np.ndarray) -> sparse.csc_matrix:
        values = np.concatenate([self._ones, -A.ravel(), -B.ravel()])
        return sparse.csc_matrix((values[self._slot_order], self._indices, self._indptr),
                                 shape=self._shape)

    def linearize_at(self, states: np.ndarray, controls: np.ndarray) -> None:
        """Refresh the dynamics rows and the penalty models about (states, controls).

        Args:
            states: (H + 1, M, n), controls: (H, M, m).
        """
        H, M, n = states.shape[0] - 1, states.shape[1], states.shape[2]
        m = controls.shape[2]
        f, A, B = step_jacobians(self.scenario, states[:-1].reshape(-1, n),
                                 controls.reshape(-1, m))
        A, B = A.reshape(H, M, n, n), B.reshape(H, M, n, m)
        offset = (f.reshape(H, M, n) - np.einsum("tjik,tjk->tji", A, states[:-1])
                  - np.einsum("tjik,tjk->tji", B, controls))
        _require_finite(A, B, offset)
        self.dynamics.evaluator().UpdateCoefficients(self._matrix(A, B), offset.ravel())
        self._convexify_shared(np.concatenate([states.ravel(), controls.ravel()]))
        if self.penalty_models:
            penalized = states[self.penalty_steps]
            _, gradient, hessian = penalty_derivatives(self.scenario, penalized)
            hessian = convexified(hessian)
            flat = penalized.reshape(len(penalized), -1)
            linear = gradient - np.einsum("tij,tj->ti", hessian, flat)
            _require_finite(hessian, linear)
            for k, binding in enumerate(self.penalty_models):
                binding.evaluator().UpdateCoefficients(hessian[k], linear[k], 0.0,
                                                       is_convex=True)

    def _convexify_shared(self, z: np.ndarray) -> None:
        """Swap each shared quadratic cost that is not convex now for its model at z."""
        for index, model in self._swaps.items():
            shared = self.costs[index]
            evaluator, where = self._shared_terms[index]
            if evaluator.is_convex():
                if model is not None:
                    self.prog.RemoveCost(model)
                    self.costs[index] = self.prog.AddCost(evaluator, shared.variables())
                    self._swaps[index] = None
                continue
            Q, b, c = evaluator.Q(), evaluator.b(), evaluator.c()
            values, vectors = np.linalg.eigh(0.5 * (Q + Q.T))
            convex = (vectors * np.maximum(values, 0.0)) @ vectors.T
            at = z[where]
            linear = b + (Q - convex) @ at
            constant = c - 0.5 * at @ (Q - convex) @ at
            if model is None:
                self.prog.RemoveCost(shared)
                model = self.prog.AddQuadraticCost(convex, linear, constant,
                                                   shared.variables(), is_convex=True)
                model.evaluator().set_description(
                    evaluator.get_description() + " (convexified)")
                self._swaps[index] = model
            else:
                model.evaluator().UpdateCoefficients(convex, linear, constant, is_convex=True)

    def _sum(self, terms, z: np.ndarray) -> float:
        # One Eval per term: EvalBindings' list conversion is not thread-safe
        # in pybind11 (two threads' calls can fail with a TypeError).
        return float(sum(evaluator.Eval(z[index])[0] for evaluator, index in terms))

    def model_value(self, z: np.ndarray) -> float:
        """The QP's objective at z (the penalty models without their constants)."""
        terms = [(model.evaluator(), self._shared_terms[i][1]) if model is not None
                 else self._shared_terms[i] for i, model in self._swaps.items()]
        others = [t for i, t in enumerate(self._shared_terms) if i not in self._swaps]
        return self._sum(terms + others + self._penalty_terms, z)

    def objective(self, states: np.ndarray, controls: np.ndarray) -> float:
        """The NLP's objective at a trajectory: shared cost terms plus penalties."""
        z = np.concatenate([states.ravel(), controls.ravel()])
        total = self._sum(self._shared_terms, z)
        if self.penalty_steps:
            total += float(np.sum(penalty_values(self.scenario, states[self.penalty_steps])))
        return total


def _require_finite(*arrays: np.ndarray) -> None:
    """Refuse QP data that is not finite before it reaches a QP solver (Drake's
    UpdateCoefficients would end the process): a guard, not part of the method."""
    if not all(np.isfinite(a).all() for a in arrays):
        raise SqpFailure("the step function or its Jacobians are not finite along the "
                         "iterate (an overflow?)", "NonFiniteData")


class QpProgram:
    """The SQP subproblem of one horizon in both forms, each built on first use.

    Args:
        scenario: the validated scenario.
        nlp: the planner's program of this horizon (``x``, ``u``, ``prog``).
    """

    def __init__(self, scenario: Scenario, nlp):
        self.scenario = scenario
        self.nlp = nlp
        self._drake: DrakeQp | None = None
        self._condensed: CondensedQp | None = None

    def drake(self) -> DrakeQp:
        if self._drake is None:
            self._drake = DrakeQp(self.scenario, self.nlp)
        return self._drake

    def condensed(self) -> CondensedQp:
        if self._condensed is None:
            self._condensed = CondensedQp(self.scenario, self.nlp)
        return self._condensed


def rollout_batched(scenario: Scenario, x0: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Noise-free team states (H + 1, M, n), all agents in one step call per step."""
    states = np.empty((len(controls) + 1,) + x0.shape)
    states[0] = x0
    for t, u in enumerate(controls):
        states[t + 1] = team_step(scenario, states[t], u)
    return states


class SqpSolver:
    """Solves a QpProgram by SQP iterations (one of them: RTI).

    Args:
        settings: iterations, tolerance and QP solver.
    """

    def __init__(self, settings: SqpSettings):
        if settings.qp_solver != CONDENSED and settings.qp_solver not in QP_SOLVER_CLASSES:
            raise ValueError(f"solvers: qp_solver {settings.qp_solver!r} not in "
                             f"{sorted([CONDENSED, *QP_SOLVER_CLASSES])}")
        self.settings = settings
        if settings.qp_solver == CONDENSED:
            options = dict(settings.qp_options)
            unknown = sorted(set(options) - set(CONDENSED_OPTIONS))
            if unknown:
                raise ValueError(f"solvers: qp_solver condensed takes only "
                                 f"{list(CONDENSED_OPTIONS)}, not {unknown}")
            self.max_iter = int(options.get("max_iter", dense_qp.DEFAULT_MAX_ITER))
            use_one_blas_thread()
            return
        self.solver = QP_SOLVER_CLASSES[settings.qp_solver]()
        self.options = SolverOptions()
        for key, value in settings.qp_options:
            self.options.SetOption(self.solver.solver_id(), key, value)

    def solve(self, qp: QpProgram, x0: np.ndarray, u_prev: np.ndarray,
              guess_states: np.ndarray, guess_controls: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, int]:
        """Controls (H, M, m), their rollout from x0 (H + 1, M, n) and the number of QPs solved.

        The controls are a fixed point of ``constrain_sequence`` from u_prev,
        and the states are ``rollout_batched`` of exactly them.

        The first iterate is the guess rolled out from x0 under an LQR law
        that tracks it (core/tracked_guess.py). The NLP's bounds (x_0, the
        first rate limit) must already be set for this solve: the QP shares them.

        Raises:
            SqpFailure: a QP failed, or no step length lowered the cost.
        """
        s, settings = qp.scenario, self.settings
        if settings.qp_solver == CONDENSED:
            problem = qp.condensed()
            problem.begin()
            step_of = self._condensed_step(problem, guess_controls)
        else:
            problem = qp.drake()
            step_of = self._drake_step(problem)
        states, controls = tracked_rollout(s, x0, u_prev, guess_states, guess_controls)
        cost = problem.objective(states, controls)
        for iteration in range(1, settings.max_iterations + 1):
            step, predicted, newton = step_of(states, controls, iteration, cost)
            if predicted <= settings.tolerance * abs(cost):
                break  # stationary to the tolerance: nothing left to gain
            alpha = 1.0
            for _ in range(settings.backtracks + 1):
                # A convex combination of two feasible plans is feasible to the
                # QP's tolerance; projected, exactly (the plan's own controls).
                trial = constrain_sequence(controls + alpha * step, u_prev, s.control_lower,
                                           s.control_upper, s.rate_limit)
                trial_states = rollout_batched(s, x0, trial)
                trial_cost = problem.objective(trial_states, trial)
                if trial_cost <= cost + 1e-12 * abs(cost):
                    break
                alpha *= 0.5
            else:
                if iteration == 1:
                    raise SqpFailure(
                        f"step rejected: the QP predicted a decrease of {predicted:.3g} "
                        f"but no step length in {settings.backtracks + 1} halvings "
                        "lowered the cost", "StepRejected")
                break
            moved = alpha * float(np.abs(step).max())
            decrease = cost - trial_cost
            controls, states, cost = trial, trial_states, trial_cost
            if moved <= settings.tolerance or decrease <= settings.tolerance * abs(cost):
                break
            if newton and alpha == 1.0 and predicted <= NEWTON_FINAL * abs(cost):
                break  # converging quadratically: the next decrease is below the tolerance
        return controls, states, iteration

    def _condensed_step(self, problem: CondensedQp, guess_controls: np.ndarray):
        """(step, predicted decrease, whether Newton's) of the condensed QP; its
        active set carries over.

        The first QP's active set is the constraints that hold at the guess's
        own controls: a replan's guess is the last plan shifted, projected onto
        the bounds, so this is the last optimum's active set moved to now (on
        the three cars about 115 active bounds that DAQP otherwise found one
        change at a time, 50-120 changes a solve).

        The first QP starts from a shifted or rolled-out guess, where the exact
        Hessian is seldom convex: Gauss-Newton's step gets closer. Once the
        exact Hessian was not convex, it is tried again only when the last QP
        predicted a relative decrease below NEWTON_RETRY (near the minimum),
        so far-off iterates do not pay for it (the quadrotor's first QPs).
        """
        active, rejected, last_decrease = None, False, np.inf

        def step_of(states, controls, iteration, cost):
            nonlocal active, rejected, last_decrease
            exact = (self.settings.exact_hessian and iteration > 1
                     and (not rejected or last_decrease <= NEWTON_RETRY))
            qp = problem.subproblem(states, controls, exact)
            rejected = rejected or (exact and not qp.exact_hessian)
            _require_finite(qp.H, qp.g, qp.C)   # bounds may be infinite (absent sides)
            if active is None:
                active = dense_qp.tight_at(qp, (guess_controls - controls).ravel(),
                                           dense_qp.HOLDS)
            try:
                solution = dense_qp.solve(qp, active, max_iter=self.max_iter)
            except dense_qp.QpNotSolved as failure:
                status = str(SolutionResult.kIterationLimit)
                raise SqpFailure(f"QP {iteration} failed: {failure} ({status})",
                                 status) from None
            active = solution.active
            du = solution.x
            predicted = -(qp.g @ du + 0.5 * du @ (qp.H @ du))
            last_decrease = predicted / max(abs(cost), 1e-300)
            return du.reshape(controls.shape), predicted, qp.exact_hessian
        return step_of

    def _drake_step(self, problem: DrakeQp):
        """(step, predicted decrease, False: Gauss-Newton) of the Drake QP at the iterate."""
        def step_of(states, controls, iteration, cost):
            problem.linearize_at(states, controls)
            guess = np.concatenate([states.ravel(), controls.ravel()])
            result = self.solver.Solve(problem.prog, guess, self.options)
            if not result.is_success():
                status = str(result.get_solution_result())
                raise SqpFailure(f"QP {iteration} failed: {status}", status)
            step = result.GetSolution(problem.u.ravel()).reshape(controls.shape) - controls
            # The warm start is feasible for the QP and its model is exact
            # there, so this is the decrease the QP predicts.
            return step, problem.model_value(guess) - result.get_optimal_cost(), False
        return step_of


#: A full Newton step that predicted a relative decrease below this ends the
#: solve (one QP fewer a converged car step): near the minimum the next QP's
#: decrease was at most about 1e-7. At 1e-5 it saved one more QP in most steps
#: and the plans' costs moved by 4e-8, but their controls, accurate only to about
#: the square root of that, moved single MPC-SH runs' J by up to 1%
#: (docs/performance.md, "The converged default, run by run").
NEWTON_FINAL = 1e-6
#: After the exact Hessian was not convex, a QP that predicted a relative
#: decrease above this keeps Gauss-Newton for the next one.
NEWTON_RETRY = 1e-3
#: Option keys the QP family reads itself; any other key goes to the QP solver.
SQP_OPTION_KEYS = ("max_iterations", "tolerance", "backtracks", "qp_solver", "hessian")
#: Clarabel's tolerances under ``sqp`` unless the scenario sets them (at 1e-10
#: the QP's step is too coarse for the SQP tolerance above).
SQP_CLARABEL_TOLERANCES = {"tol_gap_abs": 1e-13, "tol_gap_rel": 1e-13, "tol_feas": 1e-13,
                           "tol_ktratio": 1e-10}
#: ``sqp``'s iteration limit unless the scenario gives one.
DEFAULT_MAX_ITERATIONS = 100


def sqp_settings(name: str, options: dict, max_iterations: int | None) -> SqpSettings:
    """Settings from a scenario's solver options (already validated by the scenario).

    Args:
        name: ``sqp`` or ``rti`` (for messages).
        options: the ``solvers.<role>.options`` mapping.
        max_iterations: fixed by the family (1 for ``rti``), or None to read
            the ``max_iterations`` option.
    """
    own = {k: v for k, v in options.items() if k in SQP_OPTION_KEYS}
    qp_options = {k: v for k, v in options.items() if k not in SQP_OPTION_KEYS}
    qp_solver = str(own.get("qp_solver", SqpSettings.qp_solver))
    if max_iterations is None and qp_solver == "clarabel":
        # Iterating to the optimum needs QPs tighter than Clarabel's 1e-8:
        # the quadrotor otherwise stalls near 1e-6 of the optimal cost.
        qp_options = {**SQP_CLARABEL_TOLERANCES, **qp_options}
    if max_iterations is not None and "max_iterations" in own:
        raise ValueError(f"solvers: {name} takes exactly one iteration; drop max_iterations")
    return SqpSettings(
        max_iterations=int(own.get("max_iterations", max_iterations or DEFAULT_MAX_ITERATIONS)),
        tolerance=float(own.get("tolerance", SqpSettings.tolerance)),
        backtracks=int(own.get("backtracks", SqpSettings.backtracks)),
        qp_solver=qp_solver, qp_options=tuple(qp_options.items()),
        exact_hessian=qp_solver == CONDENSED and own.get(
            "hessian", "gauss_newton" if max_iterations == 1 else "exact") == "exact")
