"""A gait's steps on another robot under perfect tracking: how robust its constraints themselves are.

A controller that holds a constraint set exactly (y = 0 in the coordinates of eq. (40)) leaves the
plant nothing but the reduced dynamics of eq. (12) on that set, with the *plant's* alpha, beta and
gamma. So a gait designed on one robot and run on a mismatched one with perfect tracking switches
and lands wherever that plant's eq. (12) takes it. :func:`ideal_tracking` runs each designed step
that way:

- a step starts from its designed start (rest, where the double support puts it);
- a segment ends at its designed switching surface, theta = the designed segment's end, passed with
  whatever speed the plant has there; the step's last segment ends at the swing foot's touchdown;
- arriving at a segment moving against its designed direction, the motion first turns (eq. 12 on
  the new set) and the segment runs on from rest there.

A motion that turns before its switching surface (a *shortfall* of theta) still switches there, from
rest, where the next set's pose agrees with this one's within ``jump_tol`` (a gait whose sets coincide
over a stretch of theta switches anywhere in it); else the step fails. It also fails where the step's
last segment turns with the swing foot above the ground (a *gap*), meets alpha = 0, or breaks a check of
:func:`~semiquad.vhc.feasibility.check_profile` (stance-foot contact and friction, torque and joint
limits, clearance) on the plant.

A real controller can leave the constraint (y != 0) to add or take energy, so a failure here is the
correction the design leaves to the controller, not a proof that no controller walks that robot.
Units: theta [rad], gaps [m].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semiquad.model.robot import Robot
from semiquad.model.symmetry import hind_step_robot
from semiquad.status import NOWHERE, Status, Where
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.feasibility import FeasibilityReport, check_profile
from semiquad.vhc.gait import GaitResult, SegmentResult
from semiquad.vhc.profile import MotionProfile, profile
from semiquad.vhc.reduced import ReducedDynamicsError, half_swing
from semiquad.vhc.reduced.coefficients import acceleration

JUMP_TOL = 5e-3  # [rad] the largest pose jump of a switch at a turn (check_switch's tolerance)
LANDING_TOL = 1e-3  # [m] a turn with the swing foot this close above the ground counts as landing
# [m] the largest ideal landing gap the shipped MuJoCo walk absorbed (+-0.5 %, observer 50: robots with
# <= 3.1 mm walked, >= 4.3 mm fell; docs/mujoco.md, "The gait under perfect tracking")
GAP_ABSORBED = 3e-3


@dataclass(frozen=True)
class IdealSegment:
    """One segment on the plant: where it started and ended, and why.

    ``end``: 'switch' (reached the designed surface), 'touchdown', 'turning' (turned first), 'away'
    (from rest the plant accelerates away from the designed end), 'range' (no turn within the
    search) or 'singular' (the closed form stopped: alpha vanishes, or the motion is not resolved;
    ``detail`` says which). ``shortfall`` [rad] >= 0: how far before the designed end the motion
    turned (0 when it got there); ``gap`` [m]: the swing foot's height where a step's last segment
    ended (0 at a touchdown, nan for other segments)."""

    label: str
    theta0: float
    dtheta0: float
    theta_end: float
    dtheta_end: float
    designed_end: float
    end: str
    shortfall: float
    gap: float
    report: FeasibilityReport = field(repr=False)
    profile: MotionProfile | None = field(default=None, repr=False)
    detail: str = ""  # for 'singular': the closed form's diagnosis (alpha vanishes, or an unresolved motion)


@dataclass(frozen=True)
class IdealStep:
    """A step (the segments on one stance) on the plant. ``kind`` says how it ended: 'ok', 'switch'
    (turned before a switching surface), 'landing' (turned with the swing foot up), 'limits' (a check
    of the profile failed) or 'dynamics' (alpha vanished, no turn within the search, or from rest the
    plant moves away from the designed end); ``reason`` says where and by how much ('' when ok)."""

    segments: tuple[IdealSegment, ...]
    kind: str
    reason: str

    @property
    def ok(self) -> bool:
        return self.kind == "ok"


@dataclass(frozen=True)
class IdealTracking:
    """Every designed step on the plant; ``ok`` when all are, ``reason``: the first failure."""

    steps: tuple[IdealStep, ...]

    @property
    def ok(self) -> bool:
        return all(s.ok for s in self.steps)

    @property
    def reason(self) -> str:
        return next((s.reason for s in self.steps if not s.ok), "")

    @property
    def kind(self) -> str:
        """The first failed step's kind (:class:`IdealStep`), 'ok' when every step is."""
        return next((s.kind for s in self.steps if not s.ok), "ok")

    @property
    def status(self) -> Status:
        """'ok' when every designed step switched and landed on the plant, else 'failed'
        (:mod:`semiquad.status`); ``kind`` says how."""
        return "ok" if self.ok else "failed"

    @property
    def where(self) -> Where:
        """The first failed step (0-based) and the label of its last segment."""
        for i, s in enumerate(self.steps):
            if not s.ok:
                return Where(step=i, segment=s.segments[-1].label if s.segments else None)
        return NOWHERE

    @property
    def landing_gaps(self) -> list[float]:
        """The swing foot's height where each step that got to its last segment ended [m], in order."""
        return [g for g in (s.segments[-1].gap for s in self.steps) if np.isfinite(g)]

    @property
    def worst_shortfall(self) -> float:
        """The largest shortfall of theta over all segments [rad]."""
        return max(g.shortfall for s in self.steps for g in s.segments)


