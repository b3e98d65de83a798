"""The phase speed from noisy measured velocities, unbiased where the controller squares it.

The transverse controller's first coordinate is I = dtheta^2 - Y*(theta) (eq. 58), and its
feedback transform has dtheta^2 too (eq. 47). With white noise of std s on each measured dX entry,
the stance chain's dtheta = a . dX (eq. 29; a = :data:`THETA_ROWS`, |a|^2 = 3 for either stance)
has variance s^2 |a|^2, so E[dtheta_meas^2] = dtheta^2 + s^2 |a|^2. The controller then sees I
too high by that much and takes that energy out of each single support. That is enough to miss
the ground: in MuJoCo with velocity noise 1e-3 rad/s most front-stance steps turned 0.05 mm above
the ground once before they landed (docs/mujoco.md, "Sensor noise").

:func:`unbiased_speed` feeds the controller dtheta' = sign(dtheta) sqrt(max(dtheta^2 - var, 0)),
and moves dq along the constraint's tangent Phi'(theta) so that dy = dq_{2..n} - Phi'_{2..n} dtheta
keeps its measured value. The controller is told the sensors' noise, as an estimator would be.

The square is unbiased only where |dtheta| is well above the noise. Near dtheta = 0, at the turning
points where the steps land, the clamp leaves E[max(e^2 - var, 0)] = 2 phi(1) var = 0.48 var for
Gaussian e (the raw square: var), and the sign of dtheta' is the noise's. A landing aim
(:class:`~semiquad.walk.landing.LandingAim`) shifts q_n by a function of theta: fed the new
dtheta, its dy_n is not the measured one.

Units: angles [rad], speeds [rad/s], variances [rad^2/s^2].
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from semiquad.walk.stance import Stance

THETA_ROWS: dict[str, tuple[int, ...]] = {
    "hind": (0, 0, 1, 1, 1, 0, 0),  # dtheta = d(alpha + qh2 + qh1)
    "front": (0, 0, 1, 0, 0, -1, -1),  # the reversed chain: d(alpha - qh3 - qh4)
}


def theta_speed_variance(stance: Stance, velocity_noise: float) -> float:
    """Variance [rad^2/s^2] of the stance chain's measured dtheta for white noise of std
    ``velocity_noise`` [rad/s, m/s] on each dX entry."""
    return float(velocity_noise) ** 2 * float(sum(a * a for a in THETA_ROWS[stance]))


def unbiased_speed(dq: list[float], variance: float, tangent: npt.ArrayLike) -> list[float]:
    """dq (n,) with dtheta^2 lowered by ``variance`` (module doc); ``tangent`` = Phi'(theta) (n,), its
    first entry 1."""
    if variance <= 0.0:
        return dq
    d = dq[0]
    new = math.copysign(math.sqrt(max(d * d - variance, 0.0)), d)
    return (np.asarray(dq, dtype=float) + (new - d) * np.asarray(tangent, dtype=float)).tolist()
