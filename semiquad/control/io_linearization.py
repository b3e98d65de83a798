"""Input-output linearization of the virtual constraints with a PD on y: the hybrid-zero-dynamics controller.

Westervelt, Grizzle and Koditschek ("Hybrid zero dynamics of planar biped walkers", IEEE TAC 2003)
take the constraints as outputs, y = h(q) = q_{2..n} - phi(theta) (eq. 39), and cancel the dynamics
of y by the feedback transform of eq. (48): with ddy = N u + R,

    u = N^-1 (v - R),   v = -Kp y - Kd dy,   Kp = kp / eps^2,  Kd = kd / eps,

so that on the model ddy = -Kp y - Kd dy holds exactly, for every output apart from the others.
The gains are scaled by eps (< 1 makes the outputs converge faster: their paper's design has
eps -> 0 so that the zero dynamics, the motion on y = 0, dominate). Nothing acts on the phase: the
motion on y = 0 is the reduced dynamics of eq. (12), a conservative system whose general integral
I (eq. 20) stays what the disturbance made it. On a walking gait the impacts can make the zero
dynamics' orbit attractive (the restricted Poincare map of the paper); on one rocking orbit with no
impact, I is neutral: the closed loop has a Floquet multiplier 1 beyond the orbit's own tangent.

:class:`semiquad.control.pd.ConstraintPD` is the same law with scalar gains (kp = 25 1/s^2, kd = 10 1/s,
eps = 1); this class adds per-output gains and the eps scaling, and reports x_perp like the
transverse controller (:meth:`IOLinearization.evaluate`), so a closed-loop run shows y, dy and I.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.control.transverse import FeedbackTransform, coordinates, errors, feedback_transform
from semiquad.errors import ControlError
from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.orbit import Orbit


def _gain(value: npt.ArrayLike, m: int, what: str) -> NDArray[np.float64]:
    g = np.asarray(value, dtype=float)
    if g.ndim == 0:
        g = np.full(m, float(g))
    if g.shape != (m,):
        raise ControlError(f"{what}: expected a scalar or shape ({m},), found shape {g.shape}")
    if not np.all(np.isfinite(g)) or np.any(g <= 0):
        raise ControlError(f"{what}: expected positive finite gains, found {g.tolist()}")
    return g


@dataclass(frozen=True, eq=False)
class IOLinearization:
    """u = N^-1 (-Kp y - Kd dy - R) (eqs. 39-40, 48): ddy = -Kp y - Kd dy exactly on the model.

    Attributes:
        orbit: the nominal orbit (its robot is the controller's model, its constraint set the outputs;
            the orbit itself only serves the reported I).
        kp [1/s^2], kd [1/s]: scalar or per output (n-1,), positive; eps: the HZD scaling (> 0),
            Kp = kp / eps^2, Kd = kd / eps. The defaults (kp = 1, kd = 2, eps = 0.1) put both poles of
            every output at -10 1/s (critically damped).
    """

    orbit: Orbit
    kp: npt.ArrayLike = 1.0
    kd: npt.ArrayLike = 2.0
    eps: float = 0.1
    Kp: NDArray[np.float64] = field(init=False, repr=False)
    Kd: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self):
        m = self.orbit.robot.n - 1
        if not (np.isfinite(self.eps) and self.eps > 0):
            raise ControlError(f"eps: expected a positive number, found {self.eps!r}")
        object.__setattr__(self, "Kp", _gain(self.kp, m, "kp") / self.eps**2)
        object.__setattr__(self, "Kd", _gain(self.kd, m, "kd") / self.eps)

    @property
    def name(self) -> str:
        return "IO linearization (HZD)"

    @property
    def robot(self) -> Robot:
        return self.orbit.robot

    @property
    def cs(self) -> ConstraintSet:
        return self.orbit.cs

    def output_acceleration(self, y: npt.ArrayLike, dy: npt.ArrayLike) -> NDArray[np.float64]:
        """v = ddy = -Kp y - Kd dy (..., n-1) [rad/s^2]."""
        return -self.Kp * np.asarray(y, dtype=float) - self.Kd * np.asarray(dy, dtype=float)

    def _transform(self, q, dq) -> tuple[NDArray[np.float64], NDArray[np.float64], FeedbackTransform]:
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        y, dy = errors(self.cs, q, dq)
        v = self.output_acceleration(y, dy)
        ft = feedback_transform(self.robot, self.cs, q, dq)
        return ft.torque(v), v, ft

    def torque(self, t, q, dq) -> NDArray[np.float64]:
        """u (..., n-1) [N m] at states (q, dq) (..., n); t unused."""
        return self._transform(q, dq)[0]

    def closed_loop(self, t, q, dq) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(u, ddq) from one evaluation of the model."""
        u, _, ft = self._transform(q, dq)
        return u, ft.acceleration(u)

    def evaluate(self, t, q, dq):
        """(u, v, x_perp = [I, y, dy] (eq. 58), tau = NaN: the law has no phase)."""
        u, v, _ = self._transform(q, dq)
        x = coordinates(self.orbit, q, dq)
        tau = np.full(np.shape(x)[:-1], np.nan)
        return u, v, x, tau

    def output_multipliers(self) -> NDArray[np.complex128]:
        """The Floquet multipliers of y over one period, exp(s T) for the roots s of s^2 + Kd s + Kp per
        output (2 (n-1),), largest modulus first; I adds a multiplier 1 (module docstring)."""
        s = np.concatenate([np.roots([1.0, kd, kp]) for kp, kd in zip(self.Kp, self.Kd, strict=True)])
        mu = np.exp(s.astype(np.complex128) * self.orbit.period)
        return mu[np.argsort(-np.abs(mu))]


__all__ = ["IOLinearization"]
