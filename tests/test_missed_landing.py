"""A swing foot that turns back just above the ground is seen, and reaches down (semiquad.estimation.missed_landing)."""

from __future__ import annotations

import numpy as np
import pytest

import semiquad.estimation.missed_landing as ml
from semiquad.control.transverse import coordinates, feedback_transform
from semiquad.estimation.missed_landing import LandingReach, MissedLanding, MissedLandingError
from semiquad.walk import design_walk


@pytest.fixture(scope="module")
def plan():
    return design_walk()


def _last_segment(plan, step=1):
    k = plan.steps[step][-1]
    return plan.gait.segments[k], plan.controllers[k].orbit


def _swing(seg, up, dt=1e-3):
    """The segment's profile on a dt grid [s], to its turning point and back, q_n moved so that the
    foot turns ``up`` [m] higher: a list of (t, q, dq)."""
    pr = seg.profile
    t = np.arange(pr.t[0], pr.t[-1], dt)
    Q = np.stack([np.interp(t, pr.t, c) for c in np.asarray(pr.q).T], axis=1)
    dQ = np.stack([np.interp(t, pr.t, c) for c in np.asarray(pr.dq).T], axis=1)
    dh = float(seg.robot.joint_jacobians(np.asarray(pr.q)[-1])[-1, 1, -1])
    Q[:, -1] += up / dh
    there = list(zip(Q, dQ))
    return there + [(q, -dq) for q, dq in there[::-1]]


def _feed(watch, path, t0=0.0, dt=1e-3, touching=False, noise=0.0, rng=None):
    t = t0
    for q, dq in path:
        t += dt
        if noise:
            dq = dq + rng.normal(0.0, noise, len(dq))
        watch.shift(t, q, dq, q, dq, touching=touching)
    return t


