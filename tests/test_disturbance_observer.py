"""The single supports' acceleration disturbance observer for mismatched robots (semiquad.walk.disturbance_observer)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.engine import walk_mujoco
from semiquad.engine.robustness import draw_samples, perturbed_params
from semiquad.walk import design_walk
from semiquad.walk.disturbance_observer import DisturbanceObserver, ObserverError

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
    u = np.array([1.0, -0.5, 0.3, 0.2])
    for _ in range(200):  # 0.2 s = 10 time constants
        obs.observe(q, dq, u)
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


def test_in_mujoco_a_slightly_mismatched_robot_walks_with_the_observer(plan):
    """Robustness sample 0 at +-0.5 % (draw_samples(1, size=0.005)): without the observer its first
    step never lands ('no touchdown within 3 nominal single-support times'); with the observer
    (50 /s) it walks 2 steps."""
    params = perturbed_params(plan.robot.params, draw_samples(1, size=0.005)[0])
    without = walk_mujoco(plan, 2, robot_mismatch=params, record_dt=1.0)
    with_obs = walk_mujoco(plan, 2, robot_mismatch=params, observer=50.0, record_dt=1.0)
    assert without.status == "fell" and without.touchdowns == 0, without.reason
    assert with_obs.status == "ok" and len(with_obs.steps) == 2, with_obs.reason
    assert with_obs.settings["observer"] == 50.0
