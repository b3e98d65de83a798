"""A step's last segment aims its swing foot below the ground (semiquad.walk.landing)."""

from __future__ import annotations

import pytest

from semiquad.walk import design_walk, simulate_walk
from semiquad.walk.landing import LandingAim, LandingError, landing_aim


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
    two = LandingAim(theta_a=2.85, theta_e=2.79, delta=0.01, delta_prev=-0.004)  # q_{n-1} in proportion
    q, dq = two.shift([2.82, 0.1, 0.2, 0.3, 0.4], [-0.1, 0, 0, 0, 0])
    assert q[-1] == pytest.approx(0.4 - 0.005) and q[-2] == pytest.approx(0.3 + 0.002)
    assert dq[-2] == pytest.approx(-0.4 * dq[-1]) and q[:3].tolist() == [2.82, 0.1, 0.2]


def test_the_aim_puts_the_foot_depth_below_the_ground_at_the_turning_point(plan):
    """To first order: the swing foot of the shifted end pose is `depth` lower (both steps' last segments)."""
    for ks in plan.steps:
        seg = plan.gait.segments[ks[-1]]
        aim = landing_aim(seg, 0.002)
        q = seg.profile.q[-1].copy()
        h0 = seg.robot.joint_positions(q)[-1, 1]
        q[-1] += aim.delta
        assert aim.delta_prev == 0.0
        assert seg.robot.joint_positions(q)[-1, 1] - h0 == pytest.approx(-0.002, rel=0.02)
        assert (aim.theta_e - aim.theta_a) * (seg.swing.theta_end - seg.swing.theta0) > 0


def test_the_vertical_aim_puts_the_foot_straight_below_where_it_turned(plan):
    """To first order the swing foot of the pose shifted on q_{n-1} and q_n is `depth` straight below
    where it turned (both steps' last segments): checked on a 10 um aim by the exact kinematics
    (second-order remainder 1e-3 of it); the 1 mm aim's foot goes 0.95-1.0 mm down, < 0.1 mm sideways."""
    for ks in plan.steps:
        seg = plan.gait.segments[ks[-1]]
        for depth, tol in ((1e-5, 1e-8), (1e-3, 5e-5)):
            aim = landing_aim(seg, depth, "vertical")
            q = seg.profile.q[-1].copy()
            p0 = seg.robot.joint_positions(q)[-1]
            q[-1] += aim.delta
            q[-2] += aim.delta_prev
            p1 = seg.robot.joint_positions(q)[-1]
            assert p1[1] - p0[1] == pytest.approx(-depth, abs=tol)
            assert abs(p1[0] - p0[0]) < 2 * tol
    vertical = design_walk(landing_depth=0.001, landing_direction="vertical")
    k = vertical.steps[0][-1]
    assert vertical.landing(k).delta_prev != 0.0 and vertical.landing_direction == "vertical"
    with pytest.raises(LandingError):
        landing_aim(plan.gait.segments[k], 0.001, "sideways")  # type: ignore[arg-type]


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

