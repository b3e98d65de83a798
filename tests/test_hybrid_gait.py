"""The hybrid transverse linearization of the gait cycle (semiquad.walk.hybrid_controller)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.control.hybrid_riccati import phase_transition
from semiquad.control.transverse import coordinates
from semiquad.walk import WalkError, design_walk
from semiquad.walk.hybrid_controller import (
    _run_phase,
    numerical_jump,
    simulate_cycle,
    surface_state,
    switch_jump,
)


@pytest.fixture(scope="module")
def plan():
    return design_walk()  # controller='hybrid'


def test_the_switching_surfaces_are_the_moving_sections(plan):
    """Off the orbit on the surface dtheta = 0, the projected phase of the segment's orbit is still
    its turning point T/2 (end) or its rest point 0 (start): the jumps happen on these surfaces."""
    for orb in plan.hybrid.orbits:
        T = orb.period
        for d in (-2e-3, 1e-3):
            assert float(orb.project(orb.theta_turn + d, 0.0)[0]) == pytest.approx(T / 2, abs=1e-9)
            tau0 = float(orb.project(orb.theta0 + d, 0.0)[0])
            assert min(tau0, T - tau0) < 1e-9


def test_switch_jump_closed_form_equals_finite_differences(plan):
    hyb = plan.hybrid
    assert hyb.kinds == ("switch", "step", "switch", "step")
    for k in (0, 2):
        a, b = hyb.orbits[k], hyb.orbits[k + 1]
        F, c = switch_jump(a, b, a.theta_turn)
        Fn, cn = numerical_jump(a, b, lambda q, dq: (q, dq), a.theta_turn)
        np.testing.assert_allclose(F, Fn, rtol=1e-6, atol=1e-6 * np.abs(F).max())
        np.testing.assert_allclose(c, cn, atol=1e-12)
        np.testing.assert_array_equal(hyb.jumps[k], F)
        # the C1 and C2 lines meet to within 3 mrad (thesis errata): the offset the switch leaves
        assert 1e-4 < np.abs(c).max() < 3.5e-3


def test_step_jump_acts_through_the_step_length_alone(plan):
    """The ideal reset (motion stops, the next step starts in the pose nearest its own with the feet
    where they landed) sees the landing pose only through the distance between the feet: F has rank
    one and its row is the gradient of the step length, computed here from the kinematics."""
    hyb = plan.hybrid
    for k in (1, 3):
        F = hyb.jumps[k]
        sv = np.linalg.svd(F, compute_uv=False)
        assert sv[1] < 1e-6 * sv[0]
        assert np.abs(hyb.offsets[k]).max() < 1e-5  # the gait's touchdown resets onto the next start
        orb = hyb.orbits[k]
        robot = orb.robot
        s0 = np.zeros(9)
        s0[0] = orb.theta_turn
        eps = 1e-6

        def length(s, orb=orb, robot=robot):
            P = robot.joint_positions(surface_state(orb, s)[0])
            return P[5, 0] - P[0, 0]

        def xp(s, orb=orb):
            return coordinates(orb, *surface_state(orb, s))

        E = np.eye(9) * eps
        grad_s = np.array([(length(s0 + e) - length(s0 - e)) / (2 * eps) for e in E])
        Da = np.stack([(xp(s0 + e) - xp(s0 - e)) / (2 * eps) for e in E], axis=1)
        w = grad_s @ np.linalg.inv(Da)  # d(step length)/d x_perp
        row = np.linalg.svd(F)[2][0]
        assert abs(row @ w) / np.linalg.norm(w) > 1 - 1e-6


def test_periodic_riccati_with_jump_conditions(plan):
    sol = plan.hybrid.solution
    assert max(sol.residuals) < 1e-4  # eq. (64) between grid points, sampling included
    assert sol.jump_residual < 1e-8 and sol.periodicity < 1e-9
    assert np.max(np.abs(sol.multipliers)) < 1
    # P > 0 where each phase starts: every direction of x_perp costs something
    for g in sol.gains:
        assert np.linalg.eigvalsh(g.P[0]).min() > 0


@pytest.mark.parametrize("k", [0, 1])
def test_linearization_predicts_each_phase_to_first_order(plan, k):
    """From the orbit's start plus a perturbation, the nonlinear closed loop on the pinned model
    reaches the section tau = T/2 with x_perp = Phi x_perp(0) + O(|x_perp|^2): the relative error
    halves as the perturbation halves."""
    hyb = plan.hybrid
    orb, ctrl = hyb.orbits[k], hyb.controllers[k]
    Phi = phase_transition(hyb.solution.cycle.phases[k], hyb.solution.gains[k])
    s0 = np.zeros(9)
    s0[0] = orb.theta0
    qb, dqb, _, ok = _run_phase(ctrl, *surface_state(orb, s0))
    assert ok
    xb = coordinates(orb, qb, dqb)
    direction = np.r_[0.0, np.random.default_rng(k).normal(0, 1, 8)]
    direction /= np.abs(direction).max()
    errs = []
    for eps in (1e-3, 5e-4):
        q, dq = surface_state(orb, s0 + eps * direction)
        q1, dq1, _, ok = _run_phase(ctrl, q, dq)
        assert ok
        x1 = coordinates(orb, q1, dq1) - xb
        pred = Phi @ coordinates(orb, q, dq)
        errs.append(np.abs(x1 - pred).max() / np.abs(x1).max())
    assert errs[0] < 0.1
    assert 0.4 < errs[1] / errs[0] < 0.6


def test_nominal_cycle_on_the_pinned_model(plan):
    """The gait's start through all four phases and both step jumps: the controller absorbs the
    switch offsets (up to 2.9 mrad) and the cycle comes back to the start."""
    hyb = plan.hybrid
    s0 = np.zeros(9)
    s0[0] = hyb.orbits[0].theta0
    run = simulate_cycle(hyb, plan.cycle, s0)
    assert run.status == "ok"
    assert np.abs(run.ends).max() < 1e-3
    np.testing.assert_allclose(run.durations, [0.5 * o.period for o in hyb.orbits], rtol=0.02)
    assert np.abs(run.next_start).max() < 1e-4


def test_unknown_controller_is_refused():
    with pytest.raises(WalkError, match="expected 'hybrid' or 'segments', found 'pd'"):
        design_walk(controller="pd")


def test_the_same_cycle_under_the_per_segment_gains(plan):
    """The hybrid monodromy is a function of the gains: the hybrid controllers' own gains give the
    solution's monodromy back, and the per-segment rocking-orbit gains also keep the cycle stable."""
    hyb = plan.hybrid
    own = hyb.monodromy_with(hyb.controllers)
    np.testing.assert_allclose(own, hyb.solution.monodromy, rtol=1e-4, atol=1e-6 * np.abs(own).max())
    seg = design_walk(controller="segments")
    assert seg.hybrid is None
    mu = np.abs(np.linalg.eigvals(hyb.monodromy_with(seg.controllers)))
    assert mu.max() < 1


