"""A gait on mismatched robots under perfect tracking (semiquad.vhc.ideal_tracking, semiquad.engine.ideal_study)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from semiquad.engine import walk_mujoco
from semiquad.engine.ideal_study import ideal_tracking_study
from semiquad.engine.robustness import draw_samples, perturbed_params
from semiquad.model.params import frozen_array
from semiquad.model.robot import Robot
from semiquad.synthesis.optimize import com_margin
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.gait import Gait, Segment, compute_gait, thesis_balanced_gait
from semiquad.vhc.ideal_tracking import ideal_tracking
from semiquad.vhc.reduced.integration import integrate


@pytest.fixture(scope="module")
def nominal(semiquad_robot):
    return compute_gait(semiquad_robot, thesis_balanced_gait())


def _plant(robot: Robot, seed: int, size: float) -> Robot:
    return Robot(perturbed_params(robot.params, draw_samples(seed + 1, size=size)[seed]))


def test_the_design_robot_runs_its_own_gait(semiquad_robot, nominal):
    res = ideal_tracking(semiquad_robot, nominal)
    assert res.ok and res.kind == "ok" and res.reason == ""
    for step, (a, b) in zip(res.steps, [nominal.segments[:2], nominal.segments[2:]]):
        first, last = step.segments
        assert first.end == "switch" and last.end == "touchdown"
        assert abs(first.theta_end - a.swing.theta_end) < 1e-9 and abs(last.theta_end - b.swing.theta_end) < 1e-9
        assert abs(last.gap) < 1e-5  # the gait's grazing touchdown (-1.9e-6 and -5.2e-6 m)


def test_scaling_every_mass_and_inertia_leaves_the_motion_and_scales_the_torques(semiquad_robot, nominal):
    """alpha, beta and gamma of eq. (12) all scale with a common factor of the masses, inertias and
    rotor inertias: the same motion, every torque scaled. The gait's largest torque is 18.88 N m, so
    1.05x stays within the 20 N m motors and 1.1x does not (20.77 N m)."""
    p = semiquad_robot.params

    def scaled(f):
        return Robot(dataclasses.replace(p, m=frozen_array(f * p.m), Iy=frozen_array(f * p.Iy),
                                         Ia=frozen_array(f * p.Ia)))

    a, b = ideal_tracking(semiquad_robot, nominal), ideal_tracking(scaled(1.05), nominal)
    assert b.ok
    for sa, sb in zip(a.steps, b.steps):
        for ga, gb in zip(sa.segments, sb.segments):
            assert abs(ga.theta_end - gb.theta_end) < 1e-9 and ga.end == gb.end
            np.testing.assert_allclose(gb.profile.tau, 1.05 * ga.profile.tau, rtol=1e-8, atol=1e-9)
    heavy = ideal_tracking(scaled(1.1), nominal)
    assert heavy.kind == "limits" and "N m over the limit 20" in heavy.reason


def test_a_shortfall_and_a_missed_landing_agree_with_a_time_integration_of_eq_12(semiquad_robot, nominal):
    """+-0.5 % robots 0 and 2: robot 0's C1 turns before its switching surface, robot 2's C2 turns with
    the swing foot above the ground; both turning points and the foot's height there, by
    scipy's integration of eq. (12) on the plant (semiquad.vhc.reduced.integration)."""
    c1, c2 = nominal.segments[0].constraints, nominal.segments[1].constraints
    plant = _plant(semiquad_robot, 0, 0.005)
    res = ideal_tracking(plant, nominal)
    seg = res.steps[0].segments[0]
    assert res.kind == "switch" and seg.end == "turning" and 1e-3 < seg.shortfall < 3e-3
    m = integrate(plant, c1, nominal.segments[0].swing.theta0, 0.0, stop_at=("turning",))
    assert abs(m.theta[-1] - seg.theta_end) < 1e-6
    plant = _plant(semiquad_robot, 2, 0.005)
    res = ideal_tracking(plant, nominal)
    first, last = res.steps[0].segments
    assert res.kind == "landing" and first.end == "switch" and first.dtheta_end > 0 and last.gap > 3e-3
    m = integrate(plant, c1, nominal.segments[0].swing.theta0, 0.0, stop_at=("switch",),
                  theta_switch=first.designed_end)
    assert abs(m.dtheta[-1] - first.dtheta_end) < 1e-5
    m = integrate(plant, c2, first.designed_end, float(m.dtheta[-1]), stop_at=("turning",), turning_count=2)
    assert abs(m.theta[-1] - last.theta_end) < 1e-6
    assert abs(plant.swing_foot(c2.q(m.theta[-1]))[1] - last.gap) < 1e-6
    assert f"{1e3 * last.gap:.2f} mm above the ground" in res.reason


