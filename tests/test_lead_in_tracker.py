"""The double support's lead-in tracked as a single support: a time-varying LQR on the stance chain."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_are

from semiquad.model.floating import floating_from_pinned
from semiquad.walk import design_walk
from semiquad.walk.cycle import holdable_start
from semiquad.walk.double_support.closed_chain import DoubleSupportError, feet_positions
from semiquad.walk.double_support.feasible_reference import plan_feasible_reconfiguration
from semiquad.walk.double_support.lead_in_tracker import LeadIn, design_lead_in_tracker
from semiquad.walk.stance import stance_coordinates


@pytest.fixture(scope="module")
def touchdown():
    """The shipped walk's first double support: the plan from the gait's touchdown pose (at rest)."""
    plan = design_walk()
    seg = plan.gait.segments[plan.steps[0][-1]]
    X0 = floating_from_pinned(plan.robot, seg.profile.q[-1])
    goal = holdable_start(plan.cycle, 1, feet_positions(plan.model, X0))
    ds = plan_feasible_reconfiguration(plan.model, X0, goal, duration=plan.ds_duration, mu=plan.mu).plan
    return plan, seg.robot, ds


def _jacobians(robot, q, dq, u, e=1e-6):
    """A, B of dx/dt = [dq; ddq] by forward differences (a second implementation for the test)."""
    n = robot.n
    f0 = robot.forward_dynamics(q, dq, u)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    for j in range(n):
        d = np.zeros(n)
        d[j] = e
        A[n:, j] = (robot.forward_dynamics(q + d, dq, u) - f0) / e
        A[n:, n + j] = (robot.forward_dynamics(q, dq + d, u) - f0) / e
    B = np.zeros((2 * n, n - 1))
    B[n:] = np.linalg.solve(robot.mass_matrix(q), robot.B)
    return A, B


def test_the_reference_is_the_plans_motion_on_the_stance_chain(touchdown):
    """Samples, feed-forward and the landed foot's share: the reference is the plan's, its torques
    reproduce its accelerations on the pinned chain but for row 1, which the landed foot's small
    planned force gives (|row 1| <= the foot's force x the feet's 0.51 m distance)."""
    plan, robot, ds = touchdown
    tr = design_lead_in_tracker(robot, "hind", ds, 0.3)
    assert tr.duration == pytest.approx(0.3) and tr.K.shape == (301, 4, 10)
    for i in (0, 150, 300):
        Xr, dXr, ddXr = ds.reference(float(tr.t[i]))
        q, dq = stance_coordinates(Xr, dXr, "hind")
        np.testing.assert_allclose(tr.q[i], q, atol=1e-12)
        tau = robot.inverse_dynamics(q, dq, stance_coordinates(Xr, ddXr, "hind")[1])
        np.testing.assert_allclose(np.r_[tr.residual[i], tr.u[i]], tau, atol=1e-9)
    assert np.max(np.abs(tr.residual)) < 1.0  # N m: ~0.1-2 N on the landed foot


def test_the_gains_converge_to_the_continuous_riccati_solution(touchdown):
    """The sampled (zero-order-hold) LQR tends to the continuous one as its period goes to zero: K(0)
    against the continuous Riccati equation integrated backwards from the CARE solution (scipy's
    LSODA on A(t), B(t) linearized independently here): within 5 % at 0.25 ms and first-order
    convergence (measured: 12.5 % at 1 ms, 7.2 % at 0.5 ms, 3.9 % at 0.25 ms)."""
    plan, robot, ds = touchdown
    n = robot.n
    Q = np.diag(np.r_[np.full(n, 1e3), np.full(n, 10.0)])
    err = []
    for dt in (1e-3, 2.5e-4):
        tr = design_lead_in_tracker(robot, "hind", ds, 0.2, dt=dt, q_weight=1e3)
        AB = [_jacobians(robot, tr.q[k], tr.dq[k], tr.u[k]) for k in range(len(tr.t))]
        h = float(tr.t[1] - tr.t[0])

        def rhs(t, p, AB=AB, h=h, tr=tr):
            k = min(int(t / h), len(tr.t) - 2)
            w = (t - tr.t[k]) / h
            A = (1 - w) * AB[k][0] + w * AB[k + 1][0]
            B = (1 - w) * AB[k][1] + w * AB[k + 1][1]
            P = p.reshape(2 * n, 2 * n)
            return -(A.T @ P + P @ A - P @ B @ B.T @ P + Q).ravel()

        P_T = solve_continuous_are(AB[-1][0], AB[-1][1], Q, np.eye(n - 1))
        sol = solve_ivp(rhs, [tr.duration, 0.0], P_T.ravel(), method="LSODA", rtol=1e-8, atol=1e-8)
        K0 = AB[0][1].T @ sol.y[:, -1].reshape(2 * n, 2 * n)
        err.append(np.linalg.norm(tr.K[0] - K0) / np.linalg.norm(K0))
    assert err[1] < 0.05 and err[0] / err[1] > 2.5


def test_the_tracker_stabilises_what_feed_forward_alone_does_not(touchdown):
    """On the pinned chain (eq. 4) with the landed foot's planned share on row 1 (the tracker's
    ``residual``, as the ground gives it), from the reference's start moved by 10 mrad on q1 and the
    joints, over 0.8 s: with the gains the unactuated angle q1 ends within 4 mrad of the reference
    and no joint strays more than 40 mrad (the LQR moves the joints to right the pendulum); with the
    feed-forward alone the error passes 0.1 rad (the chain on the stance foot is an inverted
    pendulum). Unmoved, the feed-forward alone follows the reference (it is the plan's motion)."""
    plan, robot, ds = touchdown
    tr = design_lead_in_tracker(robot, "hind", ds, 0.8)
    n = robot.n

    def run(x0, feedback):
        def f(t, x):
            k, w = tr._at(t)
            u = tr.chain_torque(t, x[:n], x[n:]) if feedback else (1 - w) * tr.u[k] + w * tr.u[k + 1]
            r = (1 - w) * tr.residual[k] + w * tr.residual[k + 1]
            rhs = robot.B @ u + np.r_[r, np.zeros(n - 1)] - robot.coriolis_times_dq(x[:n], x[n:]) - robot.gravity(x[:n])
            return np.r_[x[n:], np.linalg.solve(robot.mass_matrix(x[:n]), rhs)]

        s = solve_ivp(f, [0.0, tr.duration], x0, max_step=1e-3, rtol=1e-9, atol=1e-11, dense_output=True)
        e = np.array([s.sol(t)[:n] - tr.q[k] for k, t in enumerate(tr.t)])
        return np.abs(e).max(), abs(e[-1, 0])

    moved = np.r_[tr.q[0] + 0.01 * np.array([1.0, -1.0, 1.0, -1.0, 1.0]), tr.dq[0]]
    assert run(np.r_[tr.q[0], tr.dq[0]], False)[0] < 0.03  # unstable: 1e-4 grows e-fold in ~0.16 s
    worst, q1_end = run(moved, True)
    assert worst < 0.04 and q1_end < 4e-3  # measured 0.030 and 2.8e-3 (q1 started 10 mrad off)
    assert run(moved, False)[0] > 0.1


def test_bad_settings_are_refused(touchdown):
    plan, robot, ds = touchdown
    for kw in (dict(duration=0.0), dict(duration=ds.duration + 1), dict(duration=0.3, dt=0.0),
               dict(duration=0.3, q_weight=-1.0)):
        with pytest.raises(DoubleSupportError):
            design_lead_in_tracker(robot, "hind", ds, **kw)
    for kw in (dict(duration=0.3, start=-0.1), dict(duration=0.3, start=ds.duration - 0.2)):
        with pytest.raises(DoubleSupportError):
            design_lead_in_tracker(robot, "hind", ds, **kw)
    for kw in (dict(least=0.0), dict(least=0.3, most=0.2), dict(least=0.1, chunk=0.0), dict(least=0.1, airborne=0)):
        with pytest.raises(DoubleSupportError):
            LeadIn(robot, "hind", ds, **kw)


def test_a_later_start_tracks_the_plan_from_there(touchdown):
    """A tracker designed from plan time 0.2 s samples the plan's reference from there, and its gains
    equal those of one designed from 0 over the same end (the recursion runs back from the same
    DARE), to the sampling's round-off."""
    plan, robot, ds = touchdown
    whole = design_lead_in_tracker(robot, "hind", ds, 0.3)
    late = design_lead_in_tracker(robot, "hind", ds, 0.1, start=0.2)
    assert (late.start, late.end, late.duration) == (pytest.approx(0.2), pytest.approx(0.3), pytest.approx(0.1))
    np.testing.assert_allclose(late.t, whole.t[200:], atol=1e-12)
    np.testing.assert_allclose(late.q, whole.q[200:], atol=1e-9)
    np.testing.assert_allclose(late.u, whole.u[200:], atol=1e-6)
    np.testing.assert_allclose(late.K, whole.K[200:], rtol=1e-6, atol=1e-6 * np.abs(whole.K).max())
    X, dX = ds.reference(0.25)[:2]
    np.testing.assert_allclose(late.torque(0.25, X, dX), whole.torque(0.25, X, dX), atol=1e-6)


def test_the_lead_in_runs_on_while_the_landed_foot_is_off_the_ground(touchdown):
    """LeadIn: the first tracker's torque up to ``least`` whatever the force; with the landed foot
    down at ``least``, or off for fewer than ``airborne`` samples (a lightly loaded foot's single
    0 N readings), the hand-over there; with it off the ground, extensions of ``chunk`` that continue
    the plan (each from where the last ended), the hand-over at the first sample it touches; near
    ``most`` the hand-over whatever the force (a remainder under chunk / 2 is not tracked)."""
    plan, robot, ds = touchdown
    first = design_lead_in_tracker(robot, "hind", ds, 0.1)
    dt = 1e-3

    def run(force, most=1.2):
        lead = LeadIn(robot, "hind", ds, 0.1, most=most)
        for k in range(2000):
            s = k * dt
            X, dX = ds.reference(s)[:2]
            dX = dX + 0.01  # off the reference: the feedback acts
            u = lead.torque(s, X, dX, force(s))
            if s < 0.1 - 1e-9:
                assert np.array_equal(u, first.torque(s, X, dX))
            if u is None:
                return lead, s
        raise AssertionError("never handed over")

    down, s = run(lambda s: 5.0)
    assert s == pytest.approx(0.1) and down.extensions == 0 and down.handed_over == s
    assert run(lambda s: 0.0 if s < 0.1 else 5.0)[1] == pytest.approx(0.1)
    flicker, s = run(lambda s: 0.0 if 0.097 < s < 0.1005 else 5.0)  # 4 samples at 0 N, up to 0.1 s
    assert s == pytest.approx(0.1) and flicker.extensions == 0
    air, s = run(lambda s: 0.0 if s < 0.337 else 5.0)
    assert s == pytest.approx(0.337) and air.extensions == 3
    assert air.tracker.start == pytest.approx(0.3) and air.tracker.end == pytest.approx(0.4)
    stuck, s = run(lambda s: 0.0, most=0.63)
    assert s == pytest.approx(0.6) and stuck.extensions == 5 and stuck.tracker.end == pytest.approx(0.6)