def test_a_missed_landing_is_counted_and_the_second_reaches_down(plan):
    """The front stance's last segment swung to its turning point 0.3 mm high and back, twice, at 1 kHz:
    one miss each time; the second starts a reach whose full shift takes the foot, at that pose, to
    REACH_BELOW under the stance foot's level (first order), and shifts only q_n."""
    seg, orbit = _last_segment(plan)
    path = _swing(seg, 3e-4)
    watch = MissedLanding(seg, orbit)
    t = _feed(watch, path)
    assert watch.misses == 1 and watch.reach is None
    _feed(watch, path, t0=t)
    assert watch.misses == ml.REACH_AFTER == 2 and watch.reach is not None
    r = watch.reach
    q = path[len(path) // 2][0].copy()
    h0 = seg.robot.joint_positions(q)[-1, 1]
    q[-1] += r.delta
    assert seg.robot.joint_positions(q)[-1, 1] - h0 == pytest.approx(-(h0 + ml.REACH_BELOW), rel=0.05)
    q0, dq0 = path[0]
    qa, dqa = watch.shift(r.t0 + 1.0, q0, dq0, q0, dq0)
    assert qa[-1] == pytest.approx(q0[-1] - r.delta) and np.array_equal(qa[:-1], q0[:-1])
    assert np.array_equal(dqa, dq0)  # the shift is held: no speed


def test_a_foot_that_stops_on_the_ground_is_landing(plan):
    """On the orbit itself the foot turns on the ground (within 2 um): with a contact force that is a
    landing, never a miss; without one it counts as a miss. A foot turned 10 mm up is not a miss
    (REACH_NEAR), and before 3/4 of the segment nothing is watched."""
    seg, orbit = _last_segment(plan)
    touched = MissedLanding(seg, orbit)
    _feed(touched, _swing(seg, 0.0), touching=True)
    assert touched.misses == 0 and touched.landing and touched.reach is None
    bare = MissedLanding(seg, orbit)
    _feed(bare, _swing(seg, 0.0))
    assert bare.misses == 1
    high = MissedLanding(seg, orbit)
    _feed(high, _swing(seg, 0.01))
    assert high.misses == 0 and high.reach is None
    early = MissedLanding(seg, orbit)
    path = _swing(seg, 3e-4)
    half = path[: len(path) // 4]
    _feed(early, half + half[::-1])
    assert not early.watching and early.misses == 0


def test_a_foot_that_touches_lightly_and_rises_again_has_missed(plan):
    """A light touch at the turning point (a contact force under the touchdown's, over +-20 ms) that
    rises again: a miss once it is off the ground; the second such approach reaches down. (A low
    landing spot in MuJoCo, touched at under 1 N each time the orbit brought the foot back.)"""
    seg, orbit = _last_segment(plan)
    path = _swing(seg, 0.0)
    mid = len(path) // 2
    watch = MissedLanding(seg, orbit)
    t = 0.0
    for rep in range(2):
        for i, (q, dq) in enumerate(path):
            t += 1e-3
            watch.shift(t, q, dq, q, dq, touching=abs(i - mid) < 20)
            if i == mid:
                assert watch.landing and watch.misses == rep
        assert watch.misses == rep + 1 and not watch.landing
    assert watch.reach is not None


def test_a_light_contact_that_reads_0_n_for_a_moment_is_still_landing(plan):
    """A foot resting at the turning point with a light contact whose force reads 0 N for four
    samples (one look): still landing, no miss, while it stays within TOUCH_RISE of where it
    touched."""
    seg, orbit = _last_segment(plan)
    path = _swing(seg, 0.0)
    mid = len(path) // 2
    watch = MissedLanding(seg, orbit)
    t = 0.0
    for i, (q, dq) in enumerate(path[: mid + 12]):
        t += 1e-3
        watch.shift(t, q, dq, q, dq, touching=abs(i - mid) < 20 and not (mid + 5 <= i <= mid + 8))
    assert watch.misses == 0 and watch.landing


def test_noisy_speeds_count_one_miss_per_approach(plan):
    """Velocity noise 3e-3 rad/s on each joint (noise 3e-4 rad's default velocity noise): the foot's
    measured vertical speed has ~2 mm/s of noise, above APPROACH_SPEED; one approach is still one
    miss (MISS_GAP), on both steps' last segments, over 40 noisy swings each."""
    rng = np.random.default_rng(0)
    for step in (0, 1):
        seg, orbit = _last_segment(plan, step)
        path = _swing(seg, 3e-4)
        counts = []
        for _ in range(40):
            watch = MissedLanding(seg, orbit)
            _feed(watch, path, noise=3e-3, rng=rng)
            counts.append(watch.misses)
        assert max(counts) == 1 and counts.count(1) >= 36, counts


def test_the_reach_servo_drives_only_the_last_output(plan):
    """x_perp = (I, y, dy) puts y_n at index m and dy_n at 2m (m = n-1): moving q_n by e moves x[m]
    by e. du = N^-1 e_n dv (eq. 47): N du = dv e_n, so y_n'' gets -omega^2 y_n - 2 omega dy_n and the
    other outputs nothing. The shift's time derivative is the smoothstep's (central differences)."""
    seg, orbit = _last_segment(plan)
    q, dq = np.asarray(seg.profile.q[-5]), np.asarray(seg.profile.dq[-5])
    m = len(q) - 1
    x0 = coordinates(orbit, q, dq)
    q2, dq2 = q.copy(), dq.copy()
    q2[-1] += 1e-3
    dq2[-1] += 2e-3
    dx = coordinates(orbit, q2, dq2) - x0
    assert dx[m] == pytest.approx(1e-3) and dx[2 * m] == pytest.approx(2e-3)
    assert np.count_nonzero(np.abs(dx) > 1e-12) == 2
    N = feedback_transform(orbit.robot, orbit.cs, q, dq).N
    column = np.linalg.solve(N, np.eye(len(N))[:, -1])
    r = LandingReach(t0=1.0, duration=0.03, delta=0.01, omega=60.0, column=tuple(column))
    x = np.zeros(2 * m + 1)
    x[0], x[m], x[2 * m] = 0.3, 0.002, -0.05
    du = r.servo(x)
    expected = np.zeros(m)
    expected[-1] = -3600 * 0.002 - 120 * -0.05
    np.testing.assert_allclose(N @ du, expected, atol=1e-9 * abs(expected[-1]))
    assert r.offset(0.99) == (0.0, 0.0) and r.offset(1.2) == (0.01, 0.0)
    for t in (1.004, 1.015, 1.027):
        h = 1e-7
        assert r.offset(t)[1] == pytest.approx((r.offset(t + h)[0] - r.offset(t - h)[0]) / (2 * h), rel=1e-6)


def test_bad_settings_are_refused(plan):
    seg, orbit = _last_segment(plan)
    for start in (-0.1, 1.0, float("nan")):
        with pytest.raises(MissedLandingError, match="start"):
            MissedLanding(seg, orbit, start=start)
    for kw in (dict(duration=0.0), dict(omega=-1.0), dict(delta=float("nan"))):
        args = dict(t0=0.0, duration=0.03, delta=0.01, omega=60.0, column=(0.0, 1.0)) | kw
        with pytest.raises(MissedLandingError, match="reach"):
            LandingReach(**args)
