"""Gaits: sequences of constraint sets with switching surfaces (thesis sections 2.1, 4.2.3, 4.3).

A gait is a list of :class:`Segment`: each runs one named constraint set, on the front-step model or
(``mirrored``) as its mirror image on the hind-step model (:func:`semiquad.model.symmetry.hind_step_robot`),
until a switching surface: its turning point (dtheta = 0, the default), theta = theta_s, or the swing
foot's touchdown. A segment starts where the previous one ended; across a change of stance the
thesis's impact model applies (the motion stops at touchdown; the double support phase, not modelled,
then brings the robot to the mirror image of that configuration) so the next segment starts from
rest at theta' = pi - theta.

The thesis's balanced gait (:func:`thesis_balanced_gait`): C1 lifts the front leg and switches at its
turning point to C2, which extends it to touchdown; the hind step runs mirrored C2 from rest at the
touchdown configuration up to the switch, then mirrored C1 down to rest: the front step mirrored and
run backwards in time, again a solution of eq. (12).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import ConstraintError
from semiquad.model.robot import Robot
from semiquad.model.symmetry import hind_step_robot, reversed_coordinates
from semiquad.vhc.constraints import ConstraintSet, linear_constraints, mirror
from semiquad.vhc.feasibility import (
    Check,
    FeasibilityReport,
    check_landing_height,
    check_profile,
    check_switch,
    check_touchdown,
)
from semiquad.vhc.profile import MotionProfile, profile
from semiquad.vhc.reduced import HalfSwing, ReducedDynamicsError, half_swing
from semiquad.vhc.segment_reuse import SegmentCache, mirrored_profile, mirrored_swing, mirrors_back, segment_key

Until = Literal["turning", "theta", "touchdown"]
StepKind = Literal["balanced", "leap"]
STEP_KINDS = ("balanced", "leap")


#: A gait definition is inconsistent (unknown set, missing start, bad switching surface). (the
#: ConstraintError stage's class itself)
GaitError = ConstraintError


@dataclass(frozen=True)
class Segment:
    """One constraint set's part of a gait.

    Attributes:
        set: name of the constraint set (a key of :attr:`Gait.sets`).
        mirrored: run the mirror image on the hind-step model (stance on the front foot).
        until: 'turning' (dtheta = 0), 'theta' (theta = ``theta_switch``) or 'touchdown'.
        theta_switch: the switching surface for ``until == 'theta'`` [rad], in this segment's theta.
        start_theta, start_dtheta: an explicit start; ``None`` continues from the previous segment.
    """

    set: str
    mirrored: bool = False
    until: Until = "turning"
    theta_switch: float | None = None
    start_theta: float | None = None
    start_dtheta: float = 0.0


@dataclass(frozen=True)
class Gait:
    """Named constraint sets (as designed for the front step) and the segments that run them.

    ``step`` is the step kind, which decides the touchdown check of the feasibility report (the one
    verdict of the optimiser, the sweep and the studio's Checks): 'balanced' (default, the thesis's
    stop model: the swing foot lands at rest, |v| <= 0.05 m/s) or 'leap' (it lands with speed on
    purpose, the impact map of the walk takes it)."""

    sets: Mapping[str, ConstraintSet]
    segments: tuple[Segment, ...]
    mu: float = 0.6
    name: str = ""
    notes: str = ""
    step: StepKind = "balanced"

    def __post_init__(self):
        if not self.segments:
            raise GaitError("a gait needs at least one segment")
        for i, s in enumerate(self.segments):
            if s.set not in self.sets:
                raise GaitError(f"segment {i}: unknown constraint set {s.set!r}; expected one of {sorted(self.sets)}")
            if s.until not in ("turning", "theta", "touchdown"):
                raise GaitError(f"segment {i}: until must be 'turning', 'theta' or 'touchdown', found {s.until!r}")
            if s.until == "theta" and (s.theta_switch is None or not math.isfinite(s.theta_switch)):
                raise GaitError(f"segment {i}: until = 'theta' needs a finite theta_switch")
        if self.segments[0].start_theta is None:
            raise GaitError("segment 0 needs a start_theta (nothing precedes it)")
        if self.step not in STEP_KINDS:
            raise GaitError(f"step: expected one of {list(STEP_KINDS)}, found {self.step!r}")
        if not (math.isfinite(self.mu) and self.mu > 0):
            raise GaitError(f"mu: expected a friction coefficient > 0, found {self.mu!r}")

    def constraint_set(self, segment: Segment) -> ConstraintSet:
        cs = self.sets[segment.set]
        return mirror(cs) if segment.mirrored else cs


@dataclass(frozen=True)
class SegmentResult:
    segment: Segment
    constraints: ConstraintSet  # as run (mirrored for the hind step)
    model: Literal["front", "mirror", "reversed"]
    swing: HalfSwing = field(repr=False)
    profile: MotionProfile = field(repr=False)
    t_start: float  # [s] from the start of the gait
    report: FeasibilityReport = field(repr=False)
    robot: Robot = field(repr=False)  # the model this segment ran on

    @property
    def label(self) -> str:
        return self.constraints.name or self.segment.set


@dataclass(frozen=True)
class GaitResult:
    gait: Gait
    segments: tuple[SegmentResult, ...]
    report: FeasibilityReport
    step_lengths: tuple[float, ...]  # forward advance of the swing foot per step [m]
    reconfigurations: tuple[float, ...]  # max |dq| the double support must make between steps [rad]

    @property
    def step_segments(self) -> tuple[tuple[SegmentResult, ...], ...]:
        """The segments grouped by step (each a run of segments on one stance), in order."""
        return step_groups(self.segments)

    @property
    def period(self) -> float:
        """Total duration of the gait (sum of its segments) [s]."""
        last = self.segments[-1]
        return last.t_start + last.swing.duration

    def world_points(self, t: float, x_origin: float = 0.0) -> tuple[NDArray[np.float64], int]:
        """Joint points in the world at time t: (6, 2) from hind foot to front foot, and the segment.

        The front step stands on the hind foot at ``x_origin``; the hind step on the front foot where
        the front step put it. The mirrored coordinates of the hind step describe the physical pose
        with the chain numbered from the front foot, so its points only need reversing.
        """
        t = float(np.clip(t, 0.0, self.period))
        k = next((i for i, s in enumerate(self.segments) if t <= s.t_start + s.swing.duration), len(self.segments) - 1)
        seg = self.segments[k]
        p = seg.profile
        q = np.array([np.interp(t, p.t, p.q[:, j]) for j in range(p.q.shape[1])])  # p.t is absolute
        return self.segment_points(k, q, x_origin), k

    def segment_points(self, k: int, q: npt.ArrayLike, x_origin: float = 0.0) -> NDArray[np.float64]:
        """World joint points (n+1, 2), hind foot to front foot [m], of segment k's pinned pose q (n,)
        [rad], the gait's first stance foot at ``x_origin`` [m] (the steps before k placed in turn)."""
        foot = x_origin
        stance_front = False
        for i in range(k + 1):
            seg = self.segments[i]
            if seg.segment.mirrored != stance_front:
                # change of stance: the new stance foot is where the previous swing foot landed
                if i > 0:
                    foot = foot + self.segments[i - 1].profile.swing_foot[-1, 0]
                stance_front = seg.segment.mirrored
        P = self.segments[k].robot.joint_positions(q)
        return (P[::-1] if stance_front else P) + [foot, 0.0]


