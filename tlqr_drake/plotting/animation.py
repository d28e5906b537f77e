"""Meshcat animations of runs, exported as one self-contained HTML page.

Why Meshcat: it is how Drake's users look at robots, and a recording published
to it exports (``StaticHtml``) as a page that plays in any browser with no
server. The page is made in the calling process from states a run already
produced (a ``SimulationResult`` or a stored sweep's run), never inside a
simulation or a sweep worker: Meshcat must be used from the thread that
created it.

One recording frame per time step (the recording's rate is 1 / dt), so frame k
shows x_k. Several runs on the same noise (one per algorithm) are laid out side
by side as panes along x, left to right in the order given; a legend on the page
names them.
"""

from __future__ import annotations

import html
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Cylinder, Ellipsoid, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform

from tlqr_drake.core.scenario import Scenario
from tlqr_drake.diagrams.simulate import SimulationResult
from tlqr_drake.plotting.plant_drawing import PlantScene, kinematics
from tlqr_drake.plotting.robot_drawings import Drawing, draw_robot, transform

#: Matplotlib's default cycle (tab10), so pages and figures agree on colours.
PALETTE = ((0.122, 0.467, 0.706), (1.0, 0.498, 0.055), (0.173, 0.627, 0.173),
           (0.839, 0.153, 0.157), (0.580, 0.404, 0.741), (0.549, 0.337, 0.294),
           (0.890, 0.467, 0.761), (0.498, 0.498, 0.498))
OBSTACLE = Rgba(0.55, 0.55, 0.55, 0.75)
NOMINAL = Rgba(0.1, 0.1, 0.1, 1.0)
REPLAN = Rgba(1.0, 0.85, 0.0, 1.0)
ROOT = "/tlqr"


class AnimationError(RuntimeError):
    """Meshcat could not start, or the runs cannot be drawn together."""


@dataclass(frozen=True)
class AnimatedRun:
    """What one pane shows: a run's states, its nominal and its replans.

    Attributes:
        name: a short key, used in the scene's paths (the algorithm's name).
        label: the legend's text for the pane (the algorithm's display name).
        states: (N, M, n) actual states, states[k] = x_k.
        nominal_states: (N, M, n) the nominal plan.
        replan_steps: steps t at which a new plan was adopted (from x_{t+1}).
        summary: a line for the legend, e.g. the cost ratio and replans.
    """

    name: str
    label: str
    states: np.ndarray
    nominal_states: np.ndarray
    replan_steps: tuple[int, ...] = ()
    summary: str = ""

    @classmethod
    def from_result(cls, result: SimulationResult, label: str) -> "AnimatedRun":
        return cls(name=result.algorithm, label=label, states=result.states,
                   nominal_states=result.nominal_states,
                   replan_steps=tuple(result.replan_steps),
                   summary=f"J/Jbar {result.J / result.Jbar:.3f}, "
                           f"{len(result.replan_steps)} replans")


@dataclass(frozen=True)
class SceneLayout:
    """Where each pane sits and how big things are drawn; tests read it.

    Attributes:
        offsets: (P, 3) translation of each pane's origin in the scene.
        unit: a length [m] that sizes markers (1/60 of the scene's extent).
        frames: number of recorded frames (N, one per time step).
        fps: recording frames per second (1 / dt).
        agent_paths: [pane][agent] Meshcat path of each robot's root frame.
    """

    offsets: np.ndarray
    unit: float
    frames: int
    fps: float
    agent_paths: list[list[str]] = field(default_factory=list)


def agent_color(scenario: Scenario, pane: int, agent: int) -> Rgba:
    """A team's agents by their colour; a single robot by its pane's."""
    r, g, b = PALETTE[(agent if scenario.num_agents > 1 else pane) % len(PALETTE)]
    return Rgba(r, g, b, 1.0)


def _positions(scenario: Scenario, states: np.ndarray) -> np.ndarray:
    """(..., 3) positions from states (..., n); planar robots at z = 0.

    A plant robot's position is its last body's place in the world (plant_drawing.py).
    """
    if scenario.model.model_url:
        return kinematics(scenario.model.model_url).tip_positions(np.asarray(states, float))
    indices = scenario.model.position_indices[:3]
    out = np.zeros(states.shape[:-1] + (3,))
    for axis, index in enumerate(indices):
        out[..., axis] = states[..., index]
    return out


