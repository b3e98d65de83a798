"""Walking on the 7-DOF model (semiquad.walk)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.model.floating import floating_from_pinned
from semiquad.walk import (
    WalkError,
    design_walk,
    holdable_start,
    lifting_offset,
    simulate_walk,
    stance_coordinates,
)
from semiquad.walk.double_support.closed_chain import feet_positions, static_normal_forces
from semiquad.walk.stance import joint_torques


@pytest.fixture(scope="module")
def plan():
    return design_walk()


@pytest.fixture(scope="module")
def two_steps(plan):
    return simulate_walk(plan, 2, sample_dt=0.05)


def test_front_stance_coordinates_match_the_pinned_model(plan):
    """The 7-DOF model standing on the front foot, fed joint_torques(u'), moves the renumbered chain's
    coordinates like the 5-DOF model from the front foot does under u'."""
    robot, model = plan.robot, plan.model
    rng = np.random.default_rng(11)
    q_front = plan.gait.segments[2].profile.q[20] + rng.normal(0, 0.05, 5)
    dq_front = rng.normal(0, 0.5, 5)
    u_front = rng.normal(0, 3.0, 4)
    # a 7-DOF state with the front foot still: build it from the chain numbered from the front foot
    from semiquad.model.symmetry import reversed_coordinates

    qh = reversed_coordinates(q_front)
    dqh = reversed_coordinates(dq_front) - np.array([np.pi, 0, 0, 0, 0])
    X, dX = floating_from_pinned(robot, qh, dqh)  # the hind foot still ...
    dX[:2] -= (
        model.joint_jacobians(X)[5] @ dX
    )  # ... translated: the front foot still
    q, dq = stance_coordinates(X, dX, "front")
    np.testing.assert_allclose(np.angle(np.exp(1j * (q - q_front))), 0.0, atol=1e-12)
    np.testing.assert_allclose(dq, dq_front, atol=1e-12)
    sol = model.solve(X, dX, joint_torques(u_front, "front"), contact="front")
    np.testing.assert_allclose(model.joint_jacobians(X)[5] @ dX, 0.0, atol=1e-12)
    # q' is affine in X: its acceleration is the finite-difference Jacobian times ddX
    eps = 1e-6
    L = np.stack(
        [
            (
                stance_coordinates(X + eps * e, dX, "front")[0]
                - stance_coordinates(X - eps * e, dX, "front")[0]
            )
            / (2 * eps)
            for e in np.eye(7)
        ],
        axis=1,
    )
    np.testing.assert_allclose(
        L @ sol.ddX, robot.forward_dynamics(q_front, dq_front, u_front), atol=1e-6
    )


def test_holdable_start_is_holdable(plan):
    feet = np.array([0.0, 0.0, 0.5110, 0.0])
    for step in (0, 1):
        X = holdable_start(plan.cycle, step, feet)
        np.testing.assert_allclose(feet_positions(plan.model, X), feet, atol=1e-9)
        Fh, Ff = static_normal_forces(plan.model, plan.robot, X)
        assert min(Fh, Ff) >= plan.f_min - 1e-6
        np.testing.assert_allclose(
            Fh + Ff, plan.robot.params.m.sum() * plan.robot.params.g, rtol=1e-12
        )


def test_first_step_follows_the_gait(plan, two_steps):
    res = two_steps
    assert res.status == "ok"
    r = res.steps[0]
    # the nominal gait's numbers, computed by the reduced dynamics (semiquad.vhc.gait), not by the walk
    assert abs(r.step_length - plan.gait.step_lengths[0]) < 2e-3
    assert (
        abs(r.single_support_time - r.nominal_single_support_time)
        < 0.05 * r.nominal_single_support_time
    )
    assert r.touchdown_speed < 0.02
    assert abs(r.touchdown_height) < 2e-3
    assert r.stance_margin > 0
    assert min(r.ds_margin_hind, r.ds_margin_front) >= plan.ds_margin - 1e-6
    assert r.x_perp_touchdown < 0.05


def test_time_series_is_consistent(two_steps):
    res = two_steps
    k = len(res.t)
    assert res.points.shape == (k, 6, 2) and res.X.shape == (k, 7) and res.phase.shape == (k,)
    assert np.all(np.diff(res.t) >= -1e-12)
    # the first step stands on the hind foot: it does not move until that foot swings (C2m, C1m)
    front_step = np.isin(res.phase, ["C1", "C2"])
    np.testing.assert_allclose(res.points[front_step, 0], 0.0, atol=1e-6)
    # the hind step stands on the front foot where it landed
    hind_step = np.isin(res.phase, ["C2m", "C1m"])
    landed = res.points[np.argmax(res.phase == "DS"), 5]
    np.testing.assert_allclose(res.points[hind_step, 5] - landed, 0.0, atol=1e-6)
    assert set(res.phase) == {"C1", "C2", "DS", "C2m", "C1m"}
    assert [r["stance"] for r in res.table()] == ["hind", "front"]


def test_a_walk_depends_only_on_its_arguments(plan, two_steps):
    """Walks copy the plan's double-support warm starts and never write them back, so the same walk
    twice is the same walk bit for bit, whatever ran before; a dict passed in is the one updated."""
    assert plan.ds_warm_starts == {}
    again = simulate_walk(plan, 2, sample_dt=0.05)
    assert again.status == two_steps.status == "ok"
    np.testing.assert_array_equal(again.X, two_steps.X)
    assert plan.ds_warm_starts == {}
    warm: dict = {}
    simulate_walk(plan, 1, sample_dt=0.05, warm_starts=warm)
    assert sorted(warm) == [1] and plan.ds_warm_starts == {}
    warmed = simulate_walk(plan, 1, sample_dt=0.05, warm_starts=dict(warm))
    assert warmed.status == "ok"  # from another start, the same step to the plan's tolerance
    assert abs(warmed.steps[0].step_length - two_steps.steps[0].step_length) < 1e-6


def test_bad_start(plan):
    with pytest.raises(WalkError, match=r"expected shape \(5,\)"):
        simulate_walk(plan, 1, q_offset=np.zeros(4))
    # +0.05 rad on q3 puts the swing foot 37 mm into the ground; the other sign lifts it
    down = np.array([0.0, 0.0, 0.05, 0.0, 0.0])
    with pytest.raises(WalkError, match=r"swing foot 37(\.\d+)? mm below the ground"):
        simulate_walk(plan, 1, q_offset=down)
    np.testing.assert_array_equal(lifting_offset(plan, down), -down)
    # on the ground and moving down: dq4 > 0 moves the front foot down at the start
    with pytest.raises(WalkError, match="moving down"):
        simulate_walk(plan, 1, dq_offset=np.array([0.0, 0.0, 0.0, 0.1, 0.0]))


def test_double_support_resets_a_perturbed_step(plan, two_steps):
    """A perturbed first step changes that step's numbers, but the double support hands the next
    step the same start as without the perturbation (the return map's multipliers are ~0)."""
    rng = np.random.default_rng(12)
    off = lifting_offset(plan, rng.normal(0, 0.02, 5))
    a = two_steps
    b = simulate_walk(plan, 2, q_offset=off, sample_dt=0.05)
    assert a.status == b.status == "ok"
    assert abs(a.steps[0].step_length - b.steps[0].step_length) > 1e-4
    np.testing.assert_allclose(b.steps[1].step_length, a.steps[1].step_length, atol=1e-5)
    np.testing.assert_allclose(
        b.steps[1].single_support_time, a.steps[1].single_support_time, atol=1e-3
    )
    assert min(b.steps[1].ds_margin_hind, b.steps[1].ds_margin_front) >= plan.ds_margin - 1e-6


def test_a_diverging_single_support_is_diagnosed(plan):
    """A controller that throws the robot (huge torques) ends the walk with a diagnosis, not a
    timeout: the speeds cross MAX_SPEED and the event names it."""
    import dataclasses

    class Thrower:
        def __init__(self, inner):
            self._inner = inner

        def torque(self, t, q, dq):
            return np.full(4, 1e4)

        def __getattr__(self, name):
            return getattr(self._inner, name)

    bad = dataclasses.replace(plan, controllers=tuple(Thrower(c) for c in plan.controllers))
    res = simulate_walk(bad, 1, sample_dt=0.05, saturate=False)  # unlimited motors can throw it
    assert res.status == "diverged" and "diverged" in res.reason and res.steps == ()
    assert res.where.step == 0 and res.where.segment == plan.gait.segments[0].label
    held = simulate_walk(bad, 1, sample_dt=0.05)  # 20 N m motors cannot: it falls, and says so
    assert held.status == "fell" and "hit the ground" in held.reason and held.steps == ()


def test_a_gait_without_a_hybrid_controller_says_what_to_do(plan, monkeypatch):
    import semiquad.walk.plan as hg
    from semiquad.control.riccati import RiccatiError

    def refuse(*a, **k):
        raise RiccatiError("closed-loop multipliers up to 1.2 (expected all inside the unit circle)")

    monkeypatch.setattr(hg, "design_hybrid_controller", refuse)
    with pytest.raises(WalkError, match="no hybrid controller for this gait: closed-loop multipliers.*'segments'"):
        design_walk(plan.robot, plan.gait)


def test_the_walks_fast_paths_equal_the_models(plan):
    """The inner loops' shortcuts give the model's numbers: Plant's compiled solve against
    FloatingModel.solve, the affine stance map against stance_coordinates and on_branch."""
    from semiquad.walk.contact_solve import contact_solve as plant_of
    from semiquad.walk.single_support import SingleSupport
    from semiquad.walk.stance import on_branch

    model = plan.model
    fast = plant_of(model)
    rng = np.random.default_rng(13)
    for _ in range(20):
        X, dX, u = rng.normal(0, 1.0, 7), rng.normal(0, 1.0, 7), rng.normal(0, 3.0, 4)
        for contact in ("double", "hind", "front"):
            s = model.solve(X, dX, u, contact=contact)
            np.testing.assert_array_equal(fast.solve(X, dX, u, contact), np.concatenate([s.ddX, s.F_hind, s.F_front]))
    for k, stance in ((0, "hind"), (2, "front")):
        ss = SingleSupport(model, plan.controllers[k], stance, plan.mu)
        for _ in range(20):
            X, dX = rng.normal(0, 2.0, 7), rng.normal(0, 1.0, 7)
            q, dq = ss.coords(X, dX)
            q0, dq0 = stance_coordinates(X, dX, stance)
            np.testing.assert_allclose(q, on_branch(q0, plan.controllers[k].orbit.theta0), atol=1e-12)
            np.testing.assert_allclose(dq, dq0, atol=1e-12)


def test_motor_limits_are_kept_and_reported(plan, two_steps):
    """Every step records the largest torque it applied. By default the motors are limited to the robot
    file's tau_max (as MuJoCo's): the walk stays within them and 'ok'; with unlimited motors the shipped
    double support asks more than tau_max (docs/mujoco.md)."""
    tau = plan.tau_max
    assert tau is not None
    assert two_steps.status == "ok" and all(r.max_torque <= tau.max() + 1e-9 for r in two_steps.steps)
    free = simulate_walk(plan, 2, sample_dt=0.05, saturate=False)
    assert free.status == "ok" and max(r.max_torque for r in free.steps) > tau.max()
    np.testing.assert_allclose([r.step_length for r in free.steps], [r.step_length for r in two_steps.steps],
                               atol=1e-4)


def test_ten_steps_from_a_perturbed_start_within_the_motor_limits(plan):
    """The README's walk (`semiquad walk --steps 10 --offset 0.02 --seed 1`) with the shipped defaults:
    'ok' for every step, no torque beyond the robot file's limits, the steady step the gait's."""
    from semiquad.walk import lifting_offset

    off = lifting_offset(plan, np.r_[0.0, np.random.default_rng(1).normal(0.0, 0.02, 4)])
    res = simulate_walk(plan, 10, q_offset=off, sample_dt=0.05)
    assert res.status == "ok" and len(res.steps) == 10, res.status
    assert all(r.max_torque <= plan.tau_max.max() + 1e-9 for r in res.steps)
    assert all(abs(r.step_length - r.nominal_step_length) < 1e-4 for r in res.steps[2:])


def test_an_asymmetric_robot_walks_on_the_own_model():
    """A robot 0.2 % off SemiQuad (draw_samples(1, size=0.002, seed=3)) is not front-back symmetric: its
    hind step runs on the renumbered chain ('reversed'), designed on it, and the walk takes it. Two
    steps 'ok', every designed segment run, each step within 0.5 mm of its gait's length (measured:
    -0.003 and -0.08 mm; the thesis sets, not refitted to this robot, set its foot down 1.1 and 2.8 mm
    above the ground at their turning points)."""
    from semiquad.engine.robustness import draw_samples, perturbed_params
    from semiquad.model.robot import Robot
    from semiquad.model.symmetry import is_front_back_symmetric
    from semiquad.vhc.gait import compute_gait, thesis_balanced_gait

    robot = Robot(perturbed_params(Robot.load().params, draw_samples(1, size=0.002, seed=3)[0]))
    assert not is_front_back_symmetric(robot.params)
    gait = compute_gait(robot, thesis_balanced_gait(), samples=101)
    assert [s.model for s in gait.segments] == ["front", "front", "reversed", "reversed"]
    res = simulate_walk(design_walk(robot, gait), 2, sample_dt=0.05)
    assert res.status == "ok", res.summary
    assert [r.stance for r in res.steps] == ["hind", "front"]
    for r in res.steps:
        assert abs(r.step_length - r.nominal_step_length) < 5e-4, r
        assert all(0.5 * b < a < 2.0 * b for a, b in zip(r.segment_times, r.nominal_segment_times)), r
