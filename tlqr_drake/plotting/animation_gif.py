"""The animation as a GIF drawn with matplotlib, for places that cannot open HTML.

Seen from above: each robot part is drawn as the outline of its shape projected
onto the ground plane, from the same poses as the Meshcat page
(``robot_drawings``), so a tilted quadrotor or a swung trailer looks as it does
there. One panel per run, side by side, one frame per time step.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.patches import Circle, Polygon
from PIL import Image
from pydrake.geometry import Box, Cylinder, Ellipsoid, Shape, Sphere
from scipy.spatial import ConvexHull

from tlqr_drake.core.scenario import Scenario
from tlqr_drake.plotting.animation import (AnimatedRun, agent_color, check_runs, layout,
                                          scene_box)
from tlqr_drake.plotting.paths import draw_obstacles, new_figure, plane_labels
from tlqr_drake.plotting.robot_drawings import draw_robot, world_poses


def shape_points(shape: Shape, samples: int = 24) -> np.ndarray:
    """(K, 3) points on a shape's surface in its own frame (corners, rims)."""
    if isinstance(shape, Box):
        half = np.array([shape.width(), shape.depth(), shape.height()]) / 2
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return signs * half
    angles = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(samples)], -1)
    if isinstance(shape, Cylinder):
        rim = ring * shape.radius()
        return np.concatenate([rim + [0, 0, shape.length() / 2],
                               rim - [0, 0, shape.length() / 2]])
    if isinstance(shape, Sphere):
        r = shape.radius()
        return np.concatenate([ring * r, ring[:, [2, 0, 1]] * r, ring[:, [0, 2, 1]] * r])
    if isinstance(shape, Ellipsoid):
        axes = np.array([shape.a(), shape.b(), shape.c()])
        return np.concatenate([ring * axes, ring[:, [2, 0, 1]] * axes,
                               ring[:, [0, 2, 1]] * axes])
    raise TypeError(f"no outline for {type(shape).__name__}")


def footprint(shape: Shape, pose: np.ndarray) -> np.ndarray:
    """(K, 2) outline of the shape at ``pose`` (4 x 4) seen from above (convex hull)."""
    points = shape_points(shape) @ pose[:3, :3].T + pose[:3, 3]
    flat = points[:, :2]
    try:
        return flat[ConvexHull(flat).vertices]
    except Exception:  # noqa: BLE001 - a shape seen edge-on is a segment
        return flat


def _rgb(scenario: Scenario, pane: int, agent: int) -> tuple[float, float, float]:
    c = agent_color(scenario, pane, agent)
    return (c.r(), c.g(), c.b())


def save_animation_gif(path: Path, scenario: Scenario, runs: Sequence[AnimatedRun],
                       title: str, fps: float | None = None) -> Path:
    """Write the runs (side by side) as an animated GIF; one frame per step.

    Args:
        path: the GIF to write.
        scenario: what the runs ran (obstacles, goals, the robot's drawing).
        runs: one panel each, left to right.
        title: the figure's title.
        fps: frames per second; 1 / dt (real time) by default.
    """
    check_runs(scenario, runs)
    scene = layout(scenario, runs)
    parameters = dict(zip(scenario.model.parameter_names, scenario.parameters))
    ix, iy = scenario.model.position_indices[:2]
    figure = new_figure(figsize=(4.2 * len(runs), 4.6), dpi=80)
    axes = figure.subplots(1, len(runs), squeeze=False, sharex=True, sharey=True)[0]
    figure.suptitle(title, fontsize=10)
    frame_artists = []  # per frame: a callable that moves every moving artist
    for p, (ax, run) in enumerate(zip(axes, runs)):
        draw_obstacles(ax, scenario)
        ax.set_title(f"{run.label}: {run.summary}", fontsize=9)
        for j in range(scenario.num_agents):
            color = _rgb(scenario, p, j)
            ax.plot(run.nominal_states[:, j, ix], run.nominal_states[:, j, iy], "--",
                    color="k", lw=0.9)
            ax.plot(*scenario.goals[j, [ix, iy]], "*", color=color, ms=11, mec="k", mew=0.5)
            trail, = ax.plot([], [], color=color, lw=1.8)
            replans, = ax.plot([], [], "o", color="gold", mec="k", mew=0.4, ms=4)
            drawing = draw_robot(scenario.model.name, run.states[:, j], parameters,
                                 scenario.model.position_indices, 2.0 * scene.unit)
            poses = world_poses(drawing)
            shaped = [part for part in drawing.parts if part.shape is not None]
            patches = []
            for part in shaped:
                rgba = part.color
                face = (rgba.r(), rgba.g(), rgba.b()) if rgba is not None else color
                patches.append(ax.add_patch(Polygon(np.zeros((3, 2)), closed=True,
                                                    fc=face, ec="k", lw=0.3, zorder=4)))
            disc = None
            if scenario.num_agents > 1 and scenario.interagent_radius > 0:
                disc = ax.add_patch(Circle((0, 0), scenario.interagent_radius, fc=color,
                                           alpha=0.15, ec=color, lw=0.6))
            steps = np.array(run.replan_steps, dtype=int) + 1
            frame_artists.append((run.states[:, j], trail, replans, steps, shaped,
                                  patches, poses, disc))
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        ax.set_xlabel(plane_labels(scenario)[0])
    low, high = scene_box(scenario, runs)
    outlines = [footprint(part.shape, poses[part.path][k])
                for *_, shaped, _, poses, _ in frame_artists
                for part in shaped for k in range(scene.frames)]
    low[:2] = np.minimum(low[:2], np.min([o.min(axis=0) for o in outlines], axis=0))
    high[:2] = np.maximum(high[:2], np.max([o.max(axis=0) for o in outlines], axis=0))
    margin = 0.04 * float(np.max(high[:2] - low[:2]))
    axes[0].set_xlim(low[0] - margin, high[0] + margin)
    axes[0].set_ylim(low[1] - margin, high[1] + margin)
    axes[0].set_ylabel(plane_labels(scenario)[1])

    def update(k: int):
        moved = []
        for states, trail, replans, steps, shaped, patches, poses, disc in frame_artists:
            trail.set_data(states[:k + 1, ix], states[:k + 1, iy])
            shown = steps[steps <= k]
            replans.set_data(states[shown, ix], states[shown, iy])
            for part, patch in zip(shaped, patches):
                patch.set_xy(footprint(part.shape, poses[part.path][k]))
            if disc is not None:
                disc.center = (states[k, ix], states[k, iy])
            moved += [trail, replans, *patches] + ([disc] if disc is not None else [])
        return moved

    # Blitting: the axes, obstacles and nominals are drawn once; each frame
    # redraws only the moving artists over that background.
    moving = update(0)
    for artist in moving:
        artist.set_animated(True)
    canvas = figure.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(figure.bbox)
    rgb = []
    for k in range(scene.frames):
        canvas.restore_region(background)
        for artist in update(k):
            artist.axes.draw_artist(artist)
        rgb.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy()))
    # One palette for all frames (the last one shows every colour): smaller files.
    palette = rgb[-1].quantize(colors=96, method=Image.Quantize.MEDIANCUT)
    frames = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in rgb]
    path = Path(path)
    duration_ms = int(round(1000.0 / (fps or scene.fps)))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=duration_ms,
                   loop=0, optimize=False)
    return path