def compute_gait(robot: Robot, gait: Gait, *, samples: int = 201, search: float = 0.6,
                 cache: SegmentCache | None = None) -> GaitResult:
    """Run every segment of a gait: timings, profiles, feasibility, step lengths.

    With a ``cache`` (:class:`~semiquad.vhc.segment_reuse.SegmentCache`) segments whose inputs are
    unchanged since an earlier call are reused, and on a front-back symmetric robot a hind-step
    segment that is a front segment mirrored and run backwards is mapped from it instead of solved.

    A segment ending at theta = theta_s whose orbit never reaches theta_s (it turns, lands or leaves
    the searched range first) ends where its orbit does and fails the check "switching surface
    reached" (a diagnosis in the report, never a silent fallback).

    Raises:
        ReducedDynamicsError: a segment cannot be solved (alpha vanishes, no motion); the message
            names the segment.
    """
    hind_robot, case = hind_step_robot(robot)
    results: list[SegmentResult] = []
    checks = FeasibilityReport(())
    t = 0.0
    prev: SegmentResult | None = None
    unshifted: list[MotionProfile] = []
    params = (robot.params.vector(), hind_robot.params.vector()) if cache is not None else None
    for i, seg in enumerate(gait.segments):
        cs = gait.constraint_set(seg) if cache is None or not seg.mirrored else cache.mirror(gait.sets[seg.set])
        model = robot if not seg.mirrored else hind_robot
        where = f"segment {i} ({cs.name or seg.set})"
        if seg.start_theta is not None:
            th0, dth0 = float(seg.start_theta), float(seg.start_dtheta)
        else:
            assert prev is not None
            th_end = prev.swing.theta_end
            if prev.segment.mirrored != seg.mirrored:
                th0, dth0 = math.pi - th_end, 0.0  # impact stops the motion; double support mirrors
            else:
                th0, dth0 = th_end, float(prev.swing.dtheta[-1])
        reused = None
        if cache is not None and params is not None:
            key = segment_key(params[int(seg.mirrored)], cs, cs.name or seg.set, th0, dth0,
                              seg.until, seg.theta_switch if seg.until == "theta" else None, samples, search)
            reused = cache.get(key)
            if reused is not None:
                cache.count("hits")
            elif seg.mirrored and case == "mirror":
                front = next((k for k, r in enumerate(results) if not r.segment.mirrored and r.segment.set == seg.set
                              and mirrors_back(r.swing, th0, dth0, seg.until, search)), None)
                if front is not None:
                    msw = mirrored_swing(results[front].swing)
                    reused = (msw, mirrored_profile(unshifted[front], msw, cs.name or seg.set))
                    cache.count("mirrored")
                    cache.put(key, reused)
        if reused is not None:
            sw, prof = reused
        else:
            try:
                sw = half_swing(
                    model, cs, th0, dth0, search=search, samples=samples,
                    theta_switch=seg.theta_switch if seg.until == "theta" else None,
                    stop_at_touchdown=seg.until == "touchdown",
                )
            except ReducedDynamicsError as e:
                raise ReducedDynamicsError(f"{where}: {e}") from None
            if seg.until == "turning" and sw.end != "turning":
                raise ReducedDynamicsError(
                    f"{where}: no turning point within {search} rad of theta = {th0:.4f} rad (no oscillation)"
                )
            prof = profile(model, cs, sw, name=cs.name or seg.set)
            if cache is not None:
                cache.count("misses")
                cache.put(key, (sw, prof))
        unshifted.append(prof)
        prof = _shift(prof, t)
        rep = check_profile(prof, model.params.limits, mu=gait.mu, where=where)
        if seg.until == "theta" and sw.end != "switch":
            rep = rep + FeasibilityReport((_unreached_switch(seg, sw, th0, search, where, t),))
        if prev is not None and prev.segment.mirrored == seg.mirrored:
            jump = float(np.max(np.abs(prev.profile.q[-1] - prof.q[0])))
            rep = rep + FeasibilityReport((check_switch(jump, where=where, theta=th0, t=t),))
        last_of_step = i + 1 == len(gait.segments) or gait.segments[i + 1].mirrored != seg.mirrored
        if last_of_step:
            rep = rep + FeasibilityReport((
                check_touchdown(prof.swing_foot_velocity[-1], where=where, theta=sw.theta_end,
                                t=t + sw.duration, step=gait.step),
                check_landing_height(prof.swing_foot[-1, 1], where=where, theta=sw.theta_end, t=t + sw.duration),
            ))
        res = SegmentResult(seg, cs, "front" if not seg.mirrored else case, sw, prof, t, rep, model)
        results.append(res)
        checks = checks + rep
        t += sw.duration
        prev = res
    steps, reconf = _steps(results)
    return GaitResult(gait, tuple(results), checks, steps, reconf)


