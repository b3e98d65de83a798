"""Walking on the own 7-DOF model: the plan's phases on :class:`~semiquad.walk.model_plant.ModelPlant`.

One step of the gait is a run of single-support segments on one stance foot
(:mod:`semiquad.walk.single_support`), then touchdown, the impact and the double support
(:mod:`semiquad.walk.phases`), run by the one walk loop of every plant
(:func:`semiquad.walk.driver.run_walk`). :func:`simulate_walk` starts from the gait's first pose,
:func:`walk_from` from any state; both return a :class:`~semiquad.walk.records.WalkResult`, the API
the studio's Walk tab plays; :mod:`semiquad.walk.step_map` builds the step-to-step map on
:func:`walk_from`.

What the double support does to the hybrid problem: it tracks its reference to ~1e-4 rad before it
hands over, so the step-to-step map is a near-deadbeat reset (all ten return-map multipliers
|mu| <= 1e-6 on the thesis gait) and a perturbation only changes the step it happens in
(``tests/test_walk.py``). The hybrid linearization sees the same: its step jump (the ideal
reconfiguration) has rank one, through the step length. The closed-loop cycle is not the thesis
gait: every step after the first starts from a holdable pose (some 0.1-0.2 rad off in y), so the
single supports take 2.71-2.74 s instead of 2.39 s; the steps are 0.07645 m (hybrid controller)
or 0.0762 m (per segment) instead of 0.07646 m (``semiquad walk``).

Units: t [s], lengths [m], angles [rad], forces [N], impulses [N s].
"""

from __future__ import annotations

import threading
from typing import Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.blas import single_threaded_blas
from semiquad.model.floating import floating_from_pinned
from semiquad.progress import Progress
from semiquad.walk.cycle import WalkError
from semiquad.walk.driver import run_walk
from semiquad.walk.model_plant import ModelPlant
from semiquad.walk.plan import WalkPlan
from semiquad.walk.records import WalkResult
from semiquad.walk.stance import swing_point

GROUND_TOLERANCE = 1e-5  # [m]: the identified gait's poses put the feet within 5 um of the ground


