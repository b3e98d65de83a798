"""Walking on the full 7-DOF dynamics: single supports, switches, impacts and double supports.

One step of the gait is a run of single-support segments on one stance foot
(:mod:`semiquad.walk.single_support`), then touchdown, the impact and the double support:

* impact: :func:`semiquad.walk.impact.impact` (rigid, both feet held; or ``impact_model='stop'``);
* double support: :class:`semiquad.walk.double_support.DoubleSupportController` from the post-impact
  state to the next step's start pose placed on the actual feet
  (:func:`semiquad.walk.cycle.holdable_start`) on a reference the feet can carry and that keeps the
  joints off the ground (:mod:`semiquad.walk.feasible_reference`), ending at lift-off.

:func:`simulate_walk` returns per-step numbers and a time series of world joint positions
(:class:`~semiquad.walk.records.WalkResult`), the API the studio's Walk tab plays;
:mod:`semiquad.walk.step_map` builds the step-to-step map on :func:`walk_from`.

What the double support does to the hybrid problem: it tracks its reference to ~1e-4 rad before it
hands over, so the step-to-step map is a near-deadbeat reset (all ten return-map multipliers
|mu| <= 1e-6 on the thesis gait) and a perturbation only changes the step it happens in
(``tests/test_walk.py``). The hybrid linearization sees the same: its step jump (the ideal
reconfiguration) has rank one, through the step length. The closed-loop cycle is not the thesis
gait: every step after the first starts from a holdable pose (some 0.1-0.2 rad off in y), so the
single supports take 2.71-2.74 s instead of 2.39 s; the steps are 0.07645 m (hybrid controller)
or 0.0762 m (per segment) instead of 0.07646 m (``semiquad walk``, README).

Units: t [s], lengths [m], angles [rad], forces [N], impulses [N s].
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.blas import single_threaded_blas
from semiquad.control.transverse import coordinates
from semiquad.model.floating import floating_from_pinned
from semiquad.progress import Progress, cancelled, report
from semiquad.walk.closed_chain import DoubleSupportError, project_to_chain
from semiquad.walk.cycle import WalkError, holdable_start
from semiquad.walk.double_support import DoubleSupportController, simulate_double_support
from semiquad.walk.feasible_reference import plan_feasible_reconfiguration
from semiquad.walk.impact import impact
from semiquad.walk.plan import WalkPlan
from semiquad.walk.records import StepRecord, WalkResult
from semiquad.walk.single_support import ENDS_OK, SingleSupport
from semiquad.walk.stance import on_branch, stance_coordinates, swing_point

GROUND_TOLERANCE = 1e-5  # [m]: the identified gait's poses put the feet within 5 um of the ground


@dataclass
class _Trace:
    """The time series of a walk as it grows, and its per-step records."""

    t: list[NDArray[np.float64]] = field(default_factory=list)
    X: list[NDArray[np.float64]] = field(default_factory=list)
    dX: list[NDArray[np.float64]] = field(default_factory=list)
    phase: list[NDArray[np.str_]] = field(default_factory=list)
    steps: list[StepRecord] = field(default_factory=list)
    touchdowns: list[NDArray[np.float64]] = field(default_factory=list)

    def add(self, t: NDArray[np.float64], X: NDArray[np.float64], dX: NDArray[np.float64], label: str) -> None:
        self.t.append(t)
        self.X.append(X)
        self.dX.append(dX)
        self.phase.append(np.full(len(t), label))

    def result(self, plan: WalkPlan, status: str) -> WalkResult:
        nd = plan.model.ndof
        if self.t:
            T, Xs, dXs = np.concatenate(self.t), np.concatenate(self.X), np.concatenate(self.dX)
            ph = np.concatenate(self.phase)
        else:
            T, Xs, dXs, ph = np.zeros(0), np.zeros((0, nd)), np.zeros((0, nd)), np.zeros(0, dtype=str)
        pts = plan.model.joint_positions(Xs) if len(Xs) else np.zeros((0, plan.model.n + 1, 2))
        tds = np.array(self.touchdowns).reshape(-1, 2 * nd)
        return WalkResult(tuple(self.steps), T, Xs, dXs, pts, ph, status, tds)


class _Supported(Exception):
    """Internal: a phase of a step failed; carries the walk's status line."""