def _ellipsoid_axes(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes and a proper rotation of {p : p' E p <= 1}."""
    values, vectors = np.linalg.eigh(matrix)
    if np.linalg.det(vectors) < 0:
        vectors[:, -1] *= -1
    return 1.0 / np.sqrt(values), vectors


def scene_box(scenario: Scenario, runs: Sequence[AnimatedRun]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners (3,) of everything a pane draws (scene coordinates)."""
    points = [_positions(scenario, r.states).reshape(-1, 3) for r in runs]
    points += [_positions(scenario, r.nominal_states).reshape(-1, 3) for r in runs]
    points += [_positions(scenario, scenario.starts), _positions(scenario, scenario.goals)]
    for obstacle in scenario.obstacles:
        axes, vectors = _ellipsoid_axes(obstacle.matrix)
        reach = np.abs(vectors) @ axes
        center = np.zeros(3)
        center[:len(obstacle.center)] = obstacle.center
        points.append(np.array([center - _pad3(reach), center + _pad3(reach)]))
    allpoints = np.concatenate(points)
    return allpoints.min(axis=0), allpoints.max(axis=0)


def _pad3(vector: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    out[:len(vector)] = vector
    return out


def layout(scenario: Scenario, runs: Sequence[AnimatedRun]) -> SceneLayout:
    """Pane offsets (side by side along x, 15% apart) and the marker size."""
    low, high = scene_box(scenario, runs)
    extent = float(np.max(high - low)) or 1.0
    width = float(high[0] - low[0]) or extent
    offsets = np.array([[k * 1.15 * width, 0.0, 0.0]
                        for k in range(len(runs))])
    frames = runs[0].states.shape[0]
    paths = [[f"{ROOT}/{run.name}/agent{j}" for j in range(run.states.shape[1])]
             for run in runs]
    return SceneLayout(offsets=offsets, unit=extent / 60.0, frames=frames,
                       fps=1.0 / scenario.dt, agent_paths=paths)


def check_runs(scenario: Scenario, runs: Sequence[AnimatedRun]) -> None:
    """Raise AnimationError unless every run fits the scenario and the others."""
    if not runs:
        raise AnimationError("nothing to animate: no runs given")
    names = [run.name for run in runs]
    if len(set(names)) != len(names):
        raise AnimationError(f"each pane needs its own name, got {names}")
    shape = (scenario.horizon + 1, scenario.num_agents, scenario.model.num_states)
    for run in runs:
        for what, array in (("states", run.states), ("nominal_states", run.nominal_states)):
            if np.shape(array) != shape:
                raise AnimationError(
                    f"{run.name}: {what} has shape {np.shape(array)}, the scenario's "
                    f"runs have {shape} (steps + 1, agents, states)")
        if not np.all(np.isfinite(run.states)):
            raise AnimationError(f"{run.name}: the states are not finite (diverged run)")


def start_meshcat() -> Meshcat:
    """A Meshcat on a free local port, or AnimationError saying why not.

    Its "listening at http://localhost:..." notice is held back: the page is
    exported, nobody connects to that server.
    """
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))
    try:
        return Meshcat(MeshcatParams(host="localhost"))
    except RuntimeError as error:
        message = str(error).strip().splitlines()[0] if str(error).strip() else "no reason given"
        raise AnimationError(f"Meshcat could not start: {message}") from None
    finally:
        logger.setLevel(level)


def _rigid(matrix: np.ndarray) -> RigidTransform:
    return RigidTransform(np.asarray(matrix))


def _segment(start: np.ndarray, end: np.ndarray) -> tuple[float, np.ndarray]:
    """Length and pose of a cylinder (axis z) from ``start`` to ``end``."""
    direction = end - start
    length = float(np.linalg.norm(direction))
    if length < 1e-9:
        return 1e-6, transform(translation=start)
    z = direction / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rotation = np.column_stack([x, np.cross(z, x), z])
    return length, transform(rotation, 0.5 * (start + end))


def _set_visible_from(meshcat: Meshcat, path: str, frame: int, frames: int,
                      fps: float) -> None:
    """Hidden before ``frame``, shown from it on (keyframes at 0 and at ``frame``)."""
    meshcat.SetProperty(path, "visible", False)
    meshcat.SetProperty(path, "visible", frame == 0, time_in_recording=0.0)
    if 0 < frame < frames:
        meshcat.SetProperty(path, "visible", True, time_in_recording=frame / fps)


def _add_static(meshcat: Meshcat, scenario: Scenario, pane: str, scene: SceneLayout,
                pane_index: int, run: AnimatedRun) -> None:
    """Obstacles, starts, goals and the nominal of one pane (not animated)."""
    u = scene.unit
    for k, obstacle in enumerate(scenario.obstacles):
        axes, vectors = _ellipsoid_axes(obstacle.matrix)
        if len(axes) == 2:  # a planar obstacle: half its short semi-axis high
            axes = np.append(axes, 0.5 * axes.min())
            vectors = np.block([[vectors, np.zeros((2, 1))], [np.zeros((1, 2)), np.ones((1, 1))]])
        path = f"{pane}/obstacles/{k}"
        meshcat.SetObject(path, Ellipsoid(*axes), OBSTACLE)
        meshcat.SetTransform(path, _rigid(transform(vectors, _pad3(obstacle.center))))
    starts = _positions(scenario, scenario.starts)
    goals = _positions(scenario, scenario.goals)
    nominal = _positions(scenario, run.nominal_states)
    for j in range(scenario.num_agents):
        color = agent_color(scenario, pane_index, j)
        meshcat.SetObject(f"{pane}/starts/{j}", Sphere(0.8 * u), Rgba(0.3, 0.3, 0.3, 1.0))
        meshcat.SetTransform(f"{pane}/starts/{j}", _rigid(transform(translation=starts[j])))
        meshcat.SetObject(f"{pane}/goals/{j}", Sphere(1.6 * u),
                          Rgba(color.r(), color.g(), color.b(), 0.5))
        meshcat.SetTransform(f"{pane}/goals/{j}", _rigid(transform(translation=goals[j])))
        meshcat.SetLine(f"{pane}/nominal/{j}", nominal[:, j].T + [[0], [0], [0.01]],
                        line_width=2.0, rgba=NOMINAL)


def _add_robot(meshcat: Meshcat, scenario: Scenario, path: str, drawing: Drawing,
               color: Rgba) -> None:
    """Every shape of one robot, and the fixed poses of its parts."""
    for part in drawing.parts:
        node = f"{path}/{part.path}"
        if part.shape is not None:
            meshcat.SetObject(node, part.shape, part.color or color)
        if not part.animated:
            meshcat.SetTransform(node, _rigid(part.pose))
    if scenario.num_agents > 1 and scenario.interagent_radius > 0:
        # Another agent's centre inside this disc counts as too close.
        meshcat.SetObject(f"{path}/r_thresh", Cylinder(scenario.interagent_radius, 0.005),
                          Rgba(color.r(), color.g(), color.b(), 0.2))
        meshcat.SetTransform(f"{path}/r_thresh", _rigid(transform(translation=[0, 0, 0.003])))


def record(meshcat: Meshcat, scenario: Scenario, runs: Sequence[AnimatedRun]) -> SceneLayout:
    """Draw and record the runs (side by side) into ``meshcat``; publish the recording."""
    check_runs(scenario, runs)
    scene = layout(scenario, runs)
    parameters = dict(zip(scenario.model.parameter_names, scenario.parameters))
    size = 2.0 * scene.unit
    drawings: list[list[Drawing | PlantScene]] = []
    for p, run in enumerate(runs):
        pane = f"{ROOT}/{run.name}"
        meshcat.SetTransform(pane, _rigid(transform(translation=scene.offsets[p])))
        _add_static(meshcat, scenario, pane, scene, p, run)
        drawings.append([])
        for j, path in enumerate(scene.agent_paths[p]):
            if scenario.model.model_url:   # the plant's own geometry
                drawings[-1].append(PlantScene(scenario.model.model_url, meshcat, path))
                continue
            drawing = draw_robot(scenario.model.name, run.states[:, j], parameters,
                                 scenario.model.position_indices, size)
            drawings[-1].append(drawing)
            _add_robot(meshcat, scenario, path, drawing, agent_color(scenario, p, j))

    meshcat.StartRecording(frames_per_second=scene.fps,
                           set_visualizations_while_recording=False)
    for p, run in enumerate(runs):
        pane = f"{ROOT}/{run.name}"
        positions = _positions(scenario, run.states)
        for j, path in enumerate(scene.agent_paths[p]):
            drawing = drawings[p][j]
            color = agent_color(scenario, p, j)
            for k in range(scene.frames if isinstance(drawing, PlantScene) else 0):
                drawing.show(run.states[k, j], k / scene.fps)
            for k in range(0 if isinstance(drawing, PlantScene) else scene.frames):
                t = k / scene.fps
                meshcat.SetTransform(path, _rigid(drawing.root[k]), time_in_recording=t)
                for part in drawing.parts:
                    if part.animated:
                        meshcat.SetTransform(f"{path}/{part.path}", _rigid(part.pose[k]),
                                             time_in_recording=t)
            # The path so far: segment k joins x_k and x_{k+1}, shown once x_{k+1} is.
            for k in range(scene.frames - 1):
                segment = f"{pane}/trail/{j}/{k}"
                length, pose = _segment(positions[k, j], positions[k + 1, j])
                meshcat.SetObject(segment, Cylinder(0.35 * scene.unit, length), color)
                meshcat.SetTransform(segment, _rigid(pose))
                _set_visible_from(meshcat, segment, k + 1, scene.frames, scene.fps)
            for step in run.replan_steps:
                marker = f"{pane}/replans/{j}/{step}"
                where = positions[min(step + 1, scene.frames - 1), j]
                meshcat.SetObject(marker, Sphere(0.7 * scene.unit), REPLAN)
                meshcat.SetTransform(marker, _rigid(transform(translation=where)))
                _set_visible_from(meshcat, marker, min(step + 1, scene.frames - 1),
                                  scene.frames, scene.fps)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    _set_camera(meshcat, scenario, runs, scene)
    return scene


def _set_camera(meshcat: Meshcat, scenario: Scenario, runs: Sequence[AnimatedRun],
                scene: SceneLayout) -> None:
    """Look at all panes from the south, raised, so every pane fits the view."""
    low, high = scene_box(scenario, runs)
    high = high + scene.offsets[-1]
    center = 0.5 * (low + high)
    span = float(np.max(high[:2] - low[:2]))
    camera = center + np.array([0.0, -0.55 * span, 0.75 * span])
    meshcat.SetCameraPose(camera, center)


def legend_html(title: str, scenario: Scenario, runs: Sequence[AnimatedRun]) -> str:
    """A fixed overlay naming the panes (left to right) and, for a team, the agents."""
    rows = []
    for p, run in enumerate(runs):
        if scenario.num_agents > 1:
            swatch = ""
        else:
            c = agent_color(scenario, p, 0)
            swatch = _swatch(c)
        rows.append(f"<div>{swatch}<b>{html.escape(run.label)}</b> "
                    f"{html.escape(run.summary)}</div>")
    if scenario.num_agents > 1:
        agents = " ".join(f"{_swatch(agent_color(scenario, 0, j))}agent {j}"
                          for j in range(scenario.num_agents))
        rows.append(f"<div>{agents}; discs: r_thresh = {scenario.interagent_radius:g} m</div>")
    rows.append("<div>panes left to right; black line: nominal; yellow dots: replans; "
                "grey: obstacles</div>")
    return ('<div id="tlqr-legend" style="position:fixed;left:8px;bottom:8px;'
            'background:rgba(255,255,255,0.85);font:13px sans-serif;padding:6px 8px;'
            f'pointer-events:none"><div><b>{html.escape(title)}</b></div>'
            + "".join(rows) + "</div>")


def _swatch(c: Rgba) -> str:
    rgb = ",".join(str(int(round(255 * v))) for v in (c.r(), c.g(), c.b()))
    return (f'<span style="display:inline-block;width:10px;height:10px;'
            f'background:rgb({rgb});margin:0 4px"></span>')


def animation_html(scenario: Scenario, runs: Sequence[AnimatedRun], title: str) -> str:
    """The self-contained page: the Meshcat recording and a legend."""
    check_runs(scenario, runs)
    meshcat = start_meshcat()
    record(meshcat, scenario, runs)
    page = meshcat.StaticHtml()
    head = f"<title>{html.escape(title)}</title>"
    page = page.replace("<head>", "<head>" + head, 1)
    return page.replace("</body>", legend_html(title, scenario, runs) + "</body>", 1)
