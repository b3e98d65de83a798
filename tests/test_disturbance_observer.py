"""The single supports' acceleration disturbance observer for mismatched robots
(semiquad.estimation.disturbance_observer)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.engine import walk_mujoco
from semiquad.engine.robustness import draw_samples, perturbed_params
from semiquad.estimation.disturbance_observer import DisturbanceObserver, ObserverError
from semiquad.walk import design_walk

DT = 1e-3


@pytest.fixture(scope="module")
def plan():
    return design_walk()


def _segment(plan):
    k = plan.steps[0][0]
    return plan.controllers[k].orbit


def test_a_constant_generalized_force_is_learned_and_its_matched_part_cancelled(plan):
    """A plant that is the model plus a constant generalized force tau_d (e.g. a gravity error): the
    estimate converges to tau_d at the observer's bandwidth, and the compensation's torque, added to
    the plant, leaves no y'' from tau_d (y'' = q''_{2..n} - Phi' q''_1, the constraint's outputs)."""
    orb = _segment(plan)
    robot = orb.robot
    tau_d = np.array([0.05, -0.3, 0.2, 0.1, -0.05])
    obs = DisturbanceObserver(robot, 50.0, DT)
    q, dq = np.array(orb.cs.q(float(orb.theta0))), np.zeros(robot.n)
    base = np.array([1.0, -0.5, 0.3, 0.2])
    u = np.zeros(4)  # the torque applied since the previous measurement: none before the first
    for k in range(200):  # 0.2 s = 10 time constants
        obs.observe(q, dq, u)
        u = base * (1.0 + 0.5 * np.sin(0.3 * k))  # a torque that changes every period, held over it
        M, c, G = robot.dynamics_terms(q, dq)
        ddq = np.linalg.solve(M, robot.B @ u - c - G + tau_d)
        q, dq = q + DT * dq, dq + DT * ddq
    obs.observe(q, dq, u)
    assert np.allclose(obs.estimate, tau_d, rtol=1e-3, atol=1e-5)
    du = obs.compensation(orb.cs)
    M, c, G = robot.dynamics_terms(q, dq)
    tangent = orb.cs.dq_dtheta(q[0])
    for tau, tol in ((obs.estimate, 1e-9), (tau_d, 2e-3)):  # the estimate's own, exactly; tau_d's to its error
        extra = np.linalg.solve(M, robot.B @ du + tau)  # the accelerations tau and the compensation add
        scale = np.abs(np.linalg.solve(M, tau)).max()
        assert np.abs(extra[1:] - tangent[1:] * extra[0]).max() < tol * scale


def test_bad_settings_are_refused(plan):
    robot = _segment(plan).robot
    for bw, dt, every in ((0.0, DT, 4), (50.0, -1.0, 4), (float("inf"), DT, 4), (50.0, DT, 0)):
        with pytest.raises(ObserverError):
            DisturbanceObserver(robot, bw, dt, every)
    with pytest.raises(ObserverError):
        DisturbanceObserver(robot, 50.0, DT).compensation(_segment(plan).cs)


def test_in_mujoco_the_observer_removes_most_of_a_mismatched_robots_y_error(plan, monkeypatch):
    """Robustness sample 0 at +-0.5 % (draw_samples(1, size=0.005)), the first 1.5 s of its first single
    support (both runs stand that long): the controller's y error (x_perp's y part, largest joint) is
    5x smaller with the observer (50 /s) than without (measured: RMS 8.3e-3 against 0.137 rad, 16x;
    at +-10 % sample 1 over the 0.34 s it lasts without: 10x). Then this robot walks 2 steps with the
    observer and never lands without it (measured, docs/mujoco.md "Mismatched robots")."""
    import semiquad.engine.mujoco_walk as mw

    errors: list[float] = []
    original = mw.MujocoWalkPlant._advance

    def advance(self, t, now, u, label, cancel):  # each sample, after the controller set x_perp
        if self.phase == "SS" and t < 1.5:
            m = (len(self.x_perp) - 1) // 2
            errors.append(float(np.max(np.abs(self.x_perp[1:m + 1]))))
        return original(self, t, now, u, label, cancel)

    monkeypatch.setattr(mw.MujocoWalkPlant, "_advance", advance)
    params = perturbed_params(plan.robot.params, draw_samples(1, size=0.005)[0])
    rms = []
    for bw in (0.0, 50.0):
        errors.clear()
        res = walk_mujoco(plan, 1, robot_mismatch=params, observer=bw, record_dt=1.0)
        assert res.settings["observer"] == bw
        assert len(errors) >= 1400, (bw, res.reason)
        rms.append(float(np.sqrt(np.mean(np.square(errors)))))
    assert rms[1] < rms[0] / 5, rms


def test_the_walks_observer_is_fed_once_a_sample_and_renewed_each_single_support(plan):
    """SupportObserver: bandwidth 0 gives no torque; a second call at the same sample time (a segment
    switch re-evaluates the controller) does not fold the measurement in twice; start() drops it."""
    from semiquad.estimation.disturbance_observer import SupportObserver

    orb = _segment(plan)
    q, dq, u = np.array(orb.cs.q(float(orb.theta0))), np.zeros(orb.robot.n), np.ones(orb.robot.n - 1)
    assert SupportObserver(0.0, DT).torque(0.0, orb.robot, orb.cs, q, dq, u) is None
    hook = SupportObserver(50.0, DT)
    hook.torque(0.0, orb.robot, orb.cs, q, dq, u)
    first = hook.observer
    hook.torque(DT, orb.robot, orb.cs, q, dq + 0.1, u)
    once = hook.observer.estimate.copy()
    hook.torque(DT, orb.robot, orb.cs, q, dq + 0.1, u)
    assert hook.observer is first and np.array_equal(hook.observer.estimate, once) and np.any(once != 0)
    hook.start()
    assert hook.observer is None
    hook.torque(2 * DT, orb.robot, orb.cs, q, dq, u)
    assert hook.observer is not first and np.array_equal(hook.observer.estimate, np.zeros(orb.robot.n))
