"""The walk stays on or above the ground: every joint point, every sample, every phase (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.model.floating import floating_from_pinned
from semiquad.walk import design_walk, simulate_walk
from semiquad.walk.cycle import holdable_start
from semiquad.walk.double_support.controller import (
    GROUND_TOLERANCE,
    DoubleSupportController,
    simulate_double_support,
)
from semiquad.walk.double_support.reconfiguration import plan_reconfiguration
from semiquad.walk.impact import impact
from semiquad.walk.simulate import walk_from

STEPS = 4  # two double supports of each kind (after a front step and after a hind step)


@pytest.fixture(scope="module")
def plan():
    return design_walk()


@pytest.fixture(scope="module")
def walk(plan):
    return simulate_walk(plan, STEPS, sample_dt=0.02)


def test_every_joint_stays_above_the_ground(walk):
    """The shipped default walk: status 'ok', all steps, and no joint point (knees, hips) more than
    GROUND_TOLERANCE = 1 mm below the ground at any sample of any phase (single and double supports);
    the feet likewise (a held foot sits on it)."""
    assert walk.status == "ok", walk.status
    assert len(walk.steps) == STEPS
    heights = walk.points[:, :, 1]
    for phase in np.unique(walk.phase):
        low = heights[walk.phase == phase].min(axis=0)
        assert low.min() >= -GROUND_TOLERANCE, (phase, low)


def test_double_support_reports_a_joint_in_the_ground(plan):
    """The diagnosis: the straight reconfiguration (joint angles interpolated, projected onto the
    chain) from the first touchdown cannot be tracked with unilateral forces (the touchdown pose holds
    the centre of mass behind the hind foot): the robot turns back about the hind foot and the hind
    knee reaches the ground; the run stops there with that status."""
    q0, dq0 = plan.gait.segments[0].profile.q[0], plan.gait.segments[0].profile.dq[0]
    X, dX = floating_from_pinned(plan.robot, q0, dq0)
    _, (X, dX) = walk_from(plan, X, dX, n_steps=1, final_ds=False)
    m = plan.model
    feet = np.concatenate([m.joint_positions(X)[0], m.joint_positions(X)[-1]])
    feet[1] = feet[3] = 0.0
    imp = impact(m, X, dX, mu=plan.mu)
    ds_plan = plan_reconfiguration(m, X, holdable_start(plan.cycle, 1, feet), duration=plan.ds_duration)
    assert ds_plan.min_height > 0.04  # the reference itself is well clear of the ground ...
    ctrl = DoubleSupportController(m, ds_plan, mu=plan.mu, margin=plan.ds_margin)
    run = simulate_double_support(ctrl, X, imp.dX_plus, dt=4e-3, lifting=None)
    # ... the motion is not
    assert run.status.startswith("a joint hit the ground: P1"), run.status
    assert m.joint_positions(run.X[-1])[1, 1] < -GROUND_TOLERANCE
    assert m.joint_positions(run.X[:-1])[:, 1:5, 1].min() >= -GROUND_TOLERANCE


def test_the_plans_clearance_is_the_plan_setting(plan, walk):
    """``WalkPlan.ds_clearance`` reaches the double-support plans: asked for 12 mm the knees and hips
    stay >= 8 mm up in both kinds of double support (measured 8.9 mm on the own model: the plan is
    accepted at 90 % at its samples, the tracked motion dips a little lower); with 5 mm the lowest is
    under 6 mm (measured 4.9 mm: the lead-in folds the hind shin), with the default 8 mm over it
    (measured 7.5 mm)."""
    import dataclasses

    def lowest_in_ds(w):
        ds = w.phase == "DS"
        return float(w.points[ds][:, 1:-1, 1].min())

    high = simulate_walk(dataclasses.replace(plan, ds_clearance=0.012), 2, sample_dt=0.02)
    assert high.status == "ok"
    assert lowest_in_ds(high) >= 0.008
    low = simulate_walk(dataclasses.replace(plan, ds_clearance=0.005), 2, sample_dt=0.02)
    assert low.status == "ok"
    assert lowest_in_ds(low) < 0.006 < lowest_in_ds(walk) and lowest_in_ds(high) >= 0.008
