"""Scenario files: typed YAML schema, loading and validation.

A scenario is everything a run needs besides the algorithm, epsilon and seed:
the robot, its team (M agents), the cost, the bounds, the LQR weights, the
trigger and the solvers. Files are read with Drake's ``yaml_load_typed``
(strict about unknown keys) and validated here once, so that bad input fails
with one error naming the field before anything is simulated.
"""


import copy
import dataclasses
import hashlib
import math
from functools import lru_cache
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from tlqr_drake.core import conventions as reference_conventions
from tlqr_drake.core import model_check, yaml_checks
from tlqr_drake.core.conventions import ConventionsSpec
from tlqr_drake.core.errors import ScenarioError
from tlqr_drake.core.models import Integrator, RobotModel, plant_model, resolve_model
from tlqr_drake.core.solver_labels import ITERATION_CAP, SOLVERS, parse_solver_choice
from tlqr_drake.core.solver_options import solver_option_problem
from tlqr_drake.core.size_limits import LimitExceeded, SizeLimits
from tlqr_drake.core.triggers import TriggerSpec, check_trigger


# ----------------------------------------------------------------------------
# The YAML schema (what a file may say).


@dataclass
class AgentSpec:
    """One agent: its x_0 and its goal, in the robot's state order."""

    start: np.ndarray = field(default_factory=lambda: np.zeros(0))
    goal: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class CostSpec:
    """Weights W^x, W^u, W^x_f: a list is a diagonal, a list of lists a matrix."""

    state_weight: np.ndarray = field(default_factory=lambda: np.zeros(0))
    control_weight: np.ndarray = field(default_factory=lambda: np.zeros(0))
    terminal_weight: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class LqrSpec:
    """The T-LQR weights, separate from the cost (the paper's Q, R, Q_f)."""

    Q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    R: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Qf: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class EllipsoidSpec:
    """The set (p - center)' matrix (p - center) <= 1."""

    center: np.ndarray = field(default_factory=lambda: np.zeros(0))
    matrix: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class ObstacleSpec:
    """Penalty scale * sum_k exp(-[(p - o_k)' E_k (p - o_k) - 1])."""

    scale: float = 0.0
    ellipsoids: list[EllipsoidSpec] = field(default_factory=list)


@dataclass
class InteragentSpec:
    """Penalty scale * exp(-(|p_i - p_j|^2 - radius^2)) for each pair of agents."""

    scale: float = 0.0
    radius: float = 0.0


@dataclass
class SolverSpec:
    """One solver and its options, passed to Drake's SolverOptions as given.

    Options belong to the solver they were written for: a section that names
    another solver than the default's without ``options`` gets that solver's
    own defaults (Ipopt's tuned SPRAL settings; none for the others).

    Attributes:
        solver: ``ipopt``, ``snopt`` (Drake's), ``sqp`` (QP iterations to
            convergence, or ``max_iterations``) or ``rti`` (one QP).
        options: solver options by name; ``sqp``/``rti`` read
            ``max_iterations``, ``tolerance``, ``backtracks``, ``qp_solver``
            (``condensed``, ``clarabel`` or ``osqp``), ``hessian`` (``exact``,
            the default of ``sqp``, or ``gauss_newton``, that of ``rti``) and
            pass the rest to the QP solver.
    """

    solver: str = "ipopt"
    options: dict[str, float | int | str] = field(default_factory=dict)


def _default_initial_solver() -> SolverSpec:
    # SPRAL without scaling and with a small supernode size is 3-5x faster
    # than Ipopt's defaults on these small banded problems (measured for the car:
    # 0.11-0.19 s against 0.5-0.6 s per plan).
    return SolverSpec("ipopt", {"spral_scaling": "none", "spral_nemin": 8})


def _default_replan_solver() -> SolverSpec:
    # SQP iterated to its tolerance from the shifted plan (warm started): MPC is
    # the reference every algorithm is compared with, so it is solved exactly
    # (per run J equal to SNOPT's with tight tolerances, docs/performance.md).
    # A capped SQP (``sqp:N``) or ``rti`` is an opt-in approximation.
    return SolverSpec("sqp", {})


