"""The full-state time-varying LQR along the orbit: linearization, periodic Riccati solution, closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from semiquad.control.closed_loop import simulate, start_state
from semiquad.control.tvlqr import design_tvlqr, full_jacobians, nominal
from semiquad.errors import ControlError
from semiquad.vhc.gait import compute_gait, thesis_balanced_gait
from semiquad.vhc.orbit import periodic_orbit


@pytest.fixture(scope="module", params=["C1", "C2"])
def tv(request, semiquad_robot):
    segs = {s.label: s for s in compute_gait(semiquad_robot, thesis_balanced_gait(), samples=101).segments}
    s = segs[request.param]
    return design_tvlqr(s.robot, s.constraints, float(s.swing.theta0))


def test_nominal_is_a_solution(tv):
    """u* makes x* a solution: forward dynamics at (q*, dq*, u*) give ddq*, the unactuated row included."""
    t = np.linspace(0, tv.orbit.period, 37)
    q, dq, ddq, u = nominal(tv.orbit, t)
    np.testing.assert_allclose(tv.orbit.robot.forward_dynamics(q, dq, u), ddq, atol=1e-7 * np.abs(ddq).max())


def test_jacobian_blocks(tv):
    """d ddq/ddq against the analytic derivative of the Coriolis term from dM/dq; d ddq/dq against
    central differences at a 100 times larger step; B against M^-1 B."""
    robot = tv.orbit.robot
    n = robot.n
    q, dq, _, u = nominal(tv.orbit, np.linspace(0, tv.orbit.period, 9)[:-1])
    A, B = full_jacobians(robot, q, dq, u)
    dM = robot.mass_matrix_derivative(q)  # [k, i, j] = dM_ij / dq_k
    # c_k = sum_ij (dM_kj/dq_i - 1/2 dM_ij/dq_k) dq_i dq_j
    dc = (np.einsum("...lkj,...j->...kl", dM, dq) + np.einsum("...jkl,...j->...kl", dM, dq)
          - np.einsum("...klj,...j->...kl", dM, dq))
    Minv = np.linalg.inv(robot.mass_matrix(q))
    np.testing.assert_allclose(A[:, n:, n:], -Minv @ dc, atol=1e-6 * np.abs(dc).max())
    A2, _ = full_jacobians(robot, q, dq, u, h=1e-4)
    np.testing.assert_allclose(A[:, n:, :n], A2[:, n:, :n], rtol=1e-5, atol=1e-5 * np.abs(A2).max())
    np.testing.assert_allclose(B[:, n:], Minv @ robot.B, atol=1e-12)
    np.testing.assert_array_equal(A[:, :n, n:], np.broadcast_to(np.eye(n), (q.shape[0], n, n)))


def test_linearization_predicts_the_deviation_to_second_order(tv):
    """x(t) - x*(t) of the nonlinear open loop (u = u*(t)) against the linear prediction: the error
    falls by ~4 when the start offset halves."""
    orbit, lin = tv.orbit, tv.linearization
    robot = orbit.robot
    n = robot.n
    T = 0.15 * orbit.period
    ts = np.linspace(0, T, 400)
    _, _, _, us = nominal(orbit, ts)
    u_of = CubicSpline(ts, us, axis=0)
    d = np.array([0.3, -0.5, 0.2, 0.4, -0.1, 1.0, -0.5, 0.3, 0.2, -0.4])
    d /= np.linalg.norm(d)

    def nonlinear(t, x):
        return np.r_[x[n:], robot.forward_dynamics(x[:n], x[n:], u_of(t))]

    q0, dq0 = orbit.state(0.0)
    ref = solve_ivp(nonlinear, (0, T), np.r_[q0, dq0], rtol=1e-12, atol=1e-13, method="DOP853")
    lin_run = solve_ivp(lambda t, z: (lin.A(np.array([t]))[0] @ z.reshape(2 * n, 2 * n)).ravel(), (0, T),
                        np.eye(2 * n).ravel(), rtol=1e-11, atol=1e-12, method="DOP853")
    Phi = lin_run.y[:, -1].reshape(2 * n, 2 * n)
    errs = []
    e0 = 1e-3 / max(1.0, np.linalg.norm(Phi @ d))  # C2's open loop grows ~650 times in 0.15 T
    for eps in (e0, 0.5 * e0):
        pert = solve_ivp(nonlinear, (0, T), np.r_[q0, dq0] + eps * d, rtol=1e-12, atol=1e-13, method="DOP853")
        errs.append(np.linalg.norm(pert.y[:, -1] - ref.y[:, -1] - eps * Phi @ d))
        assert errs[-1] < 0.05 * eps * np.linalg.norm(Phi @ d)
    assert 3.0 < errs[0] / errs[1] < 5.0


def test_riccati_residual_over_the_whole_period(tv):
    """-dP/dt = A'P + PA - P B R^-1 B' P + Q between every pair of grid points (dP/dt from a spline of
    the solution), P symmetric positive definite and periodic."""
    sol, lin = tv.riccati, tv.linearization
    sp = CubicSpline(sol.t, sol.P, axis=0)
    tm = 0.5 * (sol.t[1:] + sol.t[:-1])
    P, dP = sp(tm), sp(tm, 1)
    A, B = lin.A(tm), lin.B(tm)
    S = B @ np.linalg.solve(sol.R, np.swapaxes(B, -1, -2))
    terms = np.swapaxes(A, -1, -2) @ P + P @ A
    quad = P @ S @ P
    res = dP + terms - quad + sol.Q
    size = np.linalg.norm(terms, axis=(1, 2)) + np.linalg.norm(quad, axis=(1, 2)) + np.linalg.norm(sol.Q)
    assert np.max(np.linalg.norm(res, axis=(1, 2)) / size) < 1e-5
    np.testing.assert_allclose(sol.P, np.swapaxes(sol.P, -1, -2), atol=1e-9 * np.abs(sol.P).max())
    assert np.linalg.eigvalsh(sol.P).min() > 0
    assert np.linalg.norm(sol.P[-1] - sol.P[0]) < 1e-6 * np.linalg.norm(sol.P[0])


def test_closed_loop_multipliers(tv):
    """The monodromy of dx' = (A - B K) dx by an independent integration: inside the unit circle and the
    solver's multipliers."""
    lin, K = tv.linearization, tv.riccati.gain
    m = 2 * tv.orbit.robot.n

    def f(t, z):
        tt = np.array([t])
        return ((lin.A(tt)[0] - lin.B(tt)[0] @ K(tt)[0]) @ z.reshape(m, m)).ravel()

    run = solve_ivp(f, (0, lin.period), np.eye(m).ravel(), rtol=1e-11, atol=1e-14, method="DOP853")
    mu = np.linalg.eigvals(run.y[:, -1].reshape(m, m))
    assert np.abs(mu).max() < 0.2
    np.testing.assert_allclose(np.sort(np.abs(mu))[-4:], np.sort(np.abs(tv.riccati.multipliers))[-4:], rtol=1e-3)


def test_closed_loop_returns_to_the_clock(tv):
    q0, dq0 = start_state(tv.orbit, q_offset=np.array([0.0, 0.1, 0.0, -0.1, 0.1]))
    run = simulate(tv.orbit, tv, q0, dq0, periods=3)
    assert run.status == "ok", run.reason
    q_ref, dq_ref = tv.orbit.state(run.t[-1])
    assert np.abs(np.r_[run.q[-1] - q_ref, run.dq[-1] - dq_ref]).max() < 1e-3


def test_bad_discount_and_schedule(tv):
    with pytest.raises(ControlError, match="expected"):
        tv.linearization.with_discount(-1.0)
    with pytest.raises(ControlError, match="expected"):
        tv.with_schedule("clock")  # type: ignore[arg-type]


def test_discounted_design_still_stabilises(semiquad_robot):
    s = compute_gait(semiquad_robot, thesis_balanced_gait(), samples=101).segments[0]
    orbit = periodic_orbit(s.robot, s.constraints, float(s.swing.theta0))
    from semiquad.control.tvlqr import true_multipliers

    d = design_tvlqr(s.robot, s.constraints, 0.0, orbit=orbit, discount=0.1, steps=800)
    assert np.abs(true_multipliers(d)).max() < 1.0