def test_sets_that_agree_over_a_stretch_switch_where_the_plant_turns(semiquad_robot):
    """Two sets equal on all of theta: a plant that turns short of the designed switch still switches
    (the pose is continuous there); the thesis's C1 then C2, which cross at one theta, do not."""
    c1 = thesis_balanced_gait().sets["C1"]
    same = ConstraintSet(c1.coeffs, phase=c1.phase, name="C1 again")
    gait = Gait({"C1": c1, "C1b": same}, (Segment("C1", start_theta=2.895), Segment("C1b", until="turning")))
    nom = compute_gait(semiquad_robot, gait)
    plant = _plant(semiquad_robot, 0, 0.005)
    seg = ideal_tracking(plant, nom).steps[0].segments[0]
    assert seg.end == "switch" and seg.shortfall > 1e-3


def test_the_thesis_gait_leaves_every_mismatched_robot_off_its_switches_or_landings(semiquad_robot, nominal):
    """The shipped gait (rest-to-rest half orbits that switch and land at turning points): already at
    +-0.5 % every one of 20 robots turns before a switch or lands with the foot up, up to 21 mm."""
    rep = ideal_tracking_study(20, size=0.005, robot=semiquad_robot, nominal=nominal)
    assert rep["success_rate"] == 0.0 and rep["kinds"] == {"ok": 0, "switch": 4, "landing": 16, "limits": 0,
                                                           "dynamics": 0}
    assert rep["landing_gap_m"]["max"] > 0.01
    same = ideal_tracking_study(3, size=0.0, robot=semiquad_robot, nominal=nominal)
    assert same["success_rate"] == 1.0 and same["kinds"]["ok"] == 3


@pytest.mark.parametrize("size", [0.1, 0.2])
def test_the_readmes_ideal_rows_at_10_and_20_percent(size):
    """The README's rows with the study's defaults (50 robots, seed 0, the shipped gait and robot):
    none keeps to the switches and landings (how each ended, as the README counts them); the landings
    that happen leave a median gap over 10 mm."""
    rep = ideal_tracking_study(50, size=size)
    kinds, away = {0.1: ({"ok": 0, "switch": 3, "landing": 5, "limits": 13, "dynamics": 29}, 16),
                   0.2: ({"ok": 0, "switch": 2, "landing": 2, "limits": 15, "dynamics": 31}, 19)}[size]
    assert rep["samples"] == 50 and rep["success_rate"] == 0.0 and rep["kinds"] == kinds
    assert sum("C1: from rest at theta = 2.8950 rad the plant moves away" in r["reason"] for r in rep["rows"]) == away
    assert rep["landing_gap_m"]["median"] > 0.01 and rep["standing_rate"] == 0.0


def test_the_thesis_poses_hold_the_centre_of_mass_outside_the_feet(semiquad_robot, nominal):
    """The start and touchdown poses of the front step: -4.9 and -8.9 mm (behind the stance foot)."""
    q0, q1 = nominal.segments[0].profile.q[0], nominal.segments[1].profile.q[-1]
    m0, m1 = com_margin(semiquad_robot, q0), com_margin(semiquad_robot, q1)
    assert -6e-3 < m0 < -4e-3 and -10e-3 < m1 < -8e-3
    P = semiquad_robot.joint_positions(q0)
    assert abs(m0 - (semiquad_robot.com(q0)[0] - P[0, 0])) < 1e-15  # behind the hind (stance) foot


