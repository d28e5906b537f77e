"""The nominal planner: the paper's deterministic OCP (DOCP) on MathematicalProgram.

Direct multiple shooting over the whole team: states and controls are decision
variables, the dynamics are symbolic constraints built from the robot's one
step function, x_0 and the first rate limit are bounds changed per solve. One
program is built per horizon length and re-solved with new bounds and a
shifted initial guess, so an MPC run builds at most T programs and re-solves
them, never rebuilding one per step.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, NamedTuple

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.math import eq
from pydrake.symbolic import Polynomial
from pydrake.solvers import (IpoptSolver, MathematicalProgram, SnoptSolver,
                             SolverOptions)

from tlqr_drake.core import costs
from tlqr_drake.core.cost_to_go import CostToGo
from tlqr_drake.core.gains import design_gains
from tlqr_drake.core.jacobians import step_jacobians
from tlqr_drake.core.limits import constrain_sequence
from tlqr_drake.core.scenario import SOLVER_ROLES, Scenario, SolverSpec
from tlqr_drake.core.sqp import QpProgram, SqpFailure, SqpSolver, sqp_settings


class PlanningError(RuntimeError):
    """A solve failed; carries the solver status and the violated constraints."""

    def __init__(self, message: str, status: str, violated: list[str]):
        super().__init__(message)
        self.status = status
        self.violated = violated
        self.wall_time_s = 0.0


class Solution(NamedTuple):
    """What a solver returns: its controls, and their rollout where it made one.

    Attributes:
        controls: (H, M, m), feasible to the solver's tolerance.
        wall_time_s: the solve's wall time.
        solver: the solver's name.
        states: (H + 1, M, n), the rollout of exactly ``controls`` from x0 when
            the solver kept one (the QP family's line search); None otherwise.
    """

    controls: np.ndarray
    wall_time_s: float
    solver: str
    states: np.ndarray | None = None


@dataclass(frozen=True)
class AgentPlan:
    """One agent's slice of a team plan: all its tracking controller sees."""

    start_step: int
    states: np.ndarray  # (H + 1, n)
    controls: np.ndarray  # (H, m)
    gains: np.ndarray  # (H, m, n)
    previous_gains: np.ndarray | None = None  # (H, m, m) on du_{t-1}; None: none

    def __deepcopy__(self, memo) -> "AgentPlan":
        return self  # immutable: Drake's copies of abstract values need not copy it


@dataclass(frozen=True)
class Plan:
    """A team plan from absolute step ``start_step`` over ``horizon`` steps.

    Attributes:
        start_step: the absolute time step of states[0].
        states: (H + 1, M, n) noise-free rollout of ``controls`` from states[0]
            (rolled out with the dynamics, as the paper's Plan() does; a QP-family
            solve's line search made it).
        controls: (H, M, m).
        gains: (H, M, m, n) per-agent feedback gains (zeros for open loop).
        stage_costs: (H + 1,) running costs then the terminal cost.
        cost_at_start: actual cost accumulated before start_step.
        solve_time_s: wall time of the solve (and gain design).
        solver: the solver's name.
        previous_gains: (H, M, m, m) per-agent feedback on the previous
            control's deviation (T-PFC at rate limits); None: no such term.
    """

    start_step: int
    states: np.ndarray
    controls: np.ndarray
    gains: np.ndarray
    stage_costs: np.ndarray
    cost_at_start: float
    solve_time_s: float
    solver: str
    previous_gains: np.ndarray | None = None

    def __deepcopy__(self, memo) -> "Plan":
        # Immutable once made. Drake copies abstract values (the coordinator's
        # state, its plan output) at every step; copying the arrays was a fifth
        # of a fast MPC run.
        return self

    @property
    def horizon(self) -> int:
        return len(self.controls)

    @property
    def cost(self) -> float:
        return float(self.stage_costs.sum())

    def agent(self, j: int) -> AgentPlan:
        """Agent j's own slice."""
        return AgentPlan(self.start_step, self.states[:, j], self.controls[:, j],
                         self.gains[:, j],
                         None if self.previous_gains is None else self.previous_gains[:, j])


def rollout(scenario: Scenario, x0: np.ndarray, controls: np.ndarray) -> np.ndarray:
    """Noise-free team states (H + 1, M, n) from x0 (M, n) under controls (H, M, m)."""
    states = np.empty((len(controls) + 1,) + x0.shape)
    states[0] = x0
    step, parameters, dt = scenario.model.step, scenario.parameters, scenario.dt
    for t, u in enumerate(controls):
        for j in range(len(x0)):
            states[t + 1, j] = step(states[t, j], u[j], parameters, dt)
    return states


class _Program:
    """One OCP of a fixed horizon, built once and re-solved."""

    def __init__(self, scenario: Scenario, horizon: int, cost_to_go_terminal: bool = False):
        model = scenario.model
        M, n, m, H = scenario.num_agents, model.num_states, model.num_inputs, horizon
        prog = MathematicalProgram()
        self.x = prog.NewContinuousVariables((H + 1) * M * n, "x").reshape(H + 1, M, n)
        self.u = prog.NewContinuousVariables(H * M * m, "u").reshape(H, M, m)
        self.prog = prog
        self._cost_terms = None
        #: Descriptions of what each solve sets (``NominalPlanner.solve``,
        #: ``_program_ending_at``): the bounds of x_0 and of the first rate limit, the
        #: cost-to-go terminal's coefficients. Everything else is fixed here.
        self.per_solve = {"initial_state"}

        self.initial_state = prog.AddBoundingBoxConstraint(
            np.zeros(M * n), np.zeros(M * n), self.x[0].ravel())
        self.initial_state.evaluator().set_description("initial_state")
        # Affine rows of the dynamics (e.g. positions from velocities) become
        # linear equalities, which solvers never re-evaluate; the rest stay
        # symbolic nonlinear constraints. A step that has no symbolic form (a
        # MultibodyPlant's) is a constraint evaluated through AutoDiffXd.
        for t in range(H if model.symbolic else 0):
            for j in range(M):
                residual = self.x[t + 1, j] - model.step(
                    self.x[t, j], self.u[t, j], scenario.parameters, scenario.dt)
                affine = np.array([_is_affine(e) for e in residual])
                if affine.any():
                    prog.AddLinearEqualityConstraint(
                        residual[affine], np.zeros(affine.sum())).evaluator(
                    ).set_description(f"dynamics_affine[t={t},agent={j}]")
                if not affine.all():
                    prog.AddConstraint(eq(residual[~affine], 0.0)).evaluator(
                    ).set_description(f"dynamics[t={t},agent={j}]")
        if not model.symbolic:
            _add_autodiff_dynamics(prog, self.x, self.u, scenario)
        lower = np.tile(scenario.control_lower, H * M)
        upper = np.tile(scenario.control_upper, H * M)
        prog.AddBoundingBoxConstraint(lower, upper, self.u.ravel()).evaluator(
        ).set_description("control_bounds")
        if np.isfinite(scenario.state_lower).any() or np.isfinite(scenario.state_upper).any():
            # Every planned state but x_0, which is measured (and may lie outside).
            prog.AddBoundingBoxConstraint(
                np.tile(scenario.state_lower, H * M), np.tile(scenario.state_upper, H * M),
                self.x[1:].ravel()).evaluator().set_description("state_bounds")
        self.first_rate_limit = None
        if scenario.rate_limit is not None:
            du = np.tile(scenario.rate_limit, M)
            self.first_rate_limit = prog.AddBoundingBoxConstraint(-du, du, self.u[0].ravel())
            self.first_rate_limit.evaluator().set_description("rate_limit[t=0]")
            self.per_solve.add("rate_limit[t=0]")
            if H > 1:
                k, width = (H - 1) * M * m, H * M * m
                A = np.eye(k, width, M * m) - np.eye(k, width)  # u[t] - u[t-1]
                du_all = np.tile(scenario.rate_limit, (H - 1) * M)
                prog.AddLinearConstraint(
                    A, -du_all, du_all, self.u.ravel()).evaluator().set_description(
                    "rate_limit[t>0]")

        # Quadratic goal tracking and control effort: one QuadraticCost each.
        # Drake's QuadraticCost is 0.5 z'Qz + b'z + c.
        # With a cost-to-go terminal the last state's cost is one quadratic
        # term, V_end(x) of the nominal, whose coefficients each solve sets.
        Wx = np.kron(np.eye(H * M), scenario.state_weight)
        Wf = np.kron(np.eye(M), scenario.terminal_weight)
        if cost_to_go_terminal:
            Wf = np.zeros_like(Wf)
        W = np.block([[Wx, np.zeros((Wx.shape[0], Wf.shape[0]))],
                      [np.zeros((Wf.shape[0], Wx.shape[0])), Wf]])
        goal = np.tile(scenario.goals.ravel(), H + 1)
        prog.AddQuadraticCost(2 * W, -2 * W @ goal, goal @ W @ goal, self.x.ravel(),
                              is_convex=True).evaluator().set_description("goal_tracking")
        self.terminal = None
        if cost_to_go_terminal:
            # V over (x_H, u_{H-1}): its previous-control terms carry the rate
            # limit that ties the last control to the next (unplanned) one.
            k = M * (n + m)
            self.terminal = prog.AddQuadraticCost(
                np.zeros((k, k)), np.zeros(k), 0.0,
                np.concatenate([self.x[H].ravel(), self.u[H - 1].ravel()]))
            self.terminal.evaluator().set_description("terminal_cost_to_go")
            self.per_solve.add("terminal_cost_to_go")
        # (u - u_ref)' W^u (u - u_ref) at every step.
        Wu = np.kron(np.eye(H * M), scenario.control_weight)
        u_ref = np.tile(scenario.u_ref, H * M)
        prog.AddQuadraticCost(2 * Wu, -2 * Wu @ u_ref, u_ref @ Wu @ u_ref, self.u.ravel(),
                              is_convex=True).evaluator().set_description("control_effort")
        if costs.has_penalties(scenario):
            for t in range(H + 1 if self.terminal is None else H):
                prog.AddCost(costs.penalties(self.x[t], scenario)).evaluator(
                ).set_description(f"penalties[t={t}]")


    def costs(self) -> list[tuple[Any, np.ndarray]]:
        """(evaluator, indices into [x, u]) of every cost term (the decision
        variables are x then u, in order)."""
        if self._cost_terms is None:
            prog = self.prog
            self._cost_terms = [
                (b.evaluator(), np.array(prog.FindDecisionVariableIndices(b.variables())))
                for b in prog.GetAllCosts()]
        return self._cost_terms


class NominalPlanner:
    """Solves the team's DOCP from any state, step and horizon.

    Args:
        scenario: the validated scenario.
        terminal: where given, plans that end before step T end in this
            cost-to-go of the nominal at their last step (the ``cost-to-go``
            terminal of short plans) instead of the scenario's terminal cost.
    """

    def __init__(self, scenario: Scenario, terminal: CostToGo | None = None):
        self.scenario = scenario
        self.terminal = terminal
        self._programs: dict[tuple[int, bool], _Program] = {}
        self._qp_programs: dict[tuple[int, bool], QpProgram] = {}
        self._solvers = {role: _make_solver(getattr(scenario.solvers, role))
                         for role in SOLVER_ROLES}

    def program(self, horizon: int, cost_to_go_terminal: bool = False) -> _Program:
        """The (cached) program of this horizon length and kind of terminal."""
        key = (horizon, cost_to_go_terminal)
        if key not in self._programs:
            # numpy raises spurious "invalid value" flags on symbolic object arrays.
            with np.errstate(invalid="ignore"):
                self._programs[key] = _Program(self.scenario, horizon, cost_to_go_terminal)
        return self._programs[key]

    def terminal_step(self, start_step: int, horizon: int) -> int | None:
        """The step whose cost-to-go ends a plan, or None where it ends in the terminal cost."""
        end = start_step + horizon
        return end if self.terminal is not None and end < self.scenario.horizon else None

    def qp_program(self, horizon: int, cost_to_go_terminal: bool = False) -> QpProgram:
        """The (cached) QP of this horizon and terminal, built from its nonlinear program."""
        key = (horizon, cost_to_go_terminal)
        if key not in self._qp_programs:
            self._qp_programs[key] = QpProgram(
                self.scenario, self.program(horizon, cost_to_go_terminal))
        return self._qp_programs[key]

    def solve(self, x0: np.ndarray, u_prev: np.ndarray, horizon: int,
              guess_states: np.ndarray, guess_controls: np.ndarray,
              role: str, terminal_step: int | None = None) -> Solution:
        """Solve the OCP: the controls (H, M, m), the wall time and the solver's name.

        ``terminal_step``: end in the cost-to-go at this step (see ``terminal_step()``).

        Raises:
            PlanningError: the solver did not report success.
        """
        program = self._program_ending_at(horizon, terminal_step)
        program.initial_state.evaluator().set_bounds(x0.ravel(), x0.ravel())
        if program.first_rate_limit is not None:
            du = np.tile(self.scenario.rate_limit, self.scenario.num_agents)
            program.first_rate_limit.evaluator().set_bounds(
                u_prev.ravel() - du, u_prev.ravel() + du)
        return self._solvers[role].solve(self, program, horizon, x0, u_prev, guess_states,
                                         guess_controls)

    def _program_ending_at(self, horizon: int, terminal_step: int | None) -> _Program:
        """This horizon's program, its cost-to-go terminal (if any) set for ``terminal_step``."""
        program = self.program(horizon, terminal_step is not None)
        if terminal_step is not None:
            program.terminal.evaluator().UpdateCoefficients(
                *self.terminal.joint_quadratic(terminal_step))
        return program

    def objective(self, start_step: int, states: np.ndarray, controls: np.ndarray) -> float:
        """The cost a plan from ``start_step`` minimizes, at the trajectory (states, controls):
        what a new plan and the plan in force are compared by."""
        horizon = len(controls)
        program = self._program_ending_at(horizon, self.terminal_step(start_step, horizon))
        z = np.concatenate([states.ravel(), controls.ravel()])
        # One Eval per cost (EvalBindings' list conversion is not thread-safe).
        return float(sum(evaluator.Eval(z[where])[0] for evaluator, where in program.costs()))

    def plan(self, x0: np.ndarray, u_prev: np.ndarray, start_step: int, horizon: int,
             guess_states: np.ndarray, guess_controls: np.ndarray, role: str,
             feedback: str | None, cost_at_start: float = 0.0) -> Plan:
        """Solve, project the controls, roll the states out, and design the gains.

        The states are the step function's rollout of the projected controls:
        the solver's own where it made one of exactly these (the QP family's
        line search), a new one otherwise.

        The wall time counts the solve, the rollout and the gains, not the
        one-off building of this horizon's program.
        """
        s = self.scenario
        terminal_step = self.terminal_step(start_step, horizon)
        self.program(horizon, terminal_step is not None)
        start = time.perf_counter()
        solution = self.solve(x0, u_prev, horizon, guess_states, guess_controls, role,
                              terminal_step)
        name, states = solution.solver, solution.states
        controls = constrain_sequence(solution.controls, u_prev, s.control_lower,
                                      s.control_upper, s.rate_limit)
        if states is None or not np.array_equal(controls, solution.controls):
            with np.errstate(over="ignore", invalid="ignore"):
                states = rollout(s, x0, controls)
        if not (np.isfinite(controls).all() and np.isfinite(states).all()):
            raise PlanningError(f"{name} returned a plan whose rollout is not finite "
                                "(the step function overflowed)", "NonFinitePlan", [])
        law = design_gains(feedback, s, states, controls, u_prev)
        return Plan(start_step=start_step, states=states, controls=controls, gains=law.gains,
                    previous_gains=law.previous_gains,
                    stage_costs=costs.trajectory_stage_costs(states, controls, self.scenario),
                    cost_at_start=float(cost_at_start),
                    solve_time_s=time.perf_counter() - start, solver=name)

    def nominal(self, feedback: str | None = "lqr", horizon: int | None = None) -> Plan:
        """The first plan from the scenario's starts: the ``initial`` solver, then the ladder.

        The initial solver's guess holds every agent at its start with zero
        controls. When it fails, each rung of ``NOMINAL_LADDER`` is tried in
        turn from a rollout guess (u_ref held, clipped to the bounds, rolled
        out from the starts); the plan's ``solver`` names the rung that found
        it. When every rung fails too, one PlanningError names what was tried
        and what to change.
        """
        s = self.scenario
        H = s.horizon if horizon is None else horizon
        M, m = s.num_agents, s.model.num_inputs
        u_prev = np.zeros((M, m))
        guess_states = np.repeat(s.starts[None], H + 1, axis=0)
        try:
            return self.plan(s.starts, u_prev, 0, H, guess_states, np.zeros((H, M, m)),
                             "initial", feedback)
        except PlanningError as error:
            tried = [f"{s.solvers.initial.solver} ({error.status})"]
        held = constrain_sequence(np.broadcast_to(s.u_ref, (H, M, m)).copy(), u_prev,
                                  s.control_lower, s.control_upper, s.rate_limit)
        with np.errstate(over="ignore", invalid="ignore"):
            rolled = rollout(s, s.starts, held)
        if np.isfinite(rolled).all():
            guess_states = rolled
        for rung in NOMINAL_LADDER:
            role = f"ladder: {rung.name}"
            if role not in self._solvers:
                self._solvers[role] = _make_solver(rung.solver)
            try:
                plan = self.plan(s.starts, u_prev, 0, H, guess_states, held, role, feedback)
            except PlanningError as error:
                tried.append(f"{rung.name} ({error.status})")
                continue
            return dataclasses.replace(plan, solver=role)
        raise PlanningError(
            f"nominal: no solver found a {H}-step plan; tried {', '.join(tried)}. Check "
            "that the goal is reachable within the horizon, bounds and rate limits (a "
            "longer horizon, wider bounds), raise cost.control_weight, or give "
            "solvers.initial a solver and options that converge (`tlqr-drake simulate "
            "--initial-solver`)", "LadderExhausted", [])

    def replan(self, previous: Plan, step: int, x: np.ndarray, u_prev: np.ndarray,
               horizon: int, feedback: str | None, cost_at_start: float) -> Plan:
        """Re-solve from state x at absolute ``step``, warm-started from ``previous``.

        The guess is the previous plan shifted to ``step`` (its last control
        held where it runs out), with x as its first state.
        """
        guess_states, guess_controls = shifted_guess(previous, step, x, horizon)
        return self.plan(x, u_prev, step, horizon, guess_states, guess_controls, "replan",
                         feedback, cost_at_start)


def shifted_guess(previous: Plan, step: int, x: np.ndarray,
                  horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """``previous`` shifted to ``step`` (its last control held where it runs out), x first:
    (states (H + 1, M, n), controls (H, M, m))."""
    offset = step - previous.start_step
    index = np.minimum(np.arange(offset, offset + horizon), previous.horizon - 1)
    return (np.concatenate([x[None], previous.states[np.minimum(index + 1, previous.horizon)]]),
            previous.controls[index])


class PlannerCache:
    """Planners per (thread, scenario), each built once and reused.

    A solve sets bounds on its program and Drake's solver objects are not
    promised to be thread-safe, so every thread of a process (a Dask worker
    with several threads) gets planners of its own; within a thread the
    programs are built once and re-solved.
    """

    def __init__(self):
        self._local = threading.local()

    def get(self, scenario: Scenario, key: Any = None,
            make: Callable[[], NominalPlanner] | None = None) -> NominalPlanner:
        """This thread's planner of ``scenario`` (by identity) and ``key``.

        Args:
            key: tells planners of one scenario apart (e.g. their terminal).
            make: builds the planner when this thread has none (default:
                ``NominalPlanner(scenario)``).
        """
        planners = self._local.__dict__.setdefault("planners", {})
        if (scenario, key) not in planners:
            planners[(scenario, key)] = make() if make else NominalPlanner(scenario)
        return planners[(scenario, key)]


def _add_autodiff_dynamics(prog: MathematicalProgram, x: np.ndarray, u: np.ndarray,
                           scenario: Scenario) -> None:
    """x[t+1] = step(x[t], u[t]) per step and agent as Python constraints (float/AutoDiffXd)."""
    n, m = scenario.model.num_states, scenario.model.num_inputs

    def residual(z: np.ndarray) -> np.ndarray:
        if z.dtype != object:
            return z[n + m:] - scenario.model.step(z[:n], z[n:n + m], scenario.parameters,
                                                   scenario.dt)
        # The solver differentiates in all 2n + m variables; the step needs only
        # its own n + m directions (then the chain rule): fewer plant derivatives.
        values, dz = ExtractValue(z)[:, 0], ExtractGradient(z)
        f, A, B = step_jacobians(scenario, values[None, :n], values[None, n:n + m])
        jacobian = np.hstack([-A[0], -B[0], np.eye(n)])
        return InitializeAutoDiff(values[n + m:] - f[0], jacobian @ dz)[:, 0]

    for t in range(len(u)):
        for j in range(x.shape[1]):
            prog.AddConstraint(residual, np.zeros(n), np.zeros(n),
                               np.concatenate([x[t, j], u[t, j], x[t + 1, j]]),
                               description=f"dynamics[t={t},agent={j}]")


def _is_affine(expression) -> bool:
    return expression.is_polynomial() and Polynomial(expression).TotalDegree() <= 1


class _NlpSolver:
    """Ipopt or SNOPT on the nonlinear program itself."""

    def __init__(self, spec: SolverSpec, solver_class):
        self.solver = solver_class()
        if not self.solver.available():
            raise RuntimeError(f"solver {spec.solver!r} is not available in this Drake build")
        self.options = SolverOptions()
        for key, value in spec.options.items():
            self.options.SetOption(self.solver.solver_id(), key, value)
        self.name = spec.solver

    def solve(self, planner: NominalPlanner, program: _Program, horizon: int, x0: np.ndarray,
              u_prev: np.ndarray, guess_states: np.ndarray,
              guess_controls: np.ndarray) -> Solution:
        guess = np.zeros(program.prog.num_vars())
        program.prog.SetDecisionVariableValueInVector(program.x.ravel(), guess_states.ravel(),
                                                      guess)
        program.prog.SetDecisionVariableValueInVector(program.u.ravel(),
                                                      guess_controls.ravel(), guess)
        solver, options, name = self.solver, self.options, self.name
        start = time.perf_counter()
        result = solver.Solve(program.prog, guess, options)
        elapsed = time.perf_counter() - start
        if not result.is_success():
            status = str(result.get_solution_result())
            violated = list(result.GetInfeasibleConstraintNames(program.prog, 1e-6))
            error = PlanningError(
                f"{name} failed on a {horizon}-step plan: {status}"
                + (f"; violated: {', '.join(violated[:5])}" if violated else ""),
                status, violated)
            error.wall_time_s = elapsed
            raise error
        return Solution(result.GetSolution(program.u.ravel()).reshape(guess_controls.shape),
                        elapsed, name)


class _QpSolver:
    """SQP (or its one-iteration RTI) on the QP built from the nonlinear program."""

    def __init__(self, spec: SolverSpec, max_iterations: int | None):
        self.sqp = SqpSolver(sqp_settings(spec.solver, spec.options, max_iterations))
        self.name = spec.solver

    def solve(self, planner: NominalPlanner, program: _Program, horizon: int, x0: np.ndarray,
              u_prev: np.ndarray, guess_states: np.ndarray,
              guess_controls: np.ndarray) -> Solution:
        qp = planner.qp_program(horizon, program.terminal is not None)
        start = time.perf_counter()
        try:
            controls, states, _ = self.sqp.solve(qp, x0, u_prev, guess_states, guess_controls)
        except SqpFailure as failure:
            error = PlanningError(f"{self.name} failed on a {horizon}-step plan: {failure}",
                                  failure.status, [])
            error.wall_time_s = time.perf_counter() - start
            raise error from None
        return Solution(controls, time.perf_counter() - start, self.name, states)


#: Solver families by the name a scenario's ``solvers:`` gives (``rti``: one
#: SQP iteration from the warm start; ``sqp``: iterate to the tolerance).
SOLVER_FAMILIES = {
    "ipopt": lambda spec: _NlpSolver(spec, IpoptSolver),
    "snopt": lambda spec: _NlpSolver(spec, SnoptSolver),
    "sqp": lambda spec: _QpSolver(spec, None),
    "rti": lambda spec: _QpSolver(spec, 1),
}


@dataclass(frozen=True)
class LadderRung:
    """One solver the nominal tries after the configured one fails."""

    name: str
    solver: SolverSpec


#: The nominal's solver ladder, in order (docs/scenario.md): an SQP iterated to
#: convergence (it needs a finite rollout of its guess), SNOPT, then Ipopt with
#: ten times its usual iteration limit (Drake's Ipopt default is 3000).
NOMINAL_LADDER = (
    LadderRung("sqp from a rollout guess", SolverSpec("sqp", {})),
    LadderRung("snopt from a rollout guess", SolverSpec("snopt", {})),
    LadderRung("ipopt with 30000 iterations",
               SolverSpec("ipopt", {"max_iter": 30000, "spral_scaling": "none",
                                    "spral_nemin": 8})),
)


def _make_solver(spec: SolverSpec):
    return SOLVER_FAMILIES[spec.solver](spec)