@single_threaded_blas()
def walk_from(
    plan: WalkPlan,
    X: npt.ArrayLike,
    dX: npt.ArrayLike,
    *,
    n_steps: int,
    first_step: int = 0,
    start: Literal["single", "touchdown"] = "single",
    sample_dt: float = 0.02,
    t0: float = 0.0,
    final_ds: bool = True,
    warm_starts: dict[int, NDArray[np.float64]] | None = None,
    saturate: bool = True,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> tuple[WalkResult, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Walk ``n_steps`` on the own model from a single-support start ('single') or a pre-impact
    touchdown state ('touchdown'), gait step ``first_step`` first; returns the walk and the last
    state (X, dX).

    ``progress(fraction, message)`` as each step starts; ``cancel`` is looked at before each phase:
    once set, the walk ends there with status 'cancelled' and the steps so far. ``final_ds=False``
    stops at the last touchdown (the return map's end). ``warm_starts``, ``saturate``: see
    :func:`simulate_walk`.
    """
    plant = ModelPlant(plan, np.array(X, float), np.array(dX, float), t0=t0, sample_dt=sample_dt, saturate=saturate)
    res = run_walk(plan, plant, n_steps, first_step=first_step, start=start, final_ds=final_ds,
                   warm_starts=warm_starts, progress=progress, cancel=cancel,
                   settings=dict(steps=n_steps, first_step=first_step, start=start, sample_dt=sample_dt,
                                 saturate=saturate))
    return res, plant.state()


def lifting_offset(plan: WalkPlan, q_offset: npt.ArrayLike) -> NDArray[np.float64]:
    """``q_offset`` (n,) or its negative, whichever starts the swing foot higher (a random start
    perturbation that the ground allows, to first order)."""
    q0 = plan.gait.segments[0].profile.q[0]
    off = np.asarray(q_offset, dtype=float)
    sw = swing_point(plan.stances[0], plan.robot.n)
    up = plan.robot.joint_positions(q0 + off)[sw, 1] >= plan.robot.joint_positions(q0 - off)[sw, 1]
    return off if up else -off


def check_start(plan: WalkPlan, X: NDArray[np.float64], dX: NDArray[np.float64]) -> None:
    """Refuse a single-support start that the ground does not allow: the swing foot or a joint
    below the ground (more than :data:`GROUND_TOLERANCE`), or the swing foot on it moving down.

    Raises:
        WalkError: saying which point, by how much.
    """
    m = plan.model
    sw = swing_point(plan.stances[0], m.n)
    P = m.joint_positions(X)
    h = float(P[sw, 1])
    if h < -GROUND_TOLERANCE:
        raise WalkError(
            f"the start puts the swing foot {1e3 * -h:.3g} mm below the ground: expected on or above "
            "it (offsets of q2..q5 of the other sign lift it)"
        )
    low = int(np.argmin(P[1 : m.n, 1])) + 1
    if P[low, 1] < -GROUND_TOLERANCE:
        raise WalkError(f"the start puts joint point P{low} {1e3 * -P[low, 1]:.3g} mm below the ground")
    vy = float((m.joint_jacobians(X)[sw] @ dX)[1])
    if h < GROUND_TOLERANCE and vy < -1e-9:
        raise WalkError(
            f"the swing foot starts on the ground moving down at {1e3 * -vy:.3g} mm/s: expected "
            "at rest or moving up"
        )


@single_threaded_blas()
def simulate_walk(
    plan: WalkPlan,
    steps: int = 10,
    *,
    q_offset: npt.ArrayLike | None = None,
    dq_offset: npt.ArrayLike | None = None,
    sample_dt: float = 0.02,
    warm_starts: dict[int, NDArray[np.float64]] | None = None,
    saturate: bool = True,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> WalkResult:
    """Walk ``steps`` steps from the gait's first pose (hind foot at the origin) plus offsets.

    Args:
        q_offset, dq_offset: offsets (n,) of the pinned start state (eq. 29 coordinates) [rad, rad/s];
            the start must keep the swing foot on or above the ground (:func:`check_start`).
        sample_dt: spacing of the single-support samples in the time series [s] (double support is
            sampled at its control period, 4 ms).
        warm_starts: per gait step, the double-support plans' lead-in coefficients to start from
            (:func:`~semiquad.walk.double_support.feasible_reference.plan_feasible_reconfiguration`), updated in
            place as the walk plans; None: a copy of ``plan.ds_warm_starts``, left as it was. A walk
            therefore depends only on its arguments (SLSQP's answer depends on where it starts: a
            walk that wrote its plans back into the plan changed every later walk of it). Pass one
            dict to several walks to keep their plans warm.
        saturate: the motors are limited to the robot file's tau_max, as MuJoCo's are (default):
            the double support's force distribution keeps its torques within them
            (:func:`~semiquad.walk.double_support.force_distribution.distribute`), and the single support's are
            clipped. ``False``: unlimited motors (the shipped double support then asks 20.77 N m
            of a 20 N m motor after a hind-stance step, ``StepRecord.max_torque``).
        progress: ``progress(fraction, message)`` as each step starts (:mod:`semiquad.progress`).
        cancel: looked at before each segment and each double support; once set the walk stops with
            status 'cancelled', keeping the completed steps.

    Raises:
        WalkError: fewer than one step, offsets of the wrong shape, or a start the ground does not allow.
    """
    if int(steps) != steps or steps < 1:
        raise WalkError(f"steps: expected a whole number >= 1, found {steps!r}")
    n = plan.robot.n
    seg = plan.gait.segments[0]
    qo = np.zeros(n) if q_offset is None else np.asarray(q_offset, float)
    dqo = np.zeros(n) if dq_offset is None else np.asarray(dq_offset, float)
    if qo.shape != (n,) or dqo.shape != (n,):
        raise WalkError(f"q_offset, dq_offset: expected shape ({n},), found {qo.shape} and {dqo.shape}")
    X, dX = floating_from_pinned(plan.robot, seg.profile.q[0] + qo, seg.profile.dq[0] + dqo)
    check_start(plan, X, dX)
    return walk_from(
        plan, X, dX, n_steps=int(steps), sample_dt=sample_dt, warm_starts=warm_starts, saturate=saturate,
        progress=progress, cancel=cancel,
    )[0]