def _default_fallback_solver() -> SolverSpec:
    # SNOPT on the multiple-shooting program: converged, and it needs no
    # finite rollout of its guess (the shifted plan's states serve), so it
    # also plans where the plan in force runs away (an SQP, which rolls its
    # guess out, cannot start there). core/replan_guard.py.
    return SolverSpec("snopt", {})


@dataclass
class SolverSettings:
    """``initial`` solves the first nominal plan; ``replan`` every later plan;
    ``fallback`` re-solves a replan that failed or was rejected (core/replan_guard.py)."""

    initial: SolverSpec = field(default_factory=_default_initial_solver)
    replan: SolverSpec = field(default_factory=_default_replan_solver)
    fallback: SolverSpec = field(default_factory=_default_fallback_solver)


@dataclass
class RobotSpec:
    """A robot from a URDF/SDF: ``robot: {model: package://drake/...}`` or a file path."""

    model: str = ""


@dataclass
class IntegratorSpec:
    """How a continuous-time robot is stepped over dt (core/models/integrators.py).

    Attributes:
        method: ``euler``, ``semi_implicit_euler`` or ``rk4``; empty: the
            model's own (rk4 unless the model says otherwise).
        substeps: equal substeps per dt.
    """

    method: str = ""
    substeps: int = 1


@dataclass
class ScenarioSpec:
    """The file's top level."""

    #: A registered name, ``module:attribute``, or a map naming a URDF/SDF.
    robot: RobotSpec | str = ""
    integrator: IntegratorSpec = field(default_factory=IntegratorSpec)
    description: str = ""
    #: The time step [s]. NaN stands for "not given": a missing step is an
    #: error, not a default.
    dt: float = math.nan
    #: T, the number of steps of the run and of the nominal plan.
    horizon: int = 0
    #: The robot's constants by name (exactly the model's parameter_names).
    parameters: dict[str, float] = field(default_factory=dict)
    #: One start and goal state per agent.
    agents: list[AgentSpec] = field(default_factory=list)
    #: Bounds on every control (and the noise scale u_max = max |bound|).
    control_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    control_upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: |u_t - u_{t-1}| per input (none given: no rate limit).
    rate_limit: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: Box on every planned state (x_1 .. x_H); .inf entries (or none given): unbounded.
    state_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    state_upper: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: The control the cost is measured from, W^u on (u - u_ref) (default: zero).
    u_ref: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: A run with J/Jbar above this is stored ``diverged``, not ``ok``. 100: a
    #: working controller's runs stay far below it (the car's and the trailers'
    #: cells at eps = 1 average under 10 and 3), the issue's broken arm runs
    #: were 109-659; .inf never calls a run diverged by its cost.
    divergence_ratio: float = 100.0
    #: A run whose state leaves the state box by more than this fraction of
    #: the box's width (per state) is stored ``diverged``.
    state_bound_margin: float = 0.5
    cost: CostSpec = field(default_factory=CostSpec)
    lqr: LqrSpec = field(default_factory=LqrSpec)
    obstacles: ObstacleSpec = field(default_factory=ObstacleSpec)
    interagent: InteragentSpec = field(default_factory=InteragentSpec)
    trigger: TriggerSpec = field(default_factory=TriggerSpec)
    #: H_c, the plan horizon of the short-horizon algorithms (MPC-SH).
    control_horizon: int = 7
    solvers: SolverSettings = field(default_factory=SolverSettings)
    #: The paper's rules unless a switch names the authors' code's (core/conventions.py).
    conventions: ConventionsSpec = field(default_factory=ConventionsSpec)


#: What one entry of a list section is, for ``Scenario.replace`` given dicts.
_SECTION_ITEMS = {"agents": AgentSpec, "ellipsoids": EllipsoidSpec}


# ----------------------------------------------------------------------------
# The validated scenario (what the code uses).


