"""The Meshcat page holds the recording the states say: one track a robot, a frame a step.

The page is decoded with msgpack (``meshcat_page``), and every pose is checked
against the states by plain trigonometry (the car's and the trailers' geometry)
or Drake's own RollPitchYaw (the quadrotor), not by the drawing code.
"""

import numpy as np
import pytest
from pydrake.geometry import Box, Sphere
from pydrake.math import RollPitchYaw

from meshcat_page import float32_array, fixed_transforms, objects, pose_at, tracks
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.plotting.animation import AnimatedRun, AnimationError, animation_html
from tlqr_drake.plotting.animation_gif import footprint
from tlqr_drake.plotting.robot_drawings import draw_robot


def _random_run(scenario, name, seed, replans=()):
    """States of the scenario's shape, spread wide: the page must not care where they come from."""
    rng = np.random.default_rng(seed)
    shape = (scenario.horizon + 1, scenario.num_agents, scenario.model.num_states)
    states = rng.uniform(-1.0, 1.0, shape) + scenario.starts[None]
    nominal = np.linspace(scenario.starts, scenario.goals, scenario.horizon + 1)
    return AnimatedRun(name=name, label=name.upper(), states=states, nominal_states=nominal,
                       replan_steps=tuple(replans), summary="test")


@pytest.fixture(scope="module")
def car_page(car):
    tlqr2 = simulate(car, "tlqr2", 0.4, 0)
    mpc = simulate(car, "mpc", 0.4, 0)
    runs = [AnimatedRun.from_result(tlqr2, "T-LQR2"), AnimatedRun.from_result(mpc, "MPC")]
    return runs, animation_html(car, runs, "car: T-LQR2 vs MPC")


def test_one_track_per_robot_with_a_frame_per_step_at_the_time_step(car, car_page):
    runs, page = car_page
    fps, recorded = tracks(page)
    assert fps == pytest.approx(1 / car.dt)
    roots = sorted(p for p in recorded if p.rsplit("/", 1)[-1].startswith("agent"))
    assert roots == ["/tlqr/mpc/agent0", "/tlqr/tlqr2/agent0"]
    for path in roots:
        for name in (".position", ".quaternion"):
            assert [frame for frame, _ in recorded[path][name]] == list(range(car.horizon + 1))


def test_car_body_and_steered_wheel_follow_the_states(car, car_page):
    runs, page = car_page
    _, recorded = tracks(page)
    L = car.parameters[0]
    for run in runs:
        root, wheel = recorded[f"/tlqr/{run.name}/agent0"], \
            recorded[f"/tlqr/{run.name}/agent0/front_wheel"]
        for k in (0, 7, 20, car.horizon):
            x, y, theta, phi = run.states[k, 0]
            body = pose_at(root, k)
            np.testing.assert_allclose(body[:3, 3], [x, y, 0.0], atol=1e-9)
            np.testing.assert_allclose(body[:3, 0], [np.cos(theta), np.sin(theta), 0], atol=1e-9)
            world = body @ pose_at(wheel, k)
            # The front wheel sits one wheelbase ahead; its axle (the cylinder's
            # axis) is square to the wheel's heading theta + phi.
            np.testing.assert_allclose(world[:2, 3], [x + L * np.cos(theta),
                                                      y + L * np.sin(theta)], atol=1e-9)
            heading = np.array([np.cos(theta + phi), np.sin(theta + phi), 0.0])
            assert abs(world[:3, 2] @ heading) < 1e-9 and abs(world[2, 2]) < 1e-9


