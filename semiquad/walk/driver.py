"""The one walk loop: a plan's phases, step after step, on any plant.

:func:`run_walk` is the walk of every plant (the own 7-DOF model through
:func:`semiquad.walk.simulate_walk`, MuJoCo through :func:`semiquad.engine.walk_mujoco`, a test's fake
plant directly). Per step it runs :func:`semiquad.walk.phases.step_phases` on the plant, stops at the
first phase that did not end as designed, and builds the step's one
:class:`~semiquad.walk.records.StepRecord` from what the phases measured and the plant's statistics.
Progress is reported as each step starts; ``cancel`` is looked at before each phase (and by the
plant inside long phases). The wall time per kind of phase goes to :attr:`WalkResult.timing`.

Units: t [s], lengths [m].
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semiquad.progress import Progress, cancelled, report
from semiquad.status import Status, Where
from semiquad.walk.phases import (
    DoubleSupportPhase,
    ImpactPhase,
    StepContext,
    TouchdownPhase,
    WalkState,
    step_phases,
)
from semiquad.walk.plan import WalkPlan
from semiquad.walk.plant import Plant
from semiquad.walk.records import StepRecord, WalkResult

log = logging.getLogger(__name__)


def run_walk(
    plan: WalkPlan,
    plant: Plant,
    steps: int,
    *,
    first_step: int = 0,
    start: str = "single",
    final_ds: bool = True,
    warm_starts: dict[int, NDArray[np.float64]] | None = None,
    settings: dict[str, Any] | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> WalkResult:
    """Walk ``steps`` steps of ``plan`` on ``plant`` (already at its start state), gait step
    ``first_step`` first.

    Args:
        start: 'single' (the plant is in single support) or 'touchdown' (at a pre-impact state: the
            first step has no single support).
        final_ds: False stops at the last touchdown (the return map's end).
        warm_starts: per gait step, the double-support plans' lead-in coefficients to start from,
            updated in place; None: a copy of ``plan.ds_warm_starts``, left as it was, so that a walk
            depends only on its arguments.
        settings: recorded in the result.
        progress: ``progress(fraction, message)`` as each step starts; cancel: once set, the walk
            ends with status 'cancelled' and the steps so far.
    """
    walk = WalkState(plan, dict(plan.ds_warm_starts) if warm_starts is None else warm_starts, cancel)
    ns = len(plan.steps)
    records: list[StepRecord] = []
    status: Status = "ok"
    reason = f"{steps} steps walked"
    where = Where()
    t0 = plant.time
    wall = time.perf_counter()
    spent = {"single_support": [0.0, 0.0], "double_support": [0.0, 0.0]}  # [simulated, wall] [s]
    planning = 0.0
    for n in range(steps):
        report(progress, n / max(steps, 1), f"step {n + 1} of {steps}")
        gs = (first_step + n) % ns
        single = not (start == "touchdown" and n == 0)
        step = StepContext(n, gs, plan.stances[gs], plan.steps[gs], plant.time)
        step.swing_x0 = plant.begin_step(step) if single else float("nan")
        phases = step_phases(plan, gs, lift_held=plan.held_liftoff and n + first_step > 0, single=single)
        stop = False
        for phase in phases:
            if isinstance(phase, ImpactPhase) and not final_ds and n == steps - 1:
                stop = True  # the return map's end: the last touchdown
                break
            if cancelled(cancel):
                status, reason, where = "cancelled", "cancelled", Where(plant.time, n)
                stop = True
                break
            t_phase, w_phase = plant.time, time.perf_counter()
            end = phase.run(plant, step, walk)
            kind = "double_support" if isinstance(phase, DoubleSupportPhase) else "single_support"
            if not isinstance(phase, (TouchdownPhase, ImpactPhase)):
                spent[kind][0] += plant.time - t_phase
                spent[kind][1] += time.perf_counter() - w_phase
            if isinstance(phase, ImpactPhase):
                planning += step.planning_wall
            if isinstance(phase, DoubleSupportPhase) and end.completed:
                records.append(_record(plan, plant, step))
            if end.status != "ok":
                status, reason = end.status, end.reason
                where = Where(end.t, n, phase.label)
                stop = True
                break
        if stop:
            break
    wall = time.perf_counter() - wall
    if status == "ok":
        report(progress, 1.0, reason)
    log.info("walk on %s: %s (%s), %d steps, %.2f s simulated in %.2f s", plant.name, status, reason,
             len(records), plant.time - t0, wall)
    arrays = plant.arrays()
    X = arrays["X"]
    points = plan.model.joint_positions(X) if len(X) else np.zeros((0, plan.model.n + 1, 2))
    return WalkResult(
        steps=tuple(records), status=status, reason=reason, where=where, points=points,
        touchdowns=np.array(walk.touchdowns).reshape(-1, 2 * plan.model.ndof), plant=plant.name,
        settings=dict(settings or {}), sim_time=plant.time - t0, wall_time=wall,
        timing={"single_support_sim": spent["single_support"][0], "single_support_wall": spent["single_support"][1],
                "double_support_sim": spent["double_support"][0], "double_support_wall": spent["double_support"][1],
                "double_support_planning_wall": planning},
        **arrays,
    )


def _record(plan: WalkPlan, plant: Plant, step: StepContext) -> StepRecord:
    """The step's record from what its phases measured (the double support has run)."""
    ld, imp, ds = step.landing, step.impact, step.ds_end
    assert ld is not None and imp is not None and ds is not None  # the phases ran in order
    segs = step.segments if step.segment_ends else ()
    return StepRecord(
        index=step.index, stance=step.stance, t_start=step.t_start, t_touchdown=ld.t, t_end=ds.t,
        single_support_time=ld.t - step.t_start,
        nominal_single_support_time=plan.nominal_single_support_time(step.gait_step),
        segment_times=step.segment_times(),
        nominal_segment_times=tuple(float(plan.gait.segments[k].swing.duration) for k in segs),
        step_length=ld.step_length, nominal_step_length=float(plan.gait.step_lengths[step.gait_step]),
        touchdown=ld.kind, touchdown_height=ld.height, touchdown_speed=ld.speed, x_perp_touchdown=imp.x_perp,
        impulse_margin_hind=imp.impulse_margin_hind, impulse_margin_front=imp.impulse_margin_front,
        energy_loss=imp.energy_loss, **plant.end_step(step),
    )
