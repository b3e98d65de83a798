"""A step's last segment aims its swing foot below the ground (semiquad.walk.landing)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.control.transverse import coordinates, feedback_transform
from semiquad.walk import design_walk, simulate_walk
from semiquad.walk.landing import (
    REACH_AFTER,
    REACH_BELOW,
    LandingAim,
    LandingError,
    LandingReach,
    MissedLanding,
    landing_aim,
)


@pytest.fixture(scope="module")
def plan():
    return design_walk()


def test_the_offset_is_a_smooth_step_over_the_second_half():
    aim = LandingAim(theta_a=2.85, theta_e=2.79, delta=0.01)  # a segment that runs to smaller theta
    assert aim.offset(2.86, -0.1) == (0.0, 0.0)
    assert aim.offset(2.78, -0.1) == (0.01, 0.0)
    d, _ = aim.offset(2.82, -0.1)
    assert d == pytest.approx(0.005)
    for th in (2.846, 2.83, 2.80, 2.792):  # d/dt = d/dtheta * dtheta, by central differences
        h = 1e-7
        slope = (aim.offset(th + h, 0.0)[0] - aim.offset(th - h, 0.0)[0]) / (2 * h)
        assert aim.offset(th, -0.3)[1] == pytest.approx(slope * -0.3, rel=1e-6)
    q, dq = aim.shift([2.82, 0.1, 0.2, 0.3, 0.4], [-0.1, 0, 0, 0, 0])
    assert q[-1] == pytest.approx(0.4 - 0.005) and q[:4].tolist() == [2.82, 0.1, 0.2, 0.3]


def test_the_aim_puts_the_foot_depth_below_the_ground_at_the_turning_point(plan):
    """To first order: the swing foot of the shifted end pose is `depth` lower (both steps' last segments)."""
    for ks in plan.steps:
        seg = plan.gait.segments[ks[-1]]
        aim = landing_aim(seg, 0.002)
        q = seg.profile.q[-1].copy()
        h0 = seg.robot.joint_positions(q)[-1, 1]
        q[-1] += aim.delta
        assert seg.robot.joint_positions(q)[-1, 1] - h0 == pytest.approx(-0.002, rel=0.02)
        assert (aim.theta_e - aim.theta_a) * (seg.swing.theta_end - seg.swing.theta0) > 0


def test_only_the_last_segment_of_a_step_aims(plan):
    aimed = design_walk(landing_depth=0.002)
    last = {ks[-1] for ks in aimed.steps}
    for k in range(len(aimed.gait.segments)):
        assert (aimed.landing(k) is not None) == (k in last)
        assert plan.landing(k) is None  # the default keeps the gait's grazing touchdown


def test_bad_depths_are_refused(plan):
    seg = plan.gait.segments[plan.steps[0][-1]]
    for d in (0.0, -0.001, 0.1, float("nan")):
        with pytest.raises(LandingError):
            landing_aim(seg, d)


def test_on_the_own_model_the_aimed_foot_lands_before_the_turning_point(plan):
    """Without the aim the second step's foot ends its last segment 28 um above the ground and is set
    down at the turning point ('turning'); with a 2 mm aim both steps' feet cross the ground ('ground')
    0.05-0.11 s earlier, slowly (measured 0.042 and 0.057 m/s) and within 0.5 mm of the gait's step."""
    plain = simulate_walk(plan, 2).steps
    aimed = simulate_walk(design_walk(landing_depth=0.002), 2).steps
    assert plain[1].touchdown == "turning"
    for a, p in zip(aimed, plain):
        assert a.touchdown == "ground" and a.t_touchdown < p.t_touchdown - 0.03
        assert a.touchdown_speed < 0.1
        assert abs(a.step_length - a.nominal_step_length) < 1e-3


def _last_segment(plan, step=1):
    k = plan.steps[step][-1]
    return plan.gait.segments[k], plan.controllers[k].orbit


def test_a_missed_landing_is_counted_and_the_second_reaches_down(plan):
    """The foot of the front stance's last segment swings to its turning point 0.3 mm high and back,
    twice (the orbit's q, dq with q_n moved): one miss each time; the second starts a reach whose
    full shift takes the foot, at that pose, to REACH_BELOW under the ground (first order)."""
    seg, orbit = _last_segment(plan)
    Q, dQ = np.asarray(seg.profile.q), np.asarray(seg.profile.dq)
    dh = float(seg.robot.joint_jacobians(Q[-1])[-1, 1, -1])
    up = np.zeros(Q.shape[1])
    up[-1] = 3e-4 / dh
    watch = MissedLanding(seg, orbit)
    there = list(zip(Q + up, dQ))
    back = [(q, -dq) for q, dq in there[::-1]]
    reaches, t = [], 0.0
    for swing in range(REACH_AFTER):
        for q, dq in there + back:
            t += 1e-3
            watch.shift(t, q, dq, q, dq)
        reaches.append(watch.reach)
        assert watch.misses == swing + 1
    assert reaches[:-1] == [None] * (REACH_AFTER - 1) and reaches[-1] is not None
    r = reaches[-1]
    q = Q[-1] + up
    h0 = seg.robot.joint_positions(q)[-1, 1]
    q[-1] += r.delta
    assert seg.robot.joint_positions(q)[-1, 1] - h0 == pytest.approx(-(3e-4 + REACH_BELOW), rel=0.05)
    assert r.offset(r.t0 + r.duration)[0] == r.delta
    qa, _ = watch.shift(r.t0 + 1.0, Q[-1], dQ[-1], Q[-1], dQ[-1])
    assert qa[-1] == pytest.approx(Q[-1][-1] - r.delta) and np.array_equal(qa[:-1], Q[-1][:-1])


def test_a_foot_that_lands_or_turns_high_does_not_reach(plan):
    """On the orbit itself (the foot turns on the ground, within 2 um) a turn is a miss only below
    REACH_NEAR: a foot turned 10 mm up is not counted; before 3/4 of the segment nothing is watched."""
    seg, orbit = _last_segment(plan)
    Q, dQ = np.asarray(seg.profile.q), np.asarray(seg.profile.dq)
    dh = float(seg.robot.joint_jacobians(Q[-1])[-1, 1, -1])
    up = np.zeros(Q.shape[1])
    up[-1] = 0.01 / dh
    watch = MissedLanding(seg, orbit)
    for q, dq in list(zip(Q + up, dQ)) + [(q, -dq) for q, dq in zip((Q + up)[::-1], dQ[::-1])]:
        watch.shift(0.0, q, dq, q, dq)
    assert watch.misses == 0 and watch.reach is None
    early = MissedLanding(seg, orbit)
    n = len(Q) // 2
    for q, dq in list(zip(Q[:n], dQ[:n])) + [(q, -dq) for q, dq in zip(Q[:n][::-1], dQ[:n][::-1])]:
        early.shift(0.0, q, dq, q, dq)
    assert not early.watching and early.misses == 0


def test_the_reach_servo_drives_only_the_last_output(plan):
    """du = N^-1 e_n dv (eq. 47): N du = dv e_n, so y_n'' gets -omega^2 y_n - 2 omega dy_n and the
    other outputs nothing; the shift's time derivative is the smoothstep's (central differences)."""
    seg, orbit = _last_segment(plan)
    q, dq = np.asarray(seg.profile.q[-5]), np.asarray(seg.profile.dq[-5])
    N = feedback_transform(orbit.robot, orbit.cs, q, dq).N
    column = np.linalg.solve(N, np.eye(len(N))[:, -1])
    r = LandingReach(t0=1.0, duration=0.03, delta=0.01, omega=60.0, column=tuple(column))
    y = np.zeros(len(q) - 1)
    y[-1], dy = 0.002, np.zeros(len(q) - 1)
    dy[-1] = -0.05
    x = np.concatenate([[0.3], y, dy])
    du = r.servo(x)
    expected = np.zeros(len(N))
    expected[-1] = -3600 * 0.002 - 120 * -0.05
    np.testing.assert_allclose(N @ du, expected, atol=1e-9 * abs(expected[-1]))
    assert r.offset(0.99) == (0.0, 0.0) and r.offset(1.2) == (0.01, 0.0)
    for t in (1.004, 1.015, 1.027):
        h = 1e-7
        assert r.offset(t)[1] == pytest.approx((r.offset(t + h)[0] - r.offset(t - h)[0]) / (2 * h), rel=1e-6)
    xq = coordinates(orbit, q, dq)
    assert xq.shape == x.shape  # the servo reads the controller's own layout (I, y, dy)
