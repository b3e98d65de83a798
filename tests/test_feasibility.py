"""Feasibility checks fail where they should, naming where and by how much."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import semiquad as sq
from semiquad.model.params import Limits
from semiquad.vhc import reduced as rd
from semiquad.vhc.feasibility import check_profile, check_switch, check_touchdown
from semiquad.vhc.gait import Gait, compute_gait, thesis_balanced_gait, thesis_sets
from semiquad.vhc.profile import profile


@pytest.fixture(scope="module")
def c1_profile(semiquad_robot):
    cs = thesis_sets()["C1"]
    return profile(semiquad_robot, cs, rd.half_swing(semiquad_robot, cs, 2.895))


def _by_name(rep):
    return {c.name: c for c in rep.checks}


def test_profile_is_a_solution_of_the_full_model(semiquad_robot, c1_profile):
    p = c1_profile
    np.testing.assert_allclose(p.unactuated_residual, 0.0, atol=1e-8)
    np.testing.assert_allclose(semiquad_robot.forward_dynamics(p.q, p.dq, p.tau), p.ddq, atol=1e-7)
    assert np.all(np.diff(p.t) > 0)


@pytest.mark.parametrize("compiled_code", [True, False], ids=["C", "numpy"])
def test_profile_equals_the_model_functions(semiquad_robot, compiled_code):
    """Every sampled quantity against the separate model functions at the profile's own states
    (inverse dynamics, stance force, swing foot, its velocity, COM): the curve kernel's algebra
    (profile's docstring) changes nothing but round-off; with the C kernel and with the numpy code."""
    robot = semiquad_robot if compiled_code else sq.Robot(semiquad_robot.params, compiled=False)
    for cs in thesis_sets().values():
        sw = rd.half_swing(robot, cs, cs.definition["theta0"], samples=81)
        for p in (profile(robot, cs, sw), profile(robot, cs, dataclasses.replace(sw, terms=None, coefficients=None))):
            gen = robot.inverse_dynamics(p.q, p.dq, p.ddq)
            F = robot.stance_force(p.q, p.dq, p.ddq)
            for got, ref in ((p.tau, gen[:, 1:]), (p.unactuated_residual, gen[:, 0]), (p.F, F),
                             (p.swing_foot, robot.swing_foot(p.q)), (p.com, robot.com(p.q)),
                             (p.swing_foot_velocity, robot.swing_foot_velocity(p.q, p.dq)),
                             (p.friction_ratio, robot.friction_ratio(F))):
                np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * max(1.0, float(np.abs(ref).max())))


def test_tight_friction_fails_with_margin(c1_profile, semiquad_robot):
    ok = _by_name(check_profile(c1_profile, semiquad_robot.params.limits, mu=0.6))
    assert ok["friction"].ok
    ratio = float(np.max(c1_profile.friction_ratio))
    bad = _by_name(check_profile(c1_profile, semiquad_robot.params.limits, mu=ratio / 2))["friction"]
    assert not bad.ok
    assert bad.margin == pytest.approx(ratio / 2 - ratio)
    assert f"t = {c1_profile.t[np.argmax(c1_profile.friction_ratio)]:.3f} s" in bad.message


def test_lift_off_and_torque_limits(c1_profile):
    F = c1_profile.F.copy()
    F[50, 1] = -3.0
    lifted = dataclasses.replace(c1_profile, F=F)
    c = _by_name(check_profile(lifted, Limits()))["contact"]
    assert not c.ok and c.margin == -3.0 and c.t == pytest.approx(c1_profile.t[50])
    tau_max = 0.5 * np.max(np.abs(c1_profile.tau), axis=0)
    t = _by_name(check_profile(c1_profile, Limits(tau_max=tau_max)))["torque"]
    assert not t.ok and "over the limit" in t.message


def test_joint_range_and_speed(c1_profile):
    lim = Limits(q_min=np.full(5, -10.0), q_max=np.r_[10.0, 0.4, 10.0, 10.0, 10.0], dq_max=np.full(5, 0.01))
    r = _by_name(check_profile(c1_profile, lim))
    assert not r["joint range"].ok and "q2" in r["joint range"].message
    assert not r["joint speed"].ok


def test_switch_and_touchdown_checks():
    assert check_switch(2e-3, where="x", theta=2.9, t=1.0).ok
    assert not check_switch(2e-2, where="x", theta=2.9, t=1.0).ok
    assert not check_touchdown([0.0, -0.3], where="x", theta=2.79, t=2.4).ok


def test_gait_with_low_mu_reports_every_set(semiquad_robot):
    g = thesis_balanced_gait()
    low = Gait(g.sets, g.segments, mu=1e-4)
    rep = compute_gait(semiquad_robot, low).report
    fails = [c for c in rep.failures if c.name == "friction"]
    assert {c.where.split(" (")[0] for c in fails} == {f"segment {i}" for i in range(4)}