@dataclass(frozen=True)
class Ellipsoid:
    center: np.ndarray
    matrix: np.ndarray


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: full matrices, checked shapes and ranges.

    The YAML ``text`` is the one source of truth: every other field is derived
    from it when the object is made, ``hash`` is its sha256, and workers
    rebuild the scenario from it. Derived fields cannot be passed in, so
    ``dataclasses.replace(scenario, horizon=50)`` is refused; make variants
    with ``scenario.replace(horizon=50)``, which writes the changed fields
    back to text (Drake's ``yaml_dump_typed``) and parses that.

    Arrays are indexed by agent first: ``starts[j]`` is agent j's x_0.
    Equality and hashing are by identity (planners are cached per object);
    ``parse_scenario`` returns the same object for the same text.
    """

    name: str
    text: str
    #: Where the model comes from given the ``robot`` field (None: the registry or
    #: an import of module:attribute); a store's reader passes one that never imports.
    resolve: Any = field(default=None, repr=False)
    hash: str = field(init=False)
    #: The parsed file (read-only: change a scenario with ``replace``).
    spec: "ScenarioSpec" = field(init=False, repr=False)
    description: str = field(init=False)
    model: RobotModel = field(init=False)
    parameters: np.ndarray = field(init=False)
    dt: float = field(init=False)
    horizon: int = field(init=False)
    starts: np.ndarray = field(init=False)
    goals: np.ndarray = field(init=False)
    control_lower: np.ndarray = field(init=False)
    control_upper: np.ndarray = field(init=False)
    rate_limit: np.ndarray | None = field(init=False)
    state_lower: np.ndarray = field(init=False)
    state_upper: np.ndarray = field(init=False)
    u_ref: np.ndarray = field(init=False)
    divergence_ratio: float = field(init=False)
    state_bound_margin: float = field(init=False)
    state_weight: np.ndarray = field(init=False)
    control_weight: np.ndarray = field(init=False)
    terminal_weight: np.ndarray = field(init=False)
    lqr_Q: np.ndarray = field(init=False)
    lqr_R: np.ndarray = field(init=False)
    lqr_Qf: np.ndarray = field(init=False)
    obstacle_scale: float = field(init=False)
    obstacles: tuple[Ellipsoid, ...] = field(init=False)
    interagent_scale: float = field(init=False)
    interagent_radius: float = field(init=False)
    trigger: TriggerSpec = field(init=False)
    control_horizon: int = field(init=False)
    solvers: SolverSettings = field(init=False)
    conventions: ConventionsSpec = field(init=False)

    def __post_init__(self) -> None:
        _yaml(yaml_checks.check_structure, self.text, self.name)
        _yaml(lambda text: yaml_checks.check_schema(text, ScenarioSpec), self.text, self.name)
        try:
            # A map the text gives replaces the default map (solver options
            # included), so what the text says is all there is.
            spec = yaml_load_typed(schema=ScenarioSpec, data=self.text,
                                   retain_map_defaults=False)
        except yaml.YAMLError as error:
            raise ScenarioError(f"scenario {self.name}: {yaml_checks.describe(error)}") from None
        except (RuntimeError, ValueError, TypeError) as error:
            raise ScenarioError(
                f"scenario {self.name}: {' '.join(str(error).split())}") from None
        _own_solver_options(spec, self.text)
        derived = _validate(spec, self.name, self.resolve)
        derived.update(hash=hashlib.sha256(self.text.encode()).hexdigest(), spec=spec)
        for key, value in derived.items():
            object.__setattr__(self, key, value)

    def replace(self, *, name: str | None = None, **changes: Any) -> "Scenario":
        """A variant with some file fields changed; its text and hash follow from them.

        Keys are the scenario file's top-level fields. A nested section takes a
        dict of the sub-fields to change, e.g.
        ``car.replace(horizon=50, trigger={"threshold": 0.05}, lqr={"R": [10, 100]})``.
        The variant is validated like a file (errors name the field).

        Args:
            name: the variant's name (default: this scenario's).
            changes: field -> new value.
        """
        spec = _changed(copy.deepcopy(self.spec), changes, prefix="")
        return parse_scenario(yaml_dump_typed(spec), name=self.name if name is None else name,
                              resolve=self.resolve)

    @property
    def num_agents(self) -> int:
        return self.starts.shape[0]

    @property
    def noise_scale(self) -> np.ndarray:
        """u_max per input: noise is eps * u_max * N(0, I) (the paper's w_t)."""
        return np.maximum(np.abs(self.control_lower), np.abs(self.control_upper))


SOLVER_ROLES = ("initial", "replan", "fallback")
#: The QP solvers of ``sqp``/``rti`` (option ``qp_solver``; the first is the default).
QP_SOLVERS = ("condensed", "clarabel", "osqp")
#: The SQP subproblem's Hessian (option ``hessian``): the objective's own
#: (Newton, condensed QP only) or the Gauss-Newton model.
HESSIANS = ("exact", "gauss_newton")


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in tlqr_drake/scenarios."""
    folder = resources.files("tlqr_drake.scenarios")
    # Beside each scenario may lie <name>.report.yaml (its claims): not a scenario.
    return sorted(p.name[:-5] for p in folder.iterdir()
                  if p.name.endswith(".yaml") and not p.name.endswith(".report.yaml"))


def load_scenario(name_or_path: str | Path, *,
                  limits: SizeLimits | None = SizeLimits()) -> Scenario:
    """Load a shipped scenario by name (``car``) or any scenario file by path.

    Args:
        name_or_path: a shipped name or a YAML file.
        limits: size bounds checked before the file is expanded; None: none.
    """
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ScenarioError(f"scenario: no such file {str(path)!r}")
        if limits is not None:
            limits.check("file_bytes", f"scenario {path.name}", path.stat().st_size, " bytes")
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            raise ScenarioError(f"scenario {path.name}: not a UTF-8 text file") from None
        return parse_scenario(text, name=path.stem, limits=limits)
    name = str(name_or_path)
    if name not in list_scenarios():
        raise ScenarioError(
            f"scenario: unknown scenario {name!r}; shipped: {list_scenarios()}")
    text = resources.files("tlqr_drake.scenarios").joinpath(name + ".yaml").read_text()
    return parse_scenario(text, name=name, limits=limits)


def parse_scenario(text: str, name: str = "scenario", *,
                   limits: SizeLimits | None = None, resolve: Any = None) -> Scenario:
    """Parse and validate scenario YAML text (the same object for the same text).

    Args:
        text: the YAML.
        name: what error messages and the store call it.
        limits: size bounds (T, agents, YAML values); None checks none, which
            is what workers do with a scenario the parent already accepted.
        resolve: ``robot`` field -> RobotModel (None: ``resolve_robot``, which
            imports a module:attribute); such a scenario is not cached.
    """
    try:
        if limits is not None:
            limits.check("yaml_values", f"scenario {name}",
                         _yaml(yaml_checks.expanded_size, text, name), " YAML values")
        scenario = _parse(text, name) if resolve is None else Scenario(name, text, resolve)
        if limits is not None:
            limits.check("horizon", "horizon", scenario.horizon, " steps")
            limits.check("horizon", "control_horizon", scenario.control_horizon, " steps")
            limits.check("agents", "agents", scenario.num_agents, " agents")
    except LimitExceeded as error:
        raise ScenarioError(str(error)) from None
    return scenario


def _yaml(check, text: str, name: str):
    """Run a yaml_checks function, its YamlProblem as a ScenarioError naming the file."""
    try:
        return check(text)
    except yaml_checks.YamlProblem as error:
        raise ScenarioError(f"scenario {name}: {error}") from None


@lru_cache(maxsize=64)
def _parse(text: str, name: str) -> Scenario:
    return Scenario(name=name, text=text)


def _changed(spec: Any, changes: dict[str, Any], prefix: str) -> Any:
    """``spec`` (a schema dataclass) with ``changes`` applied; nested dicts recurse."""
    fields = {f.name for f in dataclasses.fields(spec)}
    updates = {}
    for key, value in changes.items():
        if key not in fields:
            raise ScenarioError(
                f"{prefix}{key}: not a scenario field; fields here: {sorted(fields)}")
        current = getattr(spec, key)
        if isinstance(value, dict) and dataclasses.is_dataclass(current):
            value = _changed(current, value, prefix=f"{prefix}{key}.")
        elif isinstance(value, dict) and isinstance(current, dict) and key == "parameters":
            value = {**current, **value}      # change some constants, keep the others
        elif isinstance(current, list) and value and isinstance(value[0], dict):
            item = _SECTION_ITEMS[key]
            value = [_changed(item(), entry, prefix=f"{prefix}{key}[{k}].")
                     for k, entry in enumerate(value)]
        elif isinstance(current, np.ndarray):
            value = np.asarray(value, dtype=float)
        updates[key] = value
    if (isinstance(spec, SolverSpec) and "options" not in changes
            and updates.get("solver", spec.solver) != spec.solver):
        # Options belong to the solver they were written for.
        updates["options"] = default_solver_options(updates["solver"])
    return dataclasses.replace(spec, **updates)


def _validate(spec: ScenarioSpec, name: str, resolve=None) -> dict[str, Any]:
    try:
        model = _robot_model(spec, resolve or resolve_robot)
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    n, m = model.num_states, model.num_inputs

    given, expected = set(spec.parameters), set(model.parameter_names)
    if given != expected:
        raise ScenarioError(
            f"parameters: robot {model.name!r} takes exactly {sorted(expected)}, "
            f"got {sorted(given)}")
    for key in model.parameter_names:
        if not math.isfinite(spec.parameters[key]):
            raise ScenarioError(
                f"parameters.{key}: must be finite, got {spec.parameters[key]}")
    for key in model.positive_parameters:
        if not spec.parameters[key] > 0:
            raise ScenarioError(
                f"parameters.{key}: must be > 0, got {spec.parameters[key]}")
    parameters = np.array([float(spec.parameters[k]) for k in model.parameter_names])

    if math.isnan(spec.dt):
        raise ScenarioError("dt: missing (or NaN); the time step in seconds, > 0")
    if not 0 < spec.dt < math.inf:
        raise ScenarioError(f"dt: must be > 0 seconds and finite, got {spec.dt}")
    if spec.horizon < 1:
        raise ScenarioError(f"horizon: must be >= 1 steps, got {spec.horizon}")
    if not 1 <= spec.control_horizon:
        raise ScenarioError(f"control_horizon: must be >= 1 steps, got {spec.control_horizon}")

    if not spec.agents:
        raise ScenarioError("agents: a team needs at least one agent, got none")
    starts = np.array([_vector(f"agents[{j}].start", a.start, n)
                       for j, a in enumerate(spec.agents)])
    goals = np.array([_vector(f"agents[{j}].goal", a.goal, n)
                      for j, a in enumerate(spec.agents)])
    # Labelled point-to-point: no two agents may start, or end, at one place.
    for field_name, points in (("start", starts), ("goal", goals)):
        positions = points[:, list(model.position_indices)]
        for i in range(len(points)):
            for j in range(i):
                if np.allclose(positions[i], positions[j]):
                    raise ScenarioError(
                        f"agents[{i}].{field_name}: same position as agents[{j}]."
                        f"{field_name} ({positions[i].tolist()}); agents must be apart")
    if np.allclose(starts, goals):
        raise ScenarioError(
            "agents[0].goal: every agent starts at its goal, so the nominal cost Jbar "
            "is 0 and J/Jbar is undefined; move a goal")

    try:
        if resolve is None:  # a store's description has no dynamics to probe
            model_check.probe(model, parameters, starts[0], float(spec.dt))
    except model_check.ModelError as error:
        raise ScenarioError(str(error)) from None

    lower = _vector("control_lower", spec.control_lower, m)
    upper = _vector("control_upper", spec.control_upper, m)
    bad = np.flatnonzero(lower > upper)
    if bad.size:
        k = bad[0]
        raise ScenarioError(
            f"control_lower[{k}] ({model.input_names[k]}): {lower[k]} exceeds "
            f"control_upper[{k}] = {upper[k]}")
    rate = None
    if np.size(spec.rate_limit):
        rate = _vector("rate_limit", spec.rate_limit, m)
        if np.any(rate <= 0):
            raise ScenarioError(f"rate_limit: every entry must be > 0, got {rate.tolist()}")

    state_lower, state_upper = _state_box(spec, model)
    for field_name, points in (("start", starts), ("goal", goals)):
        for j, point in enumerate(points):
            outside = np.flatnonzero((point < state_lower) | (point > state_upper))
            if outside.size:
                k = outside[0]
                raise ScenarioError(
                    f"agents[{j}].{field_name}[{k}] ({model.state_names[k]}): {point[k]} is "
                    f"outside [state_lower, state_upper] = [{state_lower[k]}, {state_upper[k]}]")
    u_ref = (_vector("u_ref", spec.u_ref, m) if np.size(spec.u_ref) else np.zeros(m))
    if not 1 < spec.divergence_ratio <= math.inf:
        raise ScenarioError(f"divergence_ratio: must be > 1 (J/Jbar above it is diverged; "
                            f".inf: never), got {spec.divergence_ratio}")
    if not 0 <= spec.state_bound_margin <= math.inf:
        raise ScenarioError(f"state_bound_margin: must be >= 0 (a fraction of each state's "
                            f"box width; .inf: never), got {spec.state_bound_margin}")

    wx = _weight("cost.state_weight", spec.cost.state_weight, n, definite=False)
    wu = _weight("cost.control_weight", spec.cost.control_weight, m, definite=True)
    wf = _weight("cost.terminal_weight", spec.cost.terminal_weight, n, definite=False)
    try:
        reference_conventions.check_conventions(spec.conventions)
    except ValueError as error:
        raise ScenarioError(str(error)) from None
    wf = reference_conventions.terminal_weight(spec.conventions, wx, wf)
    q = _weight("lqr.Q", spec.lqr.Q, n, definite=False)
    r = _weight("lqr.R", spec.lqr.R, m, definite=True)
    qf = _weight("lqr.Qf", spec.lqr.Qf, n, definite=False)

    obstacles = []
    if not 0 <= spec.obstacles.scale < math.inf:
        raise ScenarioError(f"obstacles.scale: must be >= 0 and finite, "
                            f"got {spec.obstacles.scale}")
    dim = len(model.position_indices)
    for k, e in enumerate(spec.obstacles.ellipsoids):
        center = _vector(f"obstacles.ellipsoids[{k}].center", e.center, dim)
        matrix = _weight(f"obstacles.ellipsoids[{k}].matrix", e.matrix, dim, definite=True)
        obstacles.append(Ellipsoid(center, matrix))
    if not (0 <= spec.interagent.scale < math.inf and 0 <= spec.interagent.radius < math.inf):
        raise ScenarioError(
            f"interagent: scale and radius must be >= 0 and finite, got "
            f"{spec.interagent.scale} and {spec.interagent.radius}")

    # The trigger section checks itself (tlqr_drake.core.triggers); a variant
    # made by Scenario.replace keeps the rule an older ``reference:`` named.
    spec.trigger = trigger = check_trigger(spec.trigger)
    for role in SOLVER_ROLES:
        check_solver(f"solvers.{role}", getattr(spec.solvers, role))

    return dict(
        description=spec.description, model=model, parameters=parameters,
        dt=float(spec.dt), horizon=int(spec.horizon), starts=starts, goals=goals,
        control_lower=lower, control_upper=upper, rate_limit=rate,
        state_lower=state_lower, state_upper=state_upper, u_ref=u_ref,
        divergence_ratio=float(spec.divergence_ratio),
        state_bound_margin=float(spec.state_bound_margin),
        state_weight=wx, control_weight=wu, terminal_weight=wf,
        lqr_Q=q, lqr_R=r, lqr_Qf=qf,
        obstacle_scale=float(spec.obstacles.scale), obstacles=tuple(obstacles),
        interagent_scale=float(spec.interagent.scale),
        interagent_radius=float(spec.interagent.radius),
        trigger=trigger, control_horizon=int(spec.control_horizon), solvers=spec.solvers,
        conventions=spec.conventions)


def resolve_robot(reference: "RobotSpec | str") -> RobotModel:
    """The model ``robot:`` names: a URDF/SDF map, a registered name or ``module:attribute``."""
    if isinstance(reference, RobotSpec):
        return plant_model(reference.model)
    return resolve_model(reference)


def _robot_model(spec: ScenarioSpec, resolve) -> RobotModel:
    """The robot ``robot:`` names, stepped by the ``integrator:`` section where it has one."""
    model = resolve(spec.robot)
    given = spec.integrator
    if given.method or given.substeps != 1:
        model = model.with_integrator(Integrator(given.method or model.integrator.method,
                                                 given.substeps))
    return model


def default_solver_options(solver: str) -> dict:
    """The options a solver gets when a scenario or the command line names it
    without options (Ipopt's tuned SPRAL settings; none for the others)."""
    return dict(_default_initial_solver().options) if solver == "ipopt" else {}


def _own_solver_options(spec: ScenarioSpec, text: str) -> None:
    """Options belong to the solver they were written for: a ``solvers.<role>``
    that names another solver than the default's without ``options`` gets that
    solver's default options, not the default solver's."""
    given = (yaml.safe_load(text) or {}).get("solvers") or {}
    defaults = SolverSettings()
    for role in SOLVER_ROLES:
        section = given.get(role) if isinstance(given, dict) else None
        if not isinstance(section, dict) or "options" in section:
            continue
        chosen = getattr(spec.solvers, role)
        if chosen.solver != getattr(defaults, role).solver:
            chosen.options = default_solver_options(chosen.solver)


def with_solvers(scenario: Scenario, initial: str | None = None,
                 replan: str | None = None) -> Scenario:
    """The scenario with its initial and/or replan solver set, as new text.

    A choice is ``snopt``, ``ipopt``, ``sqp`` (iterated to its tolerance),
    ``sqp:N`` (at most N iterations) or ``rti`` (``solver_labels``). The
    override is written into the scenario's YAML (so workers, which rebuild
    scenarios from text, and the manifest's hash see it). The same solver as
    the scenario's keeps the scenario's other options (e.g. tuned Ipopt
    settings) and takes the choice's iteration cap, none for ``sqp``; another
    solver gets its default options (Ipopt's tuned SPRAL settings, none for
    the others).

    Raises:
        ScenarioError: an unknown solver name or a malformed cap.
    """
    if initial is None and replan is None:
        return scenario
    spec = yaml_load_typed(schema=ScenarioSpec, data=scenario.text, retain_map_defaults=False)
    for role, choice in (("initial", initial), ("replan", replan)):
        if choice is None:
            continue
        try:
            name, cap = parse_solver_choice(choice, f"--{role}-solver")
        except ValueError as error:
            raise ScenarioError(str(error)) from None
        current = getattr(spec.solvers, role)
        if current.solver == name:
            options = {k: v for k, v in current.options.items() if k != ITERATION_CAP}
        else:
            options = default_solver_options(name)
        if cap is not None:
            options[ITERATION_CAP] = cap
        replacement = SolverSpec(name, options)
        check_solver(f"--{role}-solver", replacement)
        setattr(spec.solvers, role, replacement)
    return parse_scenario(yaml_dump_typed(spec), name=scenario.name)


def check_solver(where: str, spec: SolverSpec) -> None:
    """A known solver whose options it takes: Ipopt's and SNOPT's probed by one
    solve; ``sqp``/``rti``'s own options checked for type and range.

    Raises:
        ScenarioError: naming ``where`` (e.g. ``solvers.replan``) and the option.
    """
    if spec.solver not in SOLVERS:
        raise ScenarioError(f"{where}.solver: {spec.solver!r} not in {SOLVERS}")
    if spec.solver not in ("sqp", "rti"):
        problem = solver_option_problem(spec.solver, tuple(sorted(spec.options.items())))
        if problem:
            raise ScenarioError(f"{where}.options: {problem}")
        return
    options = spec.options
    if "max_iterations" in options:
        value = options["max_iterations"]
        if spec.solver == "rti":
            raise ScenarioError(f"{where}.options.max_iterations: rti takes exactly one "
                                "iteration; use solver sqp for more")
        if not (isinstance(value, int) and value >= 1):
            raise ScenarioError(
                f"{where}.options.max_iterations: must be an integer >= 1, got {value!r}")
    for key in ("tolerance",):
        if key in options and not (isinstance(options[key], (int, float))
                                   and options[key] > 0):
            raise ScenarioError(f"{where}.options.{key}: must be > 0, got {options[key]!r}")
    if "backtracks" in options and not (isinstance(options["backtracks"], int)
                                        and options["backtracks"] >= 0):
        raise ScenarioError(f"{where}.options.backtracks: must be an integer >= 0, "
                            f"got {options['backtracks']!r}")
    if options.get("qp_solver", QP_SOLVERS[0]) not in QP_SOLVERS:
        raise ScenarioError(f"{where}.options.qp_solver: {options['qp_solver']!r} not in "
                            f"{QP_SOLVERS}")
    if "hessian" in options:
        if options["hessian"] not in HESSIANS:
            raise ScenarioError(f"{where}.options.hessian: {options['hessian']!r} not in "
                                f"{HESSIANS}")
        if options["hessian"] == "exact" and options.get("qp_solver",
                                                         QP_SOLVERS[0]) != QP_SOLVERS[0]:
            raise ScenarioError(f"{where}.options.hessian: exact needs qp_solver "
                                f"{QP_SOLVERS[0]}; {options['qp_solver']} takes gauss_newton")


def _state_box(spec: ScenarioSpec, model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) of the planned states; -inf/+inf where the file gives none."""
    n = model.num_states
    box = []
    for name, value, side in (("state_lower", spec.state_lower, -1.0),
                              ("state_upper", spec.state_upper, 1.0)):
        array = np.asarray(value, dtype=float)
        if array.size == 0:
            box.append(np.full(n, side * math.inf))
            continue
        if array.shape != (n,):
            raise ScenarioError(f"{name}: expected {n} numbers (one per state, .inf for "
                                f"none), got shape {array.shape}")
        if np.any(np.isnan(array)) or np.any(array == -side * math.inf):
            raise ScenarioError(f"{name}: entries must be numbers or {side * math.inf:+} "
                                f"(unbounded), got {array.tolist()}")
        box.append(array)
    lower, upper = box
    bad = np.flatnonzero(lower >= upper)
    if bad.size:
        k = bad[0]
        raise ScenarioError(f"state_lower[{k}] ({model.state_names[k]}): {lower[k]} is not "
                            f"below state_upper[{k}] = {upper[k]}")
    return lower, upper


def _vector(name: str, value: np.ndarray, size: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.size == 0:
        raise ScenarioError(f"{name}: missing; expected {size} numbers")
    if array.shape != (size,):
        raise ScenarioError(f"{name}: expected {size} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ScenarioError(f"{name}: entries must be finite, got {array.tolist()}")
    return array


def _weight(name: str, value: np.ndarray, size: int, definite: bool) -> np.ndarray:
    """A weight matrix from a diagonal (list) or a full matrix (list of lists)."""
    array = np.asarray(value, dtype=float)
    if array.shape == (size,):
        array = np.diag(array)
    if array.shape != (size, size):
        raise ScenarioError(
            f"{name}: expected {size} diagonal entries or a {size}x{size} matrix, "
            f"got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ScenarioError(f"{name}: entries must be finite (no .inf or .nan), "
                            f"got {array.tolist()}")
    if not np.allclose(array, array.T):
        raise ScenarioError(f"{name}: must be symmetric")
    smallest = float(np.linalg.eigvalsh(array).min())
    tolerance = 1e-12 * max(1.0, float(np.abs(array).max()))
    if definite and smallest <= tolerance:
        raise ScenarioError(
            f"{name}: must be positive definite, smallest eigenvalue {smallest:g}")
    if not definite and smallest < -tolerance:
        raise ScenarioError(
            f"{name}: must be positive semidefinite, smallest eigenvalue {smallest:g}")
    return array