def _unreached_switch(seg: Segment, sw: HalfSwing, th0: float, search: float, where: str, t: float) -> Check:
    """The failed check of a switching surface theta = theta_s that the segment's orbit never reaches
    (it turns, lands or leaves the searched range first); the segment then ends where its orbit does."""
    reached = {"turning": "turns", "touchdown": "lands"}.get(sw.end, f"leaves the searched range ({search} rad)")
    ths = float(seg.theta_switch)  # type: ignore[arg-type]
    return Check(
        "switching surface reached", False, -abs(ths - sw.theta_end), "rad",
        f"theta_s = {ths:.4f} rad is not reached: the orbit from theta = {th0:.4f} rad {reached} at "
        f"theta = {sw.theta_end:.4f} rad (expected theta_s strictly between the two)",
        t + sw.duration, sw.theta_end, where,
    )


def _shift(p: MotionProfile, t0: float) -> MotionProfile:
    return dataclasses.replace(p, t=p.t + t0)


def step_groups(segments) -> tuple[tuple[SegmentResult, ...], ...]:
    """Consecutive segments on the same stance (``segment.mirrored``) grouped into steps, in order."""
    out: list[list[SegmentResult]] = []
    for r in segments:
        if out and out[-1][-1].segment.mirrored == r.segment.mirrored:
            out[-1].append(r)
        else:
            out.append([r])
    return tuple(tuple(g) for g in out)


