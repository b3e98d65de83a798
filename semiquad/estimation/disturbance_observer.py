"""An acceleration disturbance observer for the single supports of a walk on a mismatched robot.

The transverse controller linearizes y by feedback (eq. 47): u = N^-1 (v - R) makes y'' = v on the
controller's model. On a plant whose masses, inertias or lengths differ it leaves

    q''_plant = q''_model(u) + d_q,   d_q = M_p^-1 (B u - C_p dq - G_p) - M^-1 (B u - C dq - G)   (eq. 45)

and y'' = v + d_y with d_y = d_q[1:] - Phi'(theta) d_q[0] (eqs. 39-40). Against the LQR's y gains
(31-33 s^-2 on the shipped gait) the gravity part of d_y (0.9-2.2 rad/s^2 at +-0.5 %, 18-44 at
+-10 %, docs/mujoco.md) is a steady y error larger than C1's whole 15 mrad of theta.

:class:`DisturbanceObserver` estimates the generalized force behind it, tau_d = M d_q (the
controller's M), from the measured velocities, low-passed at ``bandwidth`` [1/s]:

    tau_hat <- tau_hat + a (M (dq_k - dq_{k-1}) / dt + C dq + G - B u_applied - tau_hat),
    a = 1 - exp(-bandwidth dt),

with M, C dq, G at the measurement k-1 (eq. 4), and :meth:`compensation` returns the torque that
cancels the matched part: d_q = M^-1 tau_hat, -N^-1 d_y, so that y'' = v + d_y - d_y_hat.
The compensation is recomputed every ``every`` samples and held in between (it moves with the
estimate's bandwidth, not the sample rate). The unmatched d_q[0] (the plant's own zero dynamics) is left to the
controller's feedback on I. The estimate needs no acceleration sensor and no model of the plant:
it is the difference of two measured velocities.

Units: t [s], angles [rad], speeds [rad/s], accelerations [rad/s^2], torques [N m].
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import EstimationError
from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet

#: An observer setting out of its range. (the EstimationError stage's class itself)
ObserverError = EstimationError


class DisturbanceObserver:
    """tau_d of the module docstring for one stance chain (n coordinates) sampled every ``dt`` [s].

    Per sample: :meth:`observe` with the measured (q, dq) and the torques applied since the
    previous measurement, then :meth:`compensation` for the torque to add.

    Attributes:
        estimate: tau_d (n,) [N m].

    Raises:
        ObserverError: bandwidth <= 0, dt <= 0 or every < 1.
    """

    def __init__(self, robot: Robot, bandwidth: float, dt: float, every: int = 4):
        if not (bandwidth > 0 and math.isfinite(bandwidth)):
            raise ObserverError(f"bandwidth: expected a finite rate > 0 [1/s], found {bandwidth!r}")
        if not (dt > 0 and math.isfinite(dt)):
            raise ObserverError(f"dt: expected a sampling period > 0 [s], found {dt!r}")
        if int(every) != every or every < 1:
            raise ObserverError(f"every: expected a whole number of samples >= 1, found {every!r}")
        self.robot = robot
        self.dt = float(dt)
        self.gain = 1.0 - math.exp(-float(bandwidth) * self.dt)
        self.every = int(every)
        self.estimate = np.zeros(robot.n)
        self._B = np.asarray(robot.B, dtype=float)
        self._last: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None  # dq, M, h
        self._held: NDArray[np.float64] | None = None
        self._calls = 0

    def observe(self, q: npt.ArrayLike, dq: npt.ArrayLike, applied: npt.ArrayLike) -> None:
        """Fold in the measurement (q, dq) (n,) [rad, rad/s]; ``applied`` (n-1,) [N m]: the torques
        the plant applied since the previous measurement's instant (the saturated ones). The model's
        generalized force that the velocity change needs, less the applied one, is tau_d."""
        dq = np.asarray(dq, dtype=float)
        if self._last is not None:
            dq0, M0, h0 = self._last
            tau = M0 @ ((dq - dq0) / self.dt) + h0 - self._B @ np.asarray(applied, dtype=float)
            self.estimate = self.estimate + self.gain * (tau - self.estimate)
        self._q = np.asarray(q, dtype=float)
        M, c, G = self.robot.dynamics_terms(q, dq)
        self._last = (dq, M, c + G)

    def compensation(self, cs: ConstraintSet) -> NDArray[np.float64]:
        """The torque (n-1,) [N m] that cancels the estimate's matched part at the last observed
        state: -N^-1 d_y, d_y = d_q[1:] - Phi'(theta) d_q[0], d_q = M^-1 tau_hat, N of eq. (47) on
        the controller's model; recomputed every ``every``-th call."""
        if self._last is None:
            raise ObserverError("compensation: expected a measurement first (observe), found none")
        if self._held is None or self._calls % self.every == 0:
            sol = np.linalg.solve(self._last[1], np.column_stack([self._B, self.estimate]))
            MinvB, d = sol[:, :-1], sol[:, -1]
            d1 = cs.dq_dtheta(self._q[0])[1:]
            N = MinvB[1:, :] - np.outer(d1, MinvB[0, :])
            self._held = np.asarray(-np.linalg.solve(N, d[1:] - d1 * d[0]), dtype=np.float64)
        self._calls += 1
        return self._held


class SupportObserver:
    """A walk's disturbance observer over its single supports (a :class:`DisturbanceObserver` each).

    Made at the first sample the walk asks for it (after the swing foot's lift-off: the model leaves
    out its contact force), fed once per sample time, dropped at the next single support
    (:meth:`start`: another stance chain). ``bandwidth`` 0: no observer, no torque.
    """

    def __init__(self, bandwidth: float, dt: float):
        self.bandwidth, self.dt = float(bandwidth), float(dt)
        self.start()

    def start(self) -> None:
        """A new single support: the next call makes a new observer."""
        self.observer: DisturbanceObserver | None = None
        self._t = -math.inf

    def torque(self, t: float, robot: Robot, cs: ConstraintSet, q: npt.ArrayLike, dq: npt.ArrayLike,
               applied: npt.ArrayLike) -> NDArray[np.float64] | None:
        """The compensation (n-1,) [N m] at sample time t [s] from the measured (q, dq) (n,) and the
        torques (n-1,) applied since the previous sample (:meth:`DisturbanceObserver.observe`; once
        per t), or None without an observer."""
        if self.bandwidth <= 0:
            return None
        if self._t != t:
            self._t = t
            self.observer = self.observer or DisturbanceObserver(robot, self.bandwidth, self.dt)
            self.observer.observe(q, dq, applied)
        assert self.observer is not None
        return self.observer.compensation(cs)