def ideal_tracking(plant: Robot, nominal: GaitResult, *, jump_tol: float = JUMP_TOL,
                   landing_tol: float = LANDING_TOL, search: float = 0.6, samples: int = 201) -> IdealTracking:
    """Run the designed gait ``nominal`` (:func:`~semiquad.vhc.gait.compute_gait` on the design's
    robot) on ``plant`` with its constraints held exactly (module docstring).

    ``jump_tol`` [rad]: the largest max |q_next - q| of a switch where the motion turned early;
    ``landing_tol`` [m]: how high above the ground a landing's turn may leave the swing foot."""
    hind, _ = hind_step_robot(plant)
    steps = []
    for group in nominal.step_segments:
        model = hind if group[0].segment.mirrored else plant
        theta, dtheta = float(group[0].swing.theta0), float(group[0].swing.dtheta0)
        segs: list[IdealSegment] = []
        kind, reason = "ok", ""
        for j, nom in enumerate(group):
            last = j + 1 == len(group)
            following = None if last else group[j + 1].constraints
            seg = _segment(model, nom, theta, dtheta, following=following, jump_tol=jump_tol,
                           landing_tol=landing_tol, search=search, samples=samples, mu=nominal.gait.mu)
            segs.append(seg)
            if not seg.report.ok or seg.end in ("range", "singular", "turning", "away"):
                kind, reason = _reason(seg, last)
                break
            theta, dtheta = seg.theta_end, seg.dtheta_end
        steps.append(IdealStep(tuple(segs), kind, reason))
    return IdealTracking(tuple(steps))


def _segment(model: Robot, nom: SegmentResult, theta: float, dtheta: float, *, following: ConstraintSet | None,
             jump_tol: float, landing_tol: float, search: float, samples: int, mu: float) -> IdealSegment:
    last = following is None
    cs: ConstraintSet = nom.constraints
    label, goal = nom.label, float(nom.swing.theta_end)
    direction = 1.0 if goal > nom.swing.theta0 else -1.0
    empty = FeasibilityReport(())

    def stopped(end: str, th: float, detail: str = "") -> IdealSegment:
        return IdealSegment(label, theta, dtheta, th, 0.0, goal, end, max(0.0, (goal - th) * direction),
                            np.nan, empty, detail=detail)

    th, dth = theta, dtheta
    try:
        if dth * direction < 0:  # arriving against the set's direction: the motion turns first
            back = half_swing(model, cs, th, dth, search=search, samples=samples)
            if back.end != "turning":
                return stopped(back.end, back.theta_end)
            th, dth = back.theta_end, 0.0
        if dth == 0 and float(acceleration(model, cs, th, 0.0)) * direction <= 0:
            return stopped("away", th)  # from rest the plant moves away from the designed end
        sw = half_swing(model, cs, th, dth, search=search, samples=samples,
                        theta_switch=None if last else goal, stop_at_touchdown=last)
    except ReducedDynamicsError as e:
        return stopped("singular", th, str(e))
    prof = profile(model, cs, sw, name=label)
    rep = check_profile(prof, model.params.limits, mu=mu, where=f"{label} on the plant")
    end = sw.end
    shortfall = 0.0 if end in ("switch", "touchdown") else max(0.0, (goal - sw.theta_end) * direction)
    dth_end = float(sw.dtheta[-1]) if end in ("switch", "touchdown") else 0.0
    if following is not None and end == "turning":
        jump = float(np.max(np.abs(following.q(sw.theta_end) - cs.q(sw.theta_end))))
        if jump <= jump_tol:
            end = "switch"  # the next set agrees here: it starts from rest where this one turned
    gap = float(prof.swing_foot[-1, 1]) if last else np.nan
    if last and end == "touchdown":
        gap = 0.0
    if last and end == "turning" and gap <= landing_tol:
        end = "touchdown"
    return IdealSegment(label, theta, dtheta, float(sw.theta_end), dth_end, goal, end, shortfall, gap, rep, prof)


def _reason(seg: IdealSegment, last: bool) -> tuple[str, str]:
    if not seg.report.ok:
        return "limits", f"{seg.label}: {seg.report.failures[0].message}"
    if seg.end == "singular":
        return "dynamics", f"{seg.label}: from theta = {seg.theta0:.4f} rad: {seg.detail}"
    if seg.end == "away":
        return "dynamics", (f"{seg.label}: from rest at theta = {seg.theta_end:.4f} rad the plant moves away from "
                            f"its designed end {seg.designed_end:.4f} rad")
    if seg.end == "range":
        return "dynamics", f"{seg.label}: no turn or switch within the search from theta = {seg.theta0:.4f} rad"
    if last:
        return "landing", (f"{seg.label}: turns at theta = {seg.theta_end:.4f} rad with the swing foot "
                           f"{1e3 * seg.gap:.2f} mm above the ground (a missed landing)")
    return "switch", (f"{seg.label}: turns at theta = {seg.theta_end:.4f} rad, {1e3 * seg.shortfall:.2f} mrad "
                      f"before its switching surface {seg.designed_end:.4f} rad")
