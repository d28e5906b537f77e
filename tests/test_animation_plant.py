"""A plant robot's Meshcat page: the URDF's own links, posed as the states say.

Checked by the acrobot's plain geometry (links turning about the y axis, the
lower link hanging from the elbow 1 m down the upper link), not by Drake's
kinematics that draws it.
"""

import numpy as np
import pytest

from meshcat_page import fixed_transforms, objects, pose_at, tracks
from tlqr_drake.core.scenario import load_scenario
from tlqr_drake.plotting.animation import AnimatedRun, animation_html


def _rotation_y(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


@pytest.fixture(scope="module")
def acrobot_page():
    acrobot = load_scenario("acrobot")
    rng = np.random.default_rng(0)
    states = acrobot.starts[None] + rng.uniform(-1, 1, (acrobot.horizon + 1, 1, 4))
    run = AnimatedRun("tlqr", "T-LQR", states,
                      np.linspace(acrobot.starts, acrobot.goals, acrobot.horizon + 1))
    return acrobot, run, animation_html(acrobot, [run], "acrobot")


def test_the_acrobots_links_follow_its_joint_angles(acrobot_page):
    acrobot, run, page = acrobot_page
    _, recorded = tracks(page)
    root = "/tlqr/tlqr/agent0/Acrobot"
    for k in (0, 9, acrobot.horizon):
        q1, q2 = run.states[k, 0, :2]
        upper, lower = (pose_at(recorded[f"{root}/{link}"], k)
                        for link in ("upper_link", "lower_link"))
        np.testing.assert_allclose(upper[:3, :3], _rotation_y(q1), atol=1e-6)
        np.testing.assert_allclose(lower[:3, :3], _rotation_y(q1 + q2), atol=1e-6)
        # The elbow: 1 m (l1) down the upper link, the lower link 0.25 m out in y.
        np.testing.assert_allclose(lower[:3, 3], [-np.sin(q1), 0.25, -np.cos(q1)], atol=1e-6)


def test_the_page_draws_the_urdfs_geometry_and_traces_the_elbow(acrobot_page):
    acrobot, run, page = acrobot_page
    drawn = [path for path in objects(page) if path.startswith("/tlqr/tlqr/agent0/Acrobot/")]
    assert any("upper_link" in p for p in drawn) and any("lower_link" in p for p in drawn)
    # The trail's first segment joins the elbow's places at steps 0 and 1.
    q = run.states[:2, 0, 0]
    elbows = np.stack([-np.sin(q), np.full(2, 0.25), -np.cos(q)], axis=1)
    segment = fixed_transforms(page)["/tlqr/tlqr/trail/0/0"]
    np.testing.assert_allclose(segment[:3, 3], elbows.mean(axis=0), atol=1e-6)