@pytest.fixture(scope="module")
def plan():
    from semiquad.walk import design_walk

    return design_walk()


def test_the_ideal_landing_gap_predicts_the_mujoco_walk(semiquad_robot, nominal, plan):
    """+-0.5 % robots in MuJoCo with the observer (50 /s), first step: the two whose ideal-tracking
    landing gap is 0 (robots 0 and 14) land it, the two with 14.7 and 21.5 mm (7 and 13) do not
    (measured on all 20: every robot with an ideal gap <= 3.1 mm walked 4 steps, every one with
    >= 4.3 mm fell or slipped in step 0; docs/mujoco.md, "The gait under perfect tracking")."""
    rows = {r["seed"]: r for r in ideal_tracking_study(20, size=0.005, robot=semiquad_robot, nominal=nominal)["rows"]}
    samples = draw_samples(20, size=0.005)
    for seed, lands in ((0, True), (14, True), (7, False), (13, False)):
        gap = rows[seed]["landing_gaps_m"][0]
        assert (gap < 1e-3) if lands else (gap > 0.01)
        res = walk_mujoco(plan, 1, robot_mismatch=perturbed_params(plan.robot.params, samples[seed]), observer=50.0,
                          record_dt=1.0)
        assert (len(res.touchdowns) >= 1 and res.status == "ok") == lands, (seed, res.status, res.reason)


def test_the_readmes_ideal_figure_numbers(semiquad_robot, nominal):
    """README: the share of the 50 robots whose first landing turns within 3 mm of the ground, at
    +-0.25, 1 and 10 % (`semiquad figures OUT --ideal`)."""
    from semiquad.figures.ideal_figure import ideal_curves

    rates = [c["landed_within"] for c in ideal_curves(semiquad_robot, nominal, (0.0025, 0.01, 0.1))]
    assert rates == [0.72, 0.20, 0.02]


def test_a_set_whose_start_the_plant_leaves_backwards_is_reported_as_such(semiquad_robot, nominal):
    """+-10 % robot 0: at C1's start, at rest, eq. (12)'s acceleration on the plant points away from
    C1's end (on the design robot towards it), and the verdict names it instead of a shortfall."""
    from semiquad.vhc.reduced.coefficients import acceleration

    c1, th0 = nominal.segments[0].constraints, nominal.segments[0].swing.theta0
    plant = _plant(semiquad_robot, 0, 0.1)
    assert acceleration(semiquad_robot, c1, th0, 0.0) > 0 > acceleration(plant, c1, th0, 0.0)
    res = ideal_tracking(plant, nominal)
    seg = res.steps[0].segments[0]
    assert res.kind == "dynamics" and seg.end == "away" and seg.shortfall == pytest.approx(0.015006, abs=1e-5)
    assert res.reason.startswith("C1: from rest at theta = 2.8950 rad the plant moves away from its designed end")


def test_the_mujoco_studys_ideal_row_never_takes_a_row_down(semiquad_robot, nominal, monkeypatch):
    """`robustness.ideal_row`: the study's verdict for a robot, and a failure of the diagnostic itself
    reported in the row ('error') instead of raised."""
    from semiquad.engine import robustness as rb

    row = rb.ideal_row(_plant(semiquad_robot, 2, 0.005), nominal)
    alone = ideal_tracking_study(3, size=0.005, robot=semiquad_robot, nominal=nominal)["rows"][2]
    assert row["kind"] == alone["kind"] == "landing" and row["landing_gaps_m"] == alone["landing_gaps_m"]

    def broken(plant, nominal):
        raise ValueError("a NaN speed")

    monkeypatch.setattr(rb, "ideal_tracking", broken)
    row = rb.ideal_row(semiquad_robot, nominal)
    assert row["kind"] == "error" and row["reason"] == "a NaN speed" and row["landing_gaps_m"] == []
