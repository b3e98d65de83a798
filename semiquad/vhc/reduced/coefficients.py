"""alpha, beta, gamma of the reduced dynamics, eqs. (12)-(13) (thesis sections 1.2, 4.2).

With q = Phi(theta) substituted into eq. (4), the unactuated first row gives eq. (12)

    alpha(theta) ddtheta + beta(theta) dtheta^2 + gamma(theta) = 0,
    alpha = e1' M(Phi) Phi',  beta = e1' (M(Phi) Phi'' + C(Phi, Phi') Phi'),  gamma = e1' G(Phi),

and the actuated rows give the nominal torques of eq. (13). Units: theta [rad], dtheta [rad/s].
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import ConstraintError
from semiquad.model.robot import CurveTerms, Robot
from semiquad.vhc.constraints import ConstraintSet


class ReducedDynamicsError(ConstraintError):
    """The reduced dynamics cannot be solved as asked (singular alpha, no motion, blow-up)."""


class Coefficients(NamedTuple):
    """alpha, beta, gamma of eqs. (12)-(13) for every row: shape (..., n); row 0 is eq. (12)."""

    alpha: NDArray[np.float64]
    beta: NDArray[np.float64]
    gamma: NDArray[np.float64]

    @property
    def unactuated(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """alpha, beta, gamma of eq. (12) (row 0, the unactuated joint), each of shape theta.shape."""
        return self.alpha[..., 0], self.beta[..., 0], self.gamma[..., 0]


def coefficients(robot: Robot, cs: ConstraintSet, theta: npt.ArrayLike) -> Coefficients:
    """alpha_i, beta_i, gamma_i of eqs. (12)-(13), vectorized over theta, each shape (..., n)."""
    if cs.n != robot.n:
        raise ReducedDynamicsError(
            f"constraint set {cs.name!r} has {cs.n} coordinates, the robot {robot.n}"
        )
    theta = np.asarray(theta, dtype=float)
    alpha, beta, gamma = robot.reduced_terms(cs.q(theta), cs.dq_dtheta(theta), cs.d2q_dtheta2(theta))
    return Coefficients(alpha, beta, gamma)


def curve_terms(robot: Robot, cs: ConstraintSet, theta: npt.ArrayLike) -> CurveTerms:
    """Eqs. (12)-(13) for every row and the kinematics a motion profile needs, at q = Phi(theta)
    (:meth:`semiquad.model.robot.Robot.curve_terms`; each field (..., n) or (..., 2))."""
    if cs.n != robot.n:
        raise ReducedDynamicsError(
            f"constraint set {cs.name!r} has {cs.n} coordinates, the robot {robot.n}"
        )
    theta = np.asarray(theta, dtype=float)
    return robot.curve_terms(cs.q(theta), cs.dq_dtheta(theta), cs.d2q_dtheta2(theta))


def acceleration(robot: Robot, cs: ConstraintSet, theta: npt.ArrayLike, dtheta: npt.ArrayLike) -> NDArray[np.float64]:
    """ddtheta from eq. (12): -(beta dtheta^2 + gamma) / alpha."""
    a, b, g = coefficients(robot, cs, theta).unactuated
    return -(b * np.asarray(dtheta) ** 2 + g) / a