def test_trail_segments_and_replan_markers_appear_at_their_steps(car, car_page):
    runs, page = car_page
    _, recorded = tracks(page)
    shown = fixed_transforms(page)
    T = car.horizon
    for run in runs:
        for k in (0, 10, T - 1):
            assert recorded[f"/tlqr/{run.name}/trail/0/{k}"][".visible"] == [(0, False),
                                                                            (k + 1, True)]
            # The segment's centre lies halfway between x_k and x_k+1.
            middle = 0.5 * (run.states[k, 0, :2] + run.states[k + 1, 0, :2])
            np.testing.assert_allclose(shown[f"/tlqr/{run.name}/trail/0/{k}"][:2, 3], middle,
                                       atol=1e-9)
        markers = sorted(int(p.rsplit("/", 1)[1]) for p in recorded
                         if p.startswith(f"/tlqr/{run.name}/replans/0/"))
        assert markers == sorted(run.replan_steps)
        for step in run.replan_steps:
            frame = min(step + 1, T)
            path = f"/tlqr/{run.name}/replans/0/{step}"
            assert recorded[path][".visible"][-1] == (frame, True)
            np.testing.assert_allclose(shown[path][:2, 3], run.states[frame, 0, :2], atol=1e-9)
    assert len(runs[1].replan_steps) == T  # MPC: a marker at every step


def test_panes_sit_side_by_side_with_the_nominal_and_goal(car, car_page):
    runs, page = car_page
    shown = fixed_transforms(page)
    made = objects(page)
    left, right = shown["/tlqr/tlqr2"][:3, 3], shown["/tlqr/mpc"][:3, 3]
    np.testing.assert_allclose(left, 0.0)
    assert right[0] > np.ptp(runs[0].states[:, 0, 0]) and right[1] == right[2] == 0.0
    for run in runs:
        line = made[f"/tlqr/{run.name}/nominal/0"]["object"]
        vertices = float32_array(line["geometries"][0]["data"]["attributes"]["position"]["array"])
        np.testing.assert_allclose(vertices.reshape(-1, 3)[:, :2], run.nominal_states[:, 0, :2],
                                   atol=1e-5)
        np.testing.assert_allclose(shown[f"/tlqr/{run.name}/goals/0"][:2, 3], car.goals[0, :2])
    assert "<title>car: T-LQR2 vs MPC</title>" in page and "T-LQR2</b> J/Jbar" in page


def test_trailers_swing_about_their_hitches():
    scenario = load_scenario("car_trailers")
    run = _random_run(scenario, "tlqr", 1)
    _, recorded = tracks(animation_html(scenario, [run], "trailers"))
    L, d = scenario.parameters
    base = "/tlqr/tlqr/agent0"
    for k in (0, 13, scenario.horizon):
        x, y, theta, phi, theta1, theta2 = run.states[k, 0]
        body = pose_at(recorded[base], k)
        first = body @ pose_at(recorded[f"{base}/trailer1"], k)
        second = first @ pose_at(recorded[f"{base}/trailer1/trailer2"], k)
        # Trailer 1 is hitched at the rear axle, trailer 2 at trailer 1's axle, d behind.
        np.testing.assert_allclose(first[:2, 3], [x, y], atol=1e-9)
        np.testing.assert_allclose(first[:2, 0], [np.cos(theta1), np.sin(theta1)], atol=1e-9)
        np.testing.assert_allclose(second[:2, 3], [x - d * np.cos(theta1),
                                                   y - d * np.sin(theta1)], atol=1e-9)
        np.testing.assert_allclose(second[:2, 0], [np.cos(theta2), np.sin(theta2)], atol=1e-9)


def test_quadrotor_attitude_is_drakes_roll_pitch_yaw():
    scenario = load_scenario("quadrotor")
    run = _random_run(scenario, "tlqr", 2)
    page = animation_html(scenario, [run], "quadrotor")
    _, recorded = tracks(page)
    for k in (0, 11, scenario.horizon):
        state = run.states[k, 0]
        pose = pose_at(recorded["/tlqr/tlqr/agent0"], k)
        np.testing.assert_allclose(pose[:3, 3], state[:3], atol=1e-9)
        expected = RollPitchYaw(*state[3:6]).ToRotationMatrix().matrix()
        np.testing.assert_allclose(pose[:3, :3], expected, atol=1e-9)
    rotors = [p for p in objects(page) if "/rotor_" in p]
    assert len(rotors) == 4


