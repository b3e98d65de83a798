"""Another robot from scratch (``semiquad-studio --robot acrobot.toml``), as a person sees it in the page:
the camera frames the robot, the sliders start inside their ranges, the first status line says which
check fails and which slider helps, and the Walk tab says up front which robots it walks."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from studio_page import READY, wait_for

ROBOTS = ["acrobot", "kneed_walker"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot_studio(request):
    os.environ.setdefault("SEMIQUAD_CACHE", str(Path.home() / ".cache" / "semiquad"))
    import semiquad as sq
    from semiquad.model.params import ASSETS
    from studio.__main__ import STARTER_Q_SCALE, _from_scratch
    from studio.app import Studio

    path = ASSETS / "robots" / f"{request.param}.toml"
    robot = sq.Robot.load(path)
    s = Studio(robot, _from_scratch(robot, path), robot_path=path, host="127.0.0.1", port=0, autosave=None,
               coalesce=0.0, with_controller=False, q_scale=STARTER_Q_SCALE)
    assert s.wait_idle(120)
    yield s
    s.close()


@pytest.fixture(scope="module")
def robot_page(browser, browser_context_args, robot_studio):
    context = browser.new_context(**browser_context_args)
    page = context.new_page()
    page.goto(robot_studio.url)
    page.wait_for_function(READY, timeout=60_000)
    yield page
    context.close()


def start_pose_box(studio) -> np.ndarray:
    """The 8 corners (8, 3) of the robot's bounding box at the gait's start, in the world [m]."""
    gait = studio.state.design.to_gait()
    seg = gait.segments[0]
    pts = studio.robot.joint_positions(gait.sets[seg.set].q(seg.start_theta))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (-0.05, 0.05) for z in (lo[1], hi[1])])


def project(camera, p: np.ndarray) -> np.ndarray:
    """Pixel offsets (k, 2) from the image centre of world points p (k, 3) in a browser's camera
    (viser's convention: OpenCV axes, +z forward, vertical field of view)."""
    import viser.transforms as tf

    R = tf.SO3(np.asarray(camera.wxyz)).as_matrix()
    c = (np.asarray(p) - np.asarray(camera.position)) @ R  # camera coordinates (R's columns: the axes)
    assert np.all(c[:, 2] > 0), "part of the robot is behind the camera"
    f = 0.5 * camera.image_height / math.tan(0.5 * camera.fov)
    return f * c[:, :2] / c[:, 2:3]


def test_the_camera_frames_the_robot(robot_page, robot_studio):
    initial = np.asarray(robot_studio.server.initial_camera.position)

    def cameras():
        return [c.camera for c in robot_studio.server.get_clients().values()
                if c.camera._state.update_timestamp != 0.0]

    # the page reports its camera once it has taken the studio's initial view
    wait_for(lambda: any(np.allclose(c.position, initial, atol=1e-3) for c in cameras()), 60)
    cam = next(c for c in cameras() if np.allclose(c.position, initial, atol=1e-3))
    uv = project(cam, start_pose_box(robot_studio))
    w, h = cam.image_width, cam.image_height
    assert np.all(np.abs(uv[:, 0]) < 0.5 * w) and np.all(np.abs(uv[:, 1]) < 0.5 * h), (uv, w, h)
    height = uv[:, 1].max() - uv[:, 1].min()
    assert height > 0.2 * h, f"the robot is {height:.0f} of {h} pixels high: framed for another robot"


def test_the_sliders_start_inside_their_ranges(robot_page, robot_studio):
    robot_page.get_by_role("tab", name="Tune").click()
    sliders = robot_page.locator('[role="slider"]:visible')
    sliders.first.wait_for(timeout=30_000)
    seen = robot_page.evaluate(
        "() => [...document.querySelectorAll('[role=slider]')].filter(e => e.offsetParent !== null)"
        ".map(e => [e.closest('.mantine-InputWrapper-root, .mantine-Stack-root, div').parentElement.innerText,"
        " +e.getAttribute('aria-valuemin'), +e.getAttribute('aria-valuenow'), +e.getAttribute('aria-valuemax')])")
    assert len(seen) >= 1 + 2 * robot_studio.robot.n
    # at least a tenth of the range from either end: room to move both ways
    at_limit = [s[0].split("\n")[0] for s in seen if min(s[2] - s[1], s[3] - s[2]) < 0.1 * (s[3] - s[1])]
    assert at_limit == [], f"sliders starting at a limit of their range: {at_limit}"


def test_the_first_status_line_names_the_failed_check_and_a_slider(robot_page, robot_studio):
    line = robot_page.locator("#sq-status")
    line.wait_for(timeout=30_000)
    text = line.inner_text()
    report = robot_studio.good.gait.report
    if report.ok:
        assert "all checks pass" in text
        return
    first = report.failures[0]
    assert first.name in text, text
    labels = [h.label for h in robot_studio.all_inputs().values() if hasattr(h, "min")]
    assert any(lab.split(" [")[0] in text for lab in labels), f"no slider named in {text!r}"


def test_the_walk_tab_says_up_front_which_robots_it_walks(robot_page, robot_studio):
    robot_page.get_by_role("tab", name="Walk").click()
    robot_page.get_by_role("button", name="Walk", exact=True).wait_for(timeout=30_000)
    text = robot_page.locator("body").inner_text()
    n = robot_studio.robot.n
    assert "5 links" in text and f"this robot has {n}" in text, text[:2000]
    assert robot_page.get_by_role("button", name="Walk", exact=True).is_disabled()
    assert robot_page.get_by_role("button", name="Check robots").is_disabled()
