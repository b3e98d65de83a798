"""The gait cycle a walk runs: its steps and stances, each segment's orbit, and the step start poses.

One step of the gait (:mod:`semiquad.vhc.gait`) is a run of single-support segments on one stance
foot; the front step stands on the hind foot, the mirrored hind step on the front foot. Each
segment k is the first half of its constraint set's rocking orbit (:func:`semiquad.vhc.orbit.
periodic_orbit`) from the segment's rest point, with its transverse linearization (eqs. 59-62).
:class:`GaitCycle` holds what every controller design and the simulation share;
:func:`holdable_start` is the pose a double support ends on.

Units: lengths [m], angles [rad], forces [N].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from semiquad.control.transverse import TransverseLinearization, transverse_linearization
from semiquad.errors import WalkError
from semiquad.model.floating import FloatingModel
from semiquad.model.robot import Robot
from semiquad.vhc.gait import GaitResult
from semiquad.vhc.orbit import Orbit, periodic_orbit
from semiquad.walk.double_support.closed_chain import com_x, floating_from_points
from semiquad.walk.stance import Stance, on_branch, pose_from_stance, stance_coordinates


@dataclass(frozen=True, eq=False)
class GaitCycle:
    """The walk's gait cycle on the 7-DOF model.

    Attributes:
        gait: the computed gait (its segments alternate stance per step).
        model, robot: the 7-DOF model and the pinned model of the same parameters.
        orbits, linearizations: per segment, its rocking orbit from the segment's rest point and the
            transverse linearization along it.
        steps: per gait step, its segment indices; stances: per step, the stance foot.
        goals: per step, the joint points (n+1, 2) of its start pose, stance foot at the origin [m].
        mu: friction coefficient; f_min: least normal force a held start pose keeps on each foot [N].
    """

    gait: GaitResult
    model: FloatingModel
    robot: Robot
    orbits: tuple[Orbit, ...] = field(repr=False)
    linearizations: tuple[TransverseLinearization, ...] = field(repr=False)
    steps: tuple[tuple[int, ...], ...]
    stances: tuple[Stance, ...]
    goals: tuple[NDArray[np.float64], ...] = field(repr=False)
    mu: float = 0.6
    f_min: float = 0.6

    def step_of(self, k: int) -> int:
        """The gait step that segment k belongs to."""
        return next(i for i, ks in enumerate(self.steps) if k in ks)

    def start_pose(self, step: int, feet: NDArray[np.float64]) -> NDArray[np.float64]:
        """The start pose of gait step ``step`` placed on the held feet [P_0, P_n] (4,): X (ndof,)."""
        P = self.goals[step] + (feet[:2] if self.stances[step] == "hind" else feet[2:])
        return floating_from_points(self.robot, P)


def gait_cycle(robot: Robot, gait: GaitResult, *, f_min: float = 0.6) -> GaitCycle:
    """The cycle of a computed gait: orbits and linearizations per segment, steps, stances, goals.

    Any robot of SemiQuad's kind: on a robot that is not front-back symmetric the hind step's segments
    run on the chain renumbered from the front foot (``SegmentResult.model`` 'reversed',
    :func:`semiquad.model.symmetry.hind_step_robot`), so each segment's orbit and controller are
    designed on the model that step stands on, not mirrored from the front step's; the walk's stance
    coordinates for the front foot are that renumbered chain's (:mod:`semiquad.walk.stance`).
    """
    orbits = tuple(periodic_orbit(s.robot, s.constraints, float(s.swing.theta[0])) for s in gait.segments)
    lins = tuple(transverse_linearization(o) for o in orbits)
    steps, stances, goals = [], [], []
    i, segs = 0, gait.segments
    while i < len(segs):
        j = i
        while j + 1 < len(segs) and segs[j + 1].segment.mirrored == segs[i].segment.mirrored:
            j += 1
        stance: Stance = "front" if segs[i].segment.mirrored else "hind"
        P = gait.segment_points(i, segs[i].profile.q[0], 0.0)
        steps.append(tuple(range(i, j + 1)))
        stances.append(stance)
        goals.append(P - P[0 if stance == "hind" else -1])
        i = j + 1
    return GaitCycle(
        gait=gait, model=FloatingModel(robot.params), robot=robot, orbits=orbits, linearizations=lins,
        steps=tuple(steps), stances=tuple(stances), goals=tuple(goals), mu=float(gait.gait.mu),
        f_min=float(f_min),
    )


def holdable_start(
    cycle: GaitCycle, step: int, feet: NDArray[np.float64], *, weight: float = 1e3, hold: bool = True
) -> NDArray[np.float64]:
    """The double support's goal: gait step ``step``'s start pose on the held feet (4,), moved so that it
    can be held at rest with both normal forces >= ``cycle.f_min`` [N].

    The shipped gait's step starts hold the centre of mass a few mm outside the feet (the front foot
    or the hind foot would have to pull), so the goal is changed in the next step's transverse
    coordinates (theta, y) (eq. 39), minimizing weight * dtheta^2 + |dy|^2 subject to the other foot on
    its place and the centre of mass at the nearest holdable x (weighted minimum-norm Gauss-Newton).
    With ``hold=False`` the centre of mass is left free: the step's start pose nearest to the gait's
    with both feet where they are (the ideal reconfiguration of the hybrid gait's step-to-step jump,
    :mod:`semiquad.walk.hybrid_controller`); it is the gait's own start pose when the feet are the gait's.

    Raises:
        WalkError: Gauss-Newton does not reach a pose within 1e-10.
    """
    stance = cycle.stances[step]
    k0 = cycle.steps[step][0]
    cs = cycle.gait.segments[k0].constraints
    m, robot = cycle.model, cycle.robot
    n = robot.n
    Xn = cycle.start_pose(step, feet)
    q0 = on_branch(stance_coordinates(Xn, np.zeros(m.ndof), stance)[0], cycle.orbits[k0].theta0)
    foot = feet[:2] if stance == "hind" else feet[2:]
    other = feet[2:] if stance == "hind" else feet[:2]
    io = n if stance == "hind" else 0
    Wt = float(robot.params.m.sum() * robot.params.g)
    xh, xf = feet[0], feet[2]
    lo, hi = xh + cycle.f_min * (xf - xh) / Wt, xf - cycle.f_min * (xf - xh) / Wt

    def pose(p: NDArray[np.float64]) -> NDArray[np.float64]:
        qs = cs.q(p[0]).copy()
        qs[1:] += p[1:]
        return pose_from_stance(robot, qs, stance, foot)

    p = np.concatenate([[q0[0]], q0[1:] - cs.q(q0[0])[1:]])
    target = float(np.clip(com_x(m, robot, pose(p)), lo, hi))

    def r(p: NDArray[np.float64]) -> NDArray[np.float64]:
        X = pose(p)
        foot_error = m.joint_positions(X)[io] - other
        return np.concatenate([foot_error, [com_x(m, robot, X) - target]]) if hold else foot_error

    Winv = np.diag(np.r_[1.0 / weight, np.ones(n - 1)])
    res = r(p)
    for _ in range(50):
        res = r(p)
        if np.max(np.abs(res)) < 1e-10:
            return pose(p)
        J = np.stack([(r(p + 1e-7 * e) - r(p - 1e-7 * e)) / 2e-7 for e in np.eye(n)], axis=1)
        p = p - Winv @ J.T @ np.linalg.solve(J @ Winv @ J.T, res)
    raise WalkError(
        f"no holdable start pose near step {step}'s: residual {np.max(np.abs(res)):.3g}, expected < 1e-10"
    )
