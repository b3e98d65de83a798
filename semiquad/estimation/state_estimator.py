"""A model-based state estimator for a walk fed by noisy, possibly delayed sensors.

Each coordinate X_i of the floating robot (7: base x, y, pitch, four joints; eq. 23) has the state
(X_i, dX_i, b_i), driven by the model's acceleration under the applied torque:

    X_i' = dX_i,   dX_i' = a_i(X, dX, u, contact) + b_i + w_i,   b_i' = w_b,

a = :meth:`FloatingModel.solve` in the contact mode of the walk's phase (the stance foot held in a
single support; both feet in a double support and while the lifting foot still carries load), w_i
the model's acceleration error per sample (std :data:`ACCEL_NOISE` in a single support,
:data:`DOUBLE_ACCEL_NOISE` in a double support), b_i its slow part (a random walk,
:data:`BIAS_NOISE`). The sensors give X_i and dX_i with white noise of std ``noise`` and
``velocity_noise``. A Kalman filter on that model (one 3 x 3 covariance: the coordinates share the
noise levels) averages the noise over the time the model predicts well, not over one sample.
From the start (or a :meth:`reset`) the covariance is propagated until it has settled (a sample
changes each entry by less than :data:`SETTLED`); from then on each contact mode uses its
steady-state gain (the discrete algebraic Riccati equation's, computed once), which halves the
filter's cost. A double support's covariance would take ~7 s to settle (its bias entries), longer
than the phase.

With a one-sample delay the estimate of the measured instant is carried one period further by the
same model with the torque applied since (the delay's compensation).

The touchdowns' impacts are not modelled: the shipped gait lands at 0.01-0.04 m/s. Resetting the
covariance at each touchdown makes the filter follow the raw measurement for some samples, and it
did not walk more steps in MuJoCo than filtering through it (docs/mujoco.md, "Sensor noise").

Why: the shipped gait's first single support runs 15 mrad of theta, and theta sums three measured
angles, so noise 1e-3 rad is 11 % of that range at every sample. Measured in MuJoCo (noise 1e-3 rad,
1e-2 rad/s, the delay, one step, seed 0): the estimate's theta error is 1.5e-4 rad (raw 1.7e-3) and
its dtheta error 2.5e-3 rad/s (raw 1.7e-2) in the single support.

Units: t [s], lengths [m], angles [rad], speeds [m/s, rad/s], torques [N m].
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.linalg import solve_discrete_are

from semiquad.errors import EstimationError
from semiquad.model.floating import Contact, FloatingModel

ACCEL_NOISE = 0.05  # [rad/s^2, m/s^2 per sample]: the model's acceleration error in a single support
DOUBLE_ACCEL_NOISE = 1.0  # and in a double support (the compliant contacts' squeeze, docs/mujoco.md)
BIAS_NOISE = 0.03  # [rad/s^2 per s^0.5]: the random walk of the acceleration error the filter learns
SETTLED = 1e-9  # the covariance has settled when a sample changes it by less than this (relative)


#: An estimator setting out of its range. (the EstimationError stage's class itself)
EstimatorError = EstimationError


class StateEstimator:
    """The filter of the module docstring for one walk sampled every ``dt`` [s].

    Each coordinate's state is (X_i, dX_i, b_i); b_i is the model's acceleration error the filter
    learns (the plant's compliant contacts, a rolling foot). Call :meth:`update` once per sample
    with the measurement, the torques (4,) [N m] applied over the interval since the previous
    measurement's instant, and the contact mode over it ('hind', 'front' or 'double'); it returns
    the estimate (X, dX) of the measured instant, or of one period later with ``ahead`` (the
    delay's compensation, with the torque applied since).

    Attributes:
        X, dX, bias: the estimate (7,) of the last measured instant.

    Raises:
        EstimatorError: a noise level that is not finite and > 0, dt <= 0.
    """

    def __init__(self, model: FloatingModel, dt: float, *, noise: float, velocity_noise: float,
                 accel_noise: float = ACCEL_NOISE, double_accel_noise: float = DOUBLE_ACCEL_NOISE,
                 bias_noise: float = BIAS_NOISE):
        for name, v in (("dt", dt), ("noise", noise), ("velocity_noise", velocity_noise),
                        ("accel_noise", accel_noise), ("double_accel_noise", double_accel_noise),
                        ("bias_noise", bias_noise)):
            if not (v > 0 and math.isfinite(v)):
                raise EstimatorError(f"{name}: expected a finite value > 0, found {v!r}")
        self.model, self.dt = model, float(dt)
        h = self.dt
        self.R = np.diag([float(noise) ** 2, float(velocity_noise) ** 2])
        self.F = np.array([[1.0, h, 0.5 * h * h], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
        G = np.array([0.5 * h * h, h, 0.0])
        self.Q = {c: a * a * np.outer(G, G) + np.diag([0.0, 0.0, float(bias_noise) ** 2 * h])
                  for c, a in (("single", float(accel_noise)), ("double", float(double_accel_noise)))}
        H = np.hstack([np.eye(2), np.zeros((2, 1))])
        self._steady: dict[str, list[list[float]]] = {}
        for c, Q in self.Q.items():  # the steady-state Kalman gain of each mode (a priori DARE solution)
            Pp = solve_discrete_are(self.F.T, H.T, Q, self.R)
            self._steady[c] = (Pp @ H.T @ np.linalg.inv(H @ Pp @ H.T + self.R)).tolist()
        self.X: NDArray[np.float64] | None = None
        self.dX = np.zeros(7)
        self.bias = np.zeros(7)
        self.reset()

    def reset(self) -> None:
        """Restart the covariance at the sensors' own noise and no bias uncertainty (the start)."""
        self.P = np.diag([self.R[0, 0], self.R[1, 1], 0.0])
        self._settled = False  # once the covariance has settled, the modes' steady-state gains are used

    def _predict(self, X: NDArray[np.float64], dX: NDArray[np.float64], u: npt.ArrayLike,
                 contact: Contact) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        a = self.model.solve(X, dX, u, contact).ddX + self.bias
        h = self.dt
        return X + h * dX + 0.5 * h * h * a, dX + h * a

    def update(self, X_meas: npt.ArrayLike, dX_meas: npt.ArrayLike, applied: npt.ArrayLike, contact: Contact,
               ahead: npt.ArrayLike | None = None, contact_ahead: Contact | None = None, predict: bool = True,
               ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Fold in one measurement X_meas, dX_meas (7,); ``applied`` (4,): the torques since the
        previous one; ``ahead`` (4,): the torques applied since this measurement's instant (delay),
        with ``contact_ahead`` (default ``contact``); ``predict`` False: a second measurement of the
        previous one's instant (no time has passed). Returns the estimate (X, dX) (7,) each."""
        zx = np.asarray(X_meas, dtype=float)
        zv = np.asarray(dX_meas, dtype=float)
        if self.X is None:
            self.X, self.dX = zx.copy(), zv.copy()
        else:
            xp, vp = self._predict(self.X, self.dX, applied, contact) if predict else (self.X, self.dX)
            mode = "double" if contact == "double" else "single"
            if self._settled and predict:
                k = self._steady[mode]
            else:
                M = self.F @ self.P @ self.F.T + self.Q[mode] if predict else self.P
                K = M[:, :2] @ np.linalg.inv(M[:2, :2] + self.R)  # H = [I_2, 0]
                P = M - K @ M[:2, :]
                self._settled = bool(np.all(np.abs(P - self.P) <= SETTLED * np.abs(P)))
                self.P, k = P, K.tolist()
            ex, ev = zx - xp, zv - vp
            self.X = xp + k[0][0] * ex + k[0][1] * ev
            self.dX = vp + k[1][0] * ex + k[1][1] * ev
            self.bias = self.bias + k[2][0] * ex + k[2][1] * ev
        if ahead is None:
            return self.X.copy(), self.dX.copy()
        return self._predict(self.X, self.dX, ahead, contact_ahead or contact)
