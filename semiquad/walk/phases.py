"""The phases of a walk's step, as objects that one driver runs on any plant.

A step of gait step ``gs`` is the list :func:`step_phases` returns: one :class:`SegmentPhase` per
designed single-support segment (the first half of its constraint set's rocking orbit, from rest to
the turning point, thesis section 4.2; the step's last one ends at touchdown), then
:class:`TouchdownPhase`, :class:`ImpactPhase` and :class:`DoubleSupportPhase` (the closed-chain
reconfiguration to the next step's start pose on the feet where they landed). Each phase's
:meth:`run` asks the plant (:class:`~semiquad.walk.plant.Plant`) to carry it out and writes what it
measured into the step's :class:`StepContext`; a new kind of phase is a new class here, not a branch
in a plant's loop.

The double support's plan is made here, once for every plant
(:func:`plan_double_support`): the next step's start pose placed on the measured feet
(:func:`semiquad.walk.cycle.holdable_start`) and a reference the feet can carry that keeps the
joints off the ground (:func:`semiquad.walk.double_support.controller.plan_feasible_reconfiguration`).

Units: t [s], lengths [m], angles [rad].
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from semiquad.walk.cycle import WalkError, holdable_start
from semiquad.walk.double_support.closed_chain import DoubleSupportError
from semiquad.walk.double_support.feasible_reference import plan_feasible_reconfiguration
from semiquad.walk.plan import WalkPlan
from semiquad.walk.plant import DoubleSupportPlan, PhaseEnd, Plant, Segment, StepContext


def plan_double_support(
    plan: WalkPlan, X: NDArray[np.float64], feet: NDArray[np.float64], next_step: int,
    warm: dict[int, NDArray[np.float64]],
) -> DoubleSupportPlan:
    """The double support from the touchdown state X (7,) on ``feet`` (4,) [m] to gait step
    ``next_step``'s start; ``warm``: per gait step, the lead-in coefficients to start SLSQP from,
    updated in place.

    Raises:
        DoubleSupportError, WalkError: no plan from this pose.
    """
    goal_nom = plan.cycle.start_pose(next_step, feet)
    goal = holdable_start(plan.cycle, next_step, feet)
    fr = plan_feasible_reconfiguration(
        plan.model, X, goal, duration=plan.ds_duration, mu=plan.mu, clearance=plan.ds_clearance,
        warm_start=warm.get(next_step),
    )
    warm[next_step] = fr.coefficients
    return DoubleSupportPlan(fr.plan, goal_nom, next_step)


# a segment that ends at a constraint switch after less than this share of its designed duration was
# skipped: its end surface was already behind the state it started from
SKIP_FRACTION = 0.05


@dataclass(frozen=True)
class SegmentPhase:
    """One designed single-support segment (:class:`~semiquad.walk.plant.Segment`)."""

    segment: Segment

    @property
    def label(self) -> str:
        return self.segment.label

    def run(self, plant: Plant, step: StepContext, walk: WalkState) -> PhaseEnd:
        """The plant runs the segment; one that ends at a constraint switch after less than
        :data:`SKIP_FRACTION` of its designed duration ends 'skipped' (the step did not run its design)."""
        end = plant.single_support(self.segment, step, walk.cancel)
        step.segment_ends.append(end)
        seg = self.segment
        if end.status == "ok" and not seg.last:
            ran = step.segment_times()[-1]
            if ran < SKIP_FRACTION * seg.nominal_duration:
                end = end._replace(status="skipped", reason=(
                    f"segment {seg.label} ran {ran:.3f} s of its designed {seg.nominal_duration:.3f} s: "
                    "its end surface was already behind the state it started from"))
        return end


@dataclass(frozen=True)
class TouchdownPhase:
    """The swing foot reaches the ground: the pre-impact state and the step's length."""

    label: str = "touchdown"

    def run(self, plant: Plant, step: StepContext, walk: WalkState) -> PhaseEnd:
        step.landing = plant.touchdown(step)
        walk.touchdowns.append(np.concatenate([step.landing.X, step.landing.dX]))
        return PhaseEnd("ok", "", step.landing.t, step.landing.kind)


@dataclass(frozen=True)
class ImpactPhase:
    """The impact and the plan of the double support that follows it (made here for every plant)."""

    label: str = "impact"

    def run(self, plant: Plant, step: StepContext, walk: WalkState) -> PhaseEnd:
        step.impact = imp = plant.impact(step)
        nxt = (step.gait_step + 1) % len(walk.plan.steps)
        t0 = time.perf_counter()
        try:
            step.double_support = plan_double_support(walk.plan, imp.X, imp.feet, nxt, walk.warm)
        except (DoubleSupportError, WalkError) as e:
            return PhaseEnd("failed", f"no double-support plan from the touchdown pose ({e})", plant.time,
                            "no plan", completed=False)
        finally:
            step.planning_wall = time.perf_counter() - t0
        return PhaseEnd("ok", "", plant.time, "planned")


@dataclass(frozen=True)
class DoubleSupportPhase:
    """Both feet on the ground, the planned reconfiguration to the next step's start, to lift-off."""

    label: str = "DS"

    def run(self, plant: Plant, step: StepContext, walk: WalkState) -> PhaseEnd:
        step.ds_end = end = plant.double_support(step, walk.cancel)
        return end


Phase = SegmentPhase | TouchdownPhase | ImpactPhase | DoubleSupportPhase


@dataclass
class WalkState:
    """What the phases share across steps: the plan, the double supports' warm starts, the
    touchdown states so far, the cancel event."""

    plan: WalkPlan
    warm: dict[int, NDArray[np.float64]]
    cancel: threading.Event | None = None
    touchdowns: list[NDArray[np.float64]] = field(default_factory=list)


def step_phases(plan: WalkPlan, gait_step: int, *, lift_held: bool, single: bool = True) -> list[Phase]:
    """The phases of gait step ``gait_step``: its segments (none with ``single=False``: a walk that
    starts at a touchdown), touchdown, impact and double support; ``lift_held``: its first segment
    starts from a double support with the swing foot held (``plan.held_liftoff``)."""
    segs = plan.steps[gait_step]
    phases: list[Phase] = []
    if single:
        for j, k in enumerate(segs):
            seg = plan.gait.segments[k]
            phases.append(SegmentPhase(Segment(k, j, seg.label, j == len(segs) - 1, lift_held and j == 0,
                                               float(seg.swing.duration))))
    phases += [TouchdownPhase(), ImpactPhase(), DoubleSupportPhase()]
    return phases