def _single_supports(
    plan: WalkPlan, trace: _Trace, n: int, gs: int, X: NDArray[np.float64], dX: NDArray[np.float64], t: float,
    *, first_step: int, sample_dt: float, cancel: threading.Event | None, tau_max: NDArray[np.float64] | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, str, float, float]:
    """The single-support segments of gait step ``gs`` (walk step n): (X, dX, t, touchdown kind,
    least stance margin, largest |u| at the samples [N m]) at touchdown. Raises _Supported with the
    status when a segment fails."""
    stance = plan.stances[gs]
    segs = plan.steps[gs]
    kind, margin, umax = "ground", np.inf, 0.0
    for j, k in enumerate(segs):
        if cancelled(cancel):
            raise _Supported("cancelled")
        until = "touchdown" if j == len(segs) - 1 else "switch"
        seg = plan.gait.segments[k]
        ss = SingleSupport(plan.model, plan.controllers[k], stance, plan.mu, plan.schedule(k), tau_max=tau_max,
                           aim=plan.landing(k))
        r = ss.run(
            X, dX, t, until=until, nominal_duration=seg.swing.duration, sample_dt=sample_dt,
            held=plan.held_liftoff and j == 0 and n + first_step > 0,
        )
        trace.add(r.t, r.Xs, r.dXs, seg.label)
        margin = min(margin, r.stance_margin)
        umax = max(umax, r.max_torque)
        X, dX, t = r.X, r.dX, float(r.t[-1])
        if r.end not in ENDS_OK or (until == "switch" and r.end != "switch"):
            raise _Supported(f"step {n}, segment {seg.label}: {r.end}")
        if until == "touchdown":
            kind = "ground" if r.end == "touchdown" else "turning"
    return X, dX, t, kind, margin, umax


