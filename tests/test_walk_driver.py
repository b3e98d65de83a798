"""The one walk loop: a fake plant runs through the same driver as the own model and MuJoCo."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import semiquad.engine.mujoco_walk as mujoco_walk
import semiquad.walk.simulate as simulate
from semiquad.walk import design_walk, driver
from semiquad.walk.plant import Impact, Landing, PhaseEnd


@pytest.fixture(scope="module")
def plan():
    return design_walk()


class FakePlant:
    """A plant that advances its clock by the design's durations and logs every call; ``fail_at``:
    (step, phase kind, status) where a phase ends otherwise."""

    name = "fake"

    def __init__(self, plan, fail_at=None):
        self.plan, self.t, self.calls, self.fail_at = plan, 0.0, [], fail_at
        self.x = 0.0

    @property
    def time(self):
        return self.t

    def state(self):
        return np.zeros(7), np.zeros(7)

    def _end(self, step, kind, completed=True):
        if self.fail_at is not None and self.fail_at[:2] == (step.index, kind):
            return PhaseEnd(self.fail_at[2], f"fake {kind} failure", self.t, kind, completed=False)
        return PhaseEnd("ok", "", self.t, kind, completed)

    def begin_step(self, step):
        self.calls.append(("begin", step.index, step.gait_step))
        return self.x

    def single_support(self, phase, step, cancel):
        self.calls.append(("segment", step.index, phase.label, phase.last, phase.held))
        self.t += phase.nominal_duration
        return self._end(step, "segment")

    def touchdown(self, step):
        self.calls.append(("touchdown", step.index))
        self.x += 0.07
        return Landing(self.t, np.zeros(7), np.zeros(7), 0.07, 0.0, 0.01, "contact")

    def impact(self, step):
        self.calls.append(("impact", step.index))
        X = self.plan.cycle.start_pose(step.gait_step, np.array([0.0, 0.0, self.plan.gait.step_lengths[0], 0.0]))
        P = self.plan.model.joint_positions(X)
        return Impact(X, np.concatenate([P[0], P[-1]]), 1e-3)

    def double_support(self, step, cancel):
        self.calls.append(("ds", step.index, step.double_support is not None))
        self.t += 1.0
        return self._end(step, "ds")

    def end_step(self, step):
        return {"max_torque": 1.5, "stance_slip": 0.0}

    def arrays(self):
        z = np.zeros
        return dict(t=z(0), X=z((0, 7)), dX=z((0, 7)), u=z((0, 4)), F_hind=z((0, 2)), F_front=z((0, 2)),
                    phase=np.zeros(0, dtype=str))


def test_a_fake_plant_runs_every_designed_phase_in_order(plan, monkeypatch):
    """Two steps: per step begin, each designed segment (the last to touchdown, the first held from the
    second step on), touchdown, impact, the shared double-support plan, the double support; one
    step record each, whose segment times are the plant's."""
    monkeypatch.setattr("semiquad.walk.phases.plan_double_support",
                        lambda plan, X, feet, nxt, warm: ("plan", X, nxt))
    fake = FakePlant(plan)
    res = driver.run_walk(plan, fake, 2)
    assert res.status == "ok" and res.plant == "fake" and len(res.steps) == 2
    expected = []
    for n in range(2):
        gs = n % len(plan.steps)
        expected.append(("begin", n, gs))
        segs = plan.steps[gs]
        for j, k in enumerate(segs):
            expected.append(("segment", n, plan.gait.segments[k].label, j == len(segs) - 1, n > 0 and j == 0))
        expected += [("touchdown", n), ("impact", n), ("ds", n, True)]
    assert fake.calls == expected
    for r in res.steps:
        nominal = tuple(plan.gait.segments[k].swing.duration for k in plan.steps[r.index % len(plan.steps)])
        np.testing.assert_allclose(r.segment_times, nominal, rtol=1e-12)
        assert r.nominal_segment_times == pytest.approx(nominal)
        assert r.step_length == 0.07 and r.max_torque == 1.5 and r.touchdown == "contact"
    assert len(res.touchdowns) == 2


@pytest.mark.parametrize("kind,status", [("segment", "fell"), ("ds", "slipped")])
def test_a_phase_that_fails_ends_the_walk_with_its_status_and_where(plan, monkeypatch, kind, status):
    monkeypatch.setattr("semiquad.walk.phases.plan_double_support",
                        lambda plan, X, feet, nxt, warm: ("plan", X, nxt))
    fake = FakePlant(plan, fail_at=(1, kind, status))
    res = driver.run_walk(plan, fake, 3)
    assert res.status == status and res.reason == f"fake {kind} failure"
    assert res.where.step == 1 and len(res.steps) == 1  # the failed step has no record
    assert res.where.segment == (plan.gait.segments[plan.steps[1][0]].label if kind == "segment" else "DS")
    assert "step 2" in str(res.where)  # people count steps from 1


def test_no_double_support_plan_is_a_failed_walk(plan, monkeypatch):
    """The shared planner refuses the touchdown pose: status 'failed', no record, no double support run."""
    from semiquad.walk.double_support.closed_chain import DoubleSupportError

    def refuse(*a):
        raise DoubleSupportError("the feet are 5 m apart")

    monkeypatch.setattr("semiquad.walk.phases.plan_double_support", refuse)
    fake = FakePlant(plan)
    res = driver.run_walk(plan, fake, 1)
    assert not any(c[0] == "ds" for c in fake.calls)
    assert res.status == "failed" and "no double-support plan" in res.reason and res.steps == ()


def test_cancel_before_a_phase_keeps_the_steps_so_far(plan, monkeypatch):
    monkeypatch.setattr("semiquad.walk.phases.plan_double_support",
                        lambda plan, X, feet, nxt, warm: ("plan", X, nxt))

    class CancelAfterFirstStep(FakePlant):
        def end_step(self, step):
            cancel.set()
            return super().end_step(step)

    cancel = threading.Event()
    res = driver.run_walk(plan, CancelAfterFirstStep(plan), 5, cancel=cancel)
    assert res.status == "cancelled" and len(res.steps) == 1 and res.where.step == 1


def test_the_own_model_and_mujoco_walk_through_the_same_driver(plan, monkeypatch):
    """simulate_walk and walk_mujoco both hand their plant to driver.run_walk (the call graph)."""
    seen = []
    inner = driver.run_walk

    def spy(plan, plant, steps, **kw):
        seen.append(type(plant).__name__)
        return inner(plan, plant, steps, **kw)

    monkeypatch.setattr(simulate, "run_walk", spy)
    monkeypatch.setattr(mujoco_walk, "run_walk", spy)
    stop = threading.Event()
    stop.set()  # both stop before their first phase
    assert simulate.simulate_walk(plan, 1, cancel=stop).status == "cancelled"
    assert mujoco_walk.walk_mujoco(plan, 1, cancel=stop).status == "cancelled"
    assert seen == ["ModelPlant", "MujocoWalkPlant"]