def test_team_agents_have_their_colour_and_r_thresh_disc():
    scenario = load_scenario("three_cars")
    run = _random_run(scenario, "tlqr2", 3, replans=(4, 9))
    page = animation_html(scenario, [run], "team")
    fps, recorded = tracks(page)
    made = objects(page)
    colours = []
    for j in range(3):
        path = f"/tlqr/tlqr2/agent{j}"
        assert [f for f, _ in recorded[path][".position"]] == list(range(scenario.horizon + 1))
        np.testing.assert_allclose(dict(recorded[path][".position"])[5][:2],
                                   run.states[5, j, :2], atol=1e-9)
        disc = made[f"{path}/r_thresh"]["object"]["geometries"][0]
        assert disc["radiusTop"] == disc["radiusBottom"] == scenario.interagent_radius
        colours.append(made[f"{path}/body"]["object"]["materials"][0]["color"])
    assert len(set(colours)) == 3


def test_obstacles_are_ellipsoids_with_the_scenarios_axes():
    scenario = load_scenario("car_obstacles")
    run = _random_run(scenario, "tlqr", 4)
    page = animation_html(scenario, [run], "obstacles")
    made, shown = objects(page), fixed_transforms(page)
    for k, obstacle in enumerate(scenario.obstacles):
        path = f"/tlqr/tlqr/obstacles/{k}"
        scale = np.array(made[path]["object"]["object"]["matrix"]).reshape(4, 4).T
        pose = shown[path]
        # A point on the drawn surface, mapped to the plane, lies on (p - o)' E (p - o) = 1.
        for direction in ([1, 0, 0], [0, 1, 0], [0.6, 0.8, 0]):
            point = pose[:3, :3] @ (scale[:3, :3] @ np.array(direction)) + pose[:3, 3]
            offset = point[:2] - obstacle.center
            assert offset @ obstacle.matrix @ offset == pytest.approx(1.0)


def test_runs_that_do_not_fit_the_scenario_are_refused(car):
    good = _random_run(car, "tlqr", 5)
    short = AnimatedRun("mpc", "MPC", good.states[:-1], good.nominal_states[:-1])
    with pytest.raises(AnimationError, match=r"mpc: states has shape \(35, 1, 4\), the "
                                             r"scenario's runs have \(36, 1, 4\)"):
        animation_html(car, [good, short], "bad")
    with pytest.raises(AnimationError, match="each pane needs its own name"):
        animation_html(car, [good, good], "bad")


def test_gif_outline_of_a_box_is_its_turned_rectangle():
    angle, centre = 0.3, np.array([2.0, -1.0, 0.5])
    pose = np.eye(4)
    pose[:3, :3] = RollPitchYaw(0.0, 0.0, angle).ToRotationMatrix().matrix()
    pose[:3, 3] = centre
    outline = footprint(Box(2.0, 1.0, 0.4), pose)
    c, s = np.cos(angle), np.sin(angle)
    corners = {tuple(np.round(centre[:2] + [c * x - s * y, s * x + c * y], 9))
               for x in (-1, 1) for y in (-0.5, 0.5)}
    assert {tuple(np.round(p, 9)) for p in outline} == corners


def test_a_model_without_a_drawing_is_a_sphere_at_its_position():
    states = np.random.default_rng(6).normal(size=(5, 3))
    drawing = draw_robot("cart_pole_of_a_user", states, {}, (2, 0), 0.1)
    np.testing.assert_allclose(drawing.root[:, :3, 3], np.column_stack(
        [states[:, 2], states[:, 0], np.zeros(5)]))
    np.testing.assert_allclose(drawing.root[:, :3, :3], np.broadcast_to(np.eye(3), (5, 3, 3)))
    [part] = drawing.parts
    assert isinstance(part.shape, Sphere) and part.shape.radius() == 0.1