CONE_TOLERANCE = 1e-6  # [N] a double support whose least cone margin mu F_y - |F_x| is below -this slips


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
    """Walk ``n_steps`` from a single-support start ('single') or a pre-impact touchdown state
    ('touchdown'), gait step ``first_step`` first; returns the walk and the last state (X, dX).

    ``progress(fraction, message)`` as each segment starts; ``cancel`` is looked at before each
    segment and each double support: once set, the walk ends there with status 'cancelled' and the
    steps so far. ``final_ds=False`` stops at the last touchdown (the return map's end).
    ``warm_starts``, ``saturate``: see :func:`simulate_walk`.
    """
    warm = dict(plan.ds_warm_starts) if warm_starts is None else warm_starts
    tau_max = plan.tau_max if saturate else None
    m = plan.model
    ns = len(plan.steps)
    trace = _Trace()
    status = "ok"
    t = t0
    X, dX = np.array(X, float), np.array(dX, float)
    for n in range(n_steps):
        report(progress, n / max(n_steps, 1), f"step {n + 1} of {n_steps}")
        gs = (first_step + n) % ns
        stance = plan.stances[gs]
        sw = swing_point(stance, m.n)
        t_start = t
        swing_x0 = float(m.joint_positions(X)[sw, 0])
        kind, margin_ss, umax_ss = "ground", np.inf, 0.0
        try:
            if start == "touchdown" and n == 0:
                swing_x0 = float("nan")
            else:
                X, dX, t, kind, margin_ss, umax_ss = _single_supports(
                    plan, trace, n, gs, X, dX, t, first_step=first_step, sample_dt=sample_dt, cancel=cancel,
                    tau_max=tau_max,
                )
        except _Supported as e:
            status = str(e)
            break
        P = m.joint_positions(X)
        h_td = float(P[sw, 1])
        v_td = float(np.linalg.norm(m.joint_jacobians(X)[sw] @ dX))
        trace.touchdowns.append(np.concatenate([X, dX]))
        if not final_ds and n == n_steps - 1:
            break
        if cancelled(cancel):
            status = "cancelled"
            break
        feet = np.concatenate([P[0], P[-1]])
        feet[1] = feet[3] = 0.0
        if abs(h_td) > 1e-9:
            X = project_to_chain(m, X, feet)
        orb = plan.controllers[plan.steps[gs][-1]].orbit
        q, dq = stance_coordinates(X, dX, stance)
        xp = float(np.max(np.abs(coordinates(orb, on_branch(q, orb.theta0), dq))))
        imp = impact(m, X, dX, model_kind=plan.impact_model, mu=plan.mu)
        nxt = (gs + 1) % ns  # double support to the next step's start pose, on the feet where they are
        try:
            goal_nom = plan.cycle.start_pose(nxt, feet)
            goal = holdable_start(plan.cycle, nxt, feet)
            fr = plan_feasible_reconfiguration(
                m, X, goal, duration=plan.ds_duration, mu=plan.mu, clearance=plan.ds_clearance,
                warm_start=warm.get(nxt)
            )
            warm[nxt] = fr.coefficients
            ds_plan = fr.plan
            ctrl = DoubleSupportController(m, ds_plan, mu=plan.mu, margin=plan.ds_margin, tau_max=tau_max)
            ds = simulate_double_support(ctrl, X, imp.dX_plus, dt=4e-3, settle=plan.ds_settle, lifting=None)
        except DoubleSupportError as e:
            status = f"step {n}, double support: {e}"
            break
        trace.add(t + ds.t, ds.X, ds.dX, "DS")
        e = ds.X[-1] - goal_nom
        e[2:] = np.angle(np.exp(1j * e[2:]))
        trace.steps.append(StepRecord(
            index=n, stance=stance, t_start=t_start, t_touchdown=t, t_end=t + float(ds.t[-1]),
            single_support_time=t - t_start,
            nominal_single_support_time=plan.nominal_single_support_time(gs),
            step_length=float(P[sw, 0]) - swing_x0, nominal_step_length=plan.gait.step_lengths[gs],
            touchdown=kind, touchdown_height=h_td, touchdown_speed=v_td,
            impulse_margin_hind=imp.margin_hind, impulse_margin_front=imp.margin_front,
            energy_loss=imp.energy_loss, ds_margin_hind=float(ds.margin_hind.min()),
            ds_margin_front=float(ds.margin_front.min()), stance_margin=margin_ss, x_perp_touchdown=xp,
            liftoff_error=float(np.max(np.abs(e))),
            max_torque=max(umax_ss, float(np.max(np.abs(ds.u)))),
        ))
        if ds.status != "ok":
            status = f"step {n}, double support: {ds.status}"
            break
        least = float(min(ds.margin_hind.min(), ds.margin_front.min()))
        if least < -CONE_TOLERANCE:  # the own model holds the feet; a real foot would slide
            k = int(np.argmin(np.minimum(ds.margin_hind, ds.margin_front)))
            status = (f"step {n}, double support: a foot's reaction left its friction cone at t = "
                      f"{t + float(ds.t[k]):.3f} s (cone margin {least:.3g} N, expected >= 0): it would slip")
            break
        t = t + float(ds.t[-1])
        X, dX = ds.X[-1], ds.dX[-1]
    if status == "ok":
        report(progress, 1.0, f"{n_steps} steps walked")
    return trace.result(plan, status), (X, dX)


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
            (:func:`~semiquad.walk.feasible_reference.plan_feasible_reconfiguration`), updated in
            place as the walk plans; None: a copy of ``plan.ds_warm_starts``, left as it was. A walk
            therefore depends only on its arguments (SLSQP's answer depends on where it starts: a
            walk that wrote its plans back into the plan changed every later walk of it). Pass one
            dict to several walks to keep their plans warm.
        saturate: the motors are limited to the robot file's tau_max, as MuJoCo's are (default):
            the double support's force distribution keeps its torques within them
            (:func:`~semiquad.walk.force_distribution.distribute`), and the single support's are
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