def _steps(results):
    """Per step (a run of segments on one stance): the swing foot's forward advance; and between
    steps, the reconfiguration the double support must make: max |q_next - q_touchdown| [rad] with
    the touchdown pose renumbered from the new stance foot (angles wrapped to (-pi, pi])."""
    groups = step_groups(results)
    steps = tuple(float(g[-1].profile.swing_foot[-1, 0] - g[0].profile.swing_foot[0, 0]) for g in groups)
    reconf = []
    for g, nxt in zip(groups, groups[1:]):
        q_td = reversed_coordinates(g[-1].profile.q[-1])
        diff = np.angle(np.exp(1j * (nxt[0].profile.q[0] - q_td)))
        reconf.append(float(np.max(np.abs(diff))))
    return steps, tuple(reconf)


# --- the thesis's gait ----------------------------------------------------------------------------

C1_DEFINITION: dict[str, Any] = dict(theta0=2.895, phi0=[0.53, 2.243, 0.57, 0.571], thetap=2.86,
                                     phip=[0.3, 2.7, 0.9, 0.9])
C2_DEFINITION: dict[str, Any] = dict(theta0=2.79, phi0=[0.29, 2.65, 0.09, 0.09], thetap=2.9,
                                     phip=[0.6, 2.1, 0.4, 0.4])


def thesis_sets() -> dict[str, ConstraintSet]:
    """C1 (eq. 37) and C2 (eq. 38)."""
    return {
        "C1": linear_constraints(**C1_DEFINITION, name="C1"),
        "C2": linear_constraints(**C2_DEFINITION, name="C2"),
    }


def thesis_balanced_gait(mu: float = 0.6) -> Gait:
    """The balanced gait of section 4.2.3 (switching at dtheta = 0 throughout)."""
    return Gait(
        sets=thesis_sets(),
        segments=(
            Segment("C1", start_theta=C1_DEFINITION["theta0"]),
            Segment("C2"),
            Segment("C2", mirrored=True),
            Segment("C1", mirrored=True),
        ),
        mu=mu,
        name="thesis balanced gait",
        notes="Thesis section 4.2.3, eqs. (37)-(38); period 4.78 s reported.",
    )