def test_the_switch_discount_keeps_the_first_segment_robust(plan):
    """Undiscounted, the large switch jump makes C1's gain on I grow to thousands near the switch
    and a start 0.1 rad off in q2 diverges; the default discount keeps the gains moderate and that
    start reaches the switch (on the pinned model)."""
    from semiquad.walk.hybrid_controller import design_hybrid_controller

    undiscounted = design_hybrid_controller(plan.cycle, switch_discount=1.0)
    assert np.abs(undiscounted.solution.gains[0].K[:, :, 0]).max() > 3e3
    assert np.abs(plan.hybrid.solution.gains[0].K[:, :, 0]).max() < 1e3
    orb = plan.hybrid.orbits[0]
    q0, dq0 = orb.state(0.0)
    q0 = q0 + np.array([0.0, -0.1, 0.0, 0.0, 0.0])
    assert _run_phase(plan.hybrid.controllers[0], q0, dq0)[3]
    _, dq, _, ok = _run_phase(undiscounted.controllers[0], q0, dq0)
    assert not (ok and np.abs(dq).max() < 50)


def test_the_return_gain_is_continuous_and_the_hybrid_one_on_the_half_orbit(plan):
    """K(tau) of each segment: the hybrid gain on [0, T/2], the segment's periodic gain on the
    return between the blends, K_h(0) just before the rest point, and continuous at every seam."""
    from semiquad.walk.half_orbit_gain import RETURN_BLEND

    for c in plan.controllers:
        g, T = c.riccati, c.orbit.period
        m = RETURN_BLEND * T
        t = np.linspace(0.0, 0.5 * T, 50)
        np.testing.assert_array_equal(g.gain(t), g.phase_gain.gain(t))
        mid = np.linspace(0.5 * T + m, T - 2 * m, 50)
        np.testing.assert_allclose(g.gain(mid), g.return_gain.gain(mid), rtol=1e-12, atol=0)
        scale = np.abs(g.gain(np.linspace(0, T, 2001))).max()
        for t in np.linspace(T - m, T - 1e-9, 5):
            np.testing.assert_allclose(g.gain(t), g.phase_gain.gain(0.0), rtol=0, atol=1e-12 * scale)
        for seam in (0.5 * T, 0.5 * T + m, T - 2 * m, T - m):
            np.testing.assert_allclose(g.gain(seam - 1e-9), g.gain(seam + 1e-9), atol=1e-6 * scale)


def test_a_missed_landing_rocks_back_on_the_return_gain(plan):
    """A foot that misses its landing: each segment from its turning point at rest with every output
    y off by 5 mrad, on the pinned model over 1.5 periods (back to the rest point and out again).
    The return gain brings |x_perp| under 2e-5 (measured 3e-7 .. 5e-6); the hybrid gain's ends held
    over the return (``return_gain=None``, before session 8) leave 4.6e-4 .. 2.8e-3."""
    import dataclasses

    from semiquad.control.closed_loop import simulate
    from semiquad.control.controller import TransverseController

    for c in plan.controllers:
        orb = c.orbit
        T = orb.period
        held = TransverseController(orb, c.linearization, dataclasses.replace(c.riccati, return_gain=None))
        q0, dq0 = orb.state(0.5 * T)
        q0 = q0 + np.r_[0.0, np.full(len(q0) - 1, 0.005)]
        ends = []
        for ctrl in (c, held):
            run = simulate(orb, ctrl, q0, dq0, periods=1.5)
            assert run.status == "ok", run.reason
            ends.append(float(np.abs(run.x_perp[-1]).max()))
        assert ends[0] < 2e-5 < 1e-4 < ends[1], ends
