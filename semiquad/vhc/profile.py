"""Everything along a reduced motion: joint trajectories, torques (eq. 13), stance force, feet.

A :class:`MotionProfile` samples one constraint set's motion (a :class:`~semiquad.vhc.reduced.HalfSwing`)
on the full robot: q, dq, ddq from eq. (11), the nominal torques tau_2..tau_n of eq. (13) (the
actuated rows of eq. 4), the stance foot reaction (Fx, Fy) and friction ratio, the swing foot's path
and velocity, and the total COM. Units: s, rad, rad/s, rad/s^2, N m, N, m, m/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.reduced.coefficients import curve_terms
from semiquad.vhc.reduced.swing import HalfSwing


@dataclass(frozen=True)
class MotionProfile:
    """Samples of one constraint set's motion; arrays have k rows (time samples)."""

    name: str
    t: NDArray[np.float64] = field(repr=False)  # (k,) [s]
    theta: NDArray[np.float64] = field(repr=False)  # (k,)
    dtheta: NDArray[np.float64] = field(repr=False)
    ddtheta: NDArray[np.float64] = field(repr=False)
    q: NDArray[np.float64] = field(repr=False)  # (k, n)
    dq: NDArray[np.float64] = field(repr=False)
    ddq: NDArray[np.float64] = field(repr=False)
    tau: NDArray[np.float64] = field(repr=False)  # (k, n-1) [N m]
    unactuated_residual: NDArray[np.float64] = field(repr=False)  # (k,) row 1 of eq. (4), ~0
    F: NDArray[np.float64] = field(repr=False)  # (k, 2) [N]
    friction_ratio: NDArray[np.float64] = field(repr=False)  # (k,)
    swing_foot: NDArray[np.float64] = field(repr=False)  # (k, 2) [m], relative to the stance foot
    swing_foot_velocity: NDArray[np.float64] = field(repr=False)  # (k, 2) [m/s]
    com: NDArray[np.float64] = field(repr=False)  # (k, 2) [m]

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def profile(robot: Robot, cs: ConstraintSet, swing: HalfSwing, *, name: str | None = None) -> MotionProfile:
    """Sample a half swing on the full model (see module docstring).

    Everything but q, dq, ddq comes from the :class:`~semiquad.model.robot.CurveTerms` at the samples
    (the swing's own when it has them, from ``robot``, else one batched call): with dq = Phi' dtheta and
    ddq = Phi' ddtheta + Phi'' dtheta^2, eq. (13) is alpha ddtheta + beta dtheta^2 + gamma, the stance
    force (eq. 8) J_m Phi' ddtheta + (J_m Phi'' + dJ_m/dt Phi') dtheta^2 + m g e_y and the swing foot's
    velocity J_f Phi' dtheta.
    """
    q, dq, ddq = cs.state(swing.theta, swing.dtheta, swing.ddtheta)
    kt = swing.terms if swing.terms is not None else curve_terms(robot, cs, swing.theta)
    dth, dd = swing.dtheta[:, None], swing.ddtheta[:, None]
    dth2 = dth * dth
    gen = kt.alpha * dd + kt.beta * dth2 + kt.gamma  # eq. (13) for every row
    F = kt.momentum_rate * dd + kt.momentum_curvature * dth2
    F[:, 1] += robot.params.m.sum() * robot.params.g
    return MotionProfile(
        name=name if name is not None else cs.name,
        t=swing.t,
        theta=swing.theta,
        dtheta=swing.dtheta,
        ddtheta=swing.ddtheta,
        q=q,
        dq=dq,
        ddq=ddq,
        tau=gen[:, 1:],
        unactuated_residual=gen[:, 0],
        F=F,
        friction_ratio=robot.friction_ratio(F),
        swing_foot=kt.foot,
        swing_foot_velocity=kt.foot_rate * dth,
        com=kt.com,
    )
