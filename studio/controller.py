"""The studio's adapter to the controller of thesis sections 5-6, when it is installed.

The controller modules (``semiquad.control.transverse``, ``semiquad.control.riccati``, ``semiquad.control.closed_loop``) are
written separately; :func:`unavailable_reason` says why the controller panels stay empty, and
:func:`run_controller` runs the slow part with progress reports and cancellation: the transverse
linearization and one-shot periodic Riccati gain of the first constraint set's rocking orbit (as in
thesis section 6, from rest at the gait's start), its closed-loop Floquet multipliers, and a
closed-loop run of the full dynamics from a start perturbed by ``perturbation`` [rad] on every
actuated joint. Long work follows the library's convention (:mod:`semiquad.progress`): ``progress(fraction,
message)`` and a ``cancel`` event, looked at between the design and the run and between the run's
quarter periods, so a newer edit waits at most a quarter period of a stale simulation.
"""

from __future__ import annotations

import importlib
import importlib.util
import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.progress import Progress, check_cancel, report
from semiquad.vhc.gait import GaitResult, SegmentResult

if TYPE_CHECKING:  # the controller modules are imported where used (see unavailable_reason)
    from semiquad.control.controller import TransverseController

MODULES = ("semiquad.control.transverse", "semiquad.control.riccati", "semiquad.control.closed_loop", "semiquad.vhc.orbit")
PERIODS = 2.0  # closed-loop run length [orbit periods]


@dataclass(frozen=True)
class SetChoiceError(SemiQuadError, ValueError):
    """The Control tab names a constraint set the gait does not have."""


@dataclass(frozen=True)
class ControllerResult:
    """What the controller panels show."""

    set_name: str
    multipliers: NDArray[np.complex128] = field(repr=False)
    t: NDArray[np.float64] = field(repr=False)  # closed-loop run [s]
    xperp_norm: NDArray[np.float64] = field(repr=False)
    I: NDArray[np.float64] = field(repr=False)
    y_norm: NDArray[np.float64] = field(repr=False)
    q: NDArray[np.float64] = field(repr=False)  # (k, n)
    robot: Robot = field(repr=False)
    status: str = "ok"

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def points(self, t: float) -> NDArray[np.float64]:
        """World joint points (n+1, 2) of the closed-loop run at time t (stance foot at the origin)."""
        t = float(np.clip(t, 0.0, self.duration))
        q = np.array([np.interp(t, self.t, self.q[:, j]) for j in range(self.q.shape[1])])
        return self.robot.joint_positions(q)


def unavailable_reason() -> str | None:
    """None when every controller module is importable, else why not."""
    missing = [m for m in MODULES if importlib.util.find_spec(m) is None]
    if missing:
        return f"controller not available ({', '.join(missing)} not installed yet)"
    return None


def set_names(result: GaitResult) -> list[str]:
    """The constraint sets of the gait, in gait order, mirrored ones included (the Control tab's choices)."""
    out: list[str] = []
    for s in result.segments:
        if s.label not in out:
            out.append(s.label)
    return out


def _design(result: GaitResult, set_name: str | None, Q: float, R: float, progress: Progress | None,
            at: float) -> tuple[SegmentResult, TransverseController]:
    """(the chosen set's first gait segment, its transverse controller with weights Q, R x default),
    reporting ``progress`` at fraction ``at`` first (raises SetChoiceError for an unknown set)."""
    from semiquad.control.controller import design_controller
    from semiquad.control.riccati import transverse_weights

    segs = [s for s in result.segments if set_name is None or s.label == set_name]
    if not segs:
        raise SetChoiceError(f"set_name: expected one of {set_names(result)}, found {set_name!r}")
    seg = segs[0]
    Qm, Rm = transverse_weights(seg.robot.n)
    report(progress, at, f"designing the controller of {seg.label}")
    ctrl = design_controller(seg.robot, seg.constraints, float(seg.swing.theta0), Q=Q * Qm, R=R * Rm, steps=200,
                             samples=400)
    return seg, ctrl


def run_controller(robot: Robot, result: GaitResult, *, Q: float, R: float, perturbation: float,
                   progress: Progress | None = None, cancel: threading.Event | None = None,
                   set_name: str | None = None) -> ControllerResult:
    """Gain, Floquet multipliers and a closed-loop run (raises SemiQuadError; a cancel raises its subclass Cancelled).

    Args:
        Q, R: scale factors of the default weights :func:`semiquad.control.riccati.transverse_weights`.
        perturbation: initial offset of every actuated joint [rad].
        progress: ``progress(fraction, message)``; cancel: looked at between the steps (raises
            :class:`semiquad.progress.Cancelled`).
        set_name: which constraint set's orbit (one of :func:`set_names`; default the first segment's).
    """
    from semiquad.control.closed_loop import simulate, start_state

    seg, ctrl = _design(result, set_name, Q, R, progress, 0.05)
    cs = seg.constraints
    robot = seg.robot  # mirrored sets run on the mirrored model
    check_cancel(cancel, "the controller")
    report(progress, 0.3, "closed-loop run")
    offset = np.r_[0.0, np.full(robot.n - 1, float(perturbation))]
    q0, dq0 = start_state(ctrl.orbit, q_offset=offset)
    run = simulate(ctrl.orbit, ctrl, q0, dq0, periods=PERIODS, samples_per_period=60, rtol=1e-6, atol=1e-8,
                   progress=lambda f, msg: report(progress, 0.3 + 0.7 * f, msg), cancel=cancel)
    x = run.x_perp
    return ControllerResult(cs.name or seg.segment.set, np.asarray(ctrl.riccati.multipliers), run.t,
                            np.linalg.norm(x, axis=1), run.I, np.linalg.norm(run.y, axis=1), run.q, robot,
                            run.summary)


def run_region(result: GaitResult, *, Q: float, R: float, set_name: str | None = None, bisections: int = 3,
               progress: Progress | None = None, cancel: threading.Event | None = None) -> str:
    """The Control tab's region of attraction: per coordinate and sign, the largest offset from the chosen
    set's rest point that converges (:func:`semiquad.control.region.joint_offset_limits`), for the
    transverse controller (weights Q, R x default, as :func:`run_controller`) and for PD; a markdown
    table. Minutes of work: progress per bisection, ``cancel`` looked at between them (raises
    :class:`semiquad.progress.Cancelled`)."""
    from semiquad.control.controller import Controller
    from semiquad.control.pd import ConstraintPD
    from semiquad.control.region import joint_offset_limits
    from semiquad.control.report import limits_markdown

    seg, ctrl = _design(result, set_name, Q, R, progress, 0.02)
    tables = []
    controllers: tuple[Controller, ...] = (ctrl, ConstraintPD(seg.robot, seg.constraints))
    for k, c in enumerate(controllers):
        check_cancel(cancel, "the region of attraction")
        what = "transverse" if k == 0 else "PD"

        def part(f: float, msg: str, k: int = k, what: str = what) -> None:
            report(progress, 0.05 + 0.475 * (k + f), f"{what}: {msg}")

        tables.append(joint_offset_limits(ctrl.orbit, c, bisections=bisections, cancel=cancel, progress=part))
    return limits_markdown([f"{seg.label} transverse", f"{seg.label} PD"], tables)
