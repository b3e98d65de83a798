"""Input-output linearization (HZD controller): on the exact model, y follows the chosen PD exactly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from semiquad.control.closed_loop import simulate, start_state
from semiquad.control.io_linearization import IOLinearization
from semiquad.control.pd import ConstraintPD
from semiquad.errors import ControlError, SemiQuadError
from semiquad.vhc.gait import compute_gait, thesis_balanced_gait
from semiquad.vhc.orbit import periodic_orbit


@pytest.fixture(scope="module")
def c1_orbit(semiquad_robot):
    s = compute_gait(semiquad_robot, thesis_balanced_gait(), samples=101).segments[0]
    return periodic_orbit(s.robot, s.constraints, float(s.swing.theta0))


def _pd_solution(kp, kd, y0, dy0, t):
    """y(t), dy(t) of ddy = -kp y - kd dy per output, by the matrix exponential of its companion form."""
    out = np.empty((t.size, 2, y0.size))
    for i in range(y0.size):
        F = np.array([[0.0, 1.0], [-kp[i], -kd[i]]])
        for k, tk in enumerate(t):
            out[k, :, i] = expm(F * tk) @ np.array([y0[i], dy0[i]])
    return out[:, 0], out[:, 1]


@pytest.mark.parametrize("kp, kd, eps", [(1.0, 2.0, 0.1), ((30.0, 20.0, 50.0, 10.0), (4.0, 9.0, 3.0, 6.0), 1.0)],
                         ids=["critical", "underdamped-per-output"])
def test_outputs_follow_the_pd_along_the_whole_run(c1_orbit, kp, kd, eps):
    ctl = IOLinearization(c1_orbit, kp=kp, kd=kd, eps=eps)
    n = c1_orbit.robot.n
    q_off = np.array([0.0, 0.03, -0.02, 0.04, -0.05])
    dq_off = np.array([0.0, -0.1, 0.05, 0.02, 0.1])
    q0, dq0 = start_state(c1_orbit, q_offset=q_off, dq_offset=dq_off)
    run = simulate(c1_orbit, ctl, q0, dq0, periods=1.5, rtol=1e-10, atol=1e-12)
    assert run.status == "ok", run.reason
    Kp = np.broadcast_to(np.asarray(kp, float), (n - 1,)) / eps**2
    Kd = np.broadcast_to(np.asarray(kd, float), (n - 1,)) / eps
    y, dy = _pd_solution(Kp, Kd, q_off[1:], dq_off[1:] - 0.0, run.t)  # phi'(theta0) dtheta = 0 at rest
    scale = np.abs(q_off[1:]).max()
    assert np.abs(run.y - y).max() < 1e-6 * scale
    assert np.abs(run.dy - dy).max() < 1e-5 * max(scale, np.abs(dq_off).max()) * max(1.0, Kd.max())


def test_same_law_as_constraint_pd(c1_orbit, rng):
    """ConstraintPD is this law with scalar gains and eps = 1: the torques agree at random states."""
    q, dq = c1_orbit.state(rng.uniform(0, c1_orbit.period, 20))
    q = q + rng.normal(0, 0.02, q.shape)
    dq = dq + rng.normal(0, 0.05, dq.shape)
    a = IOLinearization(c1_orbit, kp=25.0, kd=10.0, eps=1.0).torque(0.0, q, dq)
    b = ConstraintPD(c1_orbit.robot, c1_orbit.cs, kp=25.0, kd=10.0).torque(0.0, q, dq)
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)


def test_general_integral_is_left_alone(c1_orbit):
    """With y = dy = 0 but I != 0 (a faster start on the constraints), nothing brings I back: the zero
    dynamics conserve I exp(int a dtheta) (eq. 21), so |I| only breathes with theta and never decays,
    and the run stays off the orbit (the multiplier 1 of the module docstring)."""
    q0, dq0 = c1_orbit.state(0.25 * c1_orbit.period)
    dq0 = 1.05 * dq0  # on the constraint manifold: dy = 0 still
    run = simulate(c1_orbit, IOLinearization(c1_orbit), q0, dq0, periods=2.0, rtol=1e-10, atol=1e-12)
    assert run.status == "ok"
    assert np.abs(run.y).max() < 1e-7
    assert abs(run.I[0]) > 1e-5
    ratio = run.I / run.I[0]
    assert ratio.min() > 0.5 and ratio.max() < 2.0
    assert run.periods[-1].end_distance > 0.5 * run.distance[0]


def test_multipliers_of_y_are_inside_the_circle(c1_orbit):
    mu = IOLinearization(c1_orbit).output_multipliers()
    assert mu.shape == (8,) and np.all(np.abs(mu) < 1.0)
    np.testing.assert_allclose(np.abs(mu), np.exp(-10.0 * c1_orbit.period), rtol=1e-6)


@pytest.mark.parametrize("kw", [{"kp": -1.0}, {"kd": 0.0}, {"eps": 0.0}, {"kp": (1.0, 2.0)}])
def test_bad_gains_are_refused(c1_orbit, kw):
    with pytest.raises(ControlError, match="expected") as e:
        IOLinearization(c1_orbit, **kw)
    assert isinstance(e.value, SemiQuadError)
