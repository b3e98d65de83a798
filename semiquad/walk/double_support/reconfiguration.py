"""The double support's reference: a reconfiguration of the closed chain from one pose to another.

The joint angles X[2:] go linearly (wrapped to the nearest turn) from the start pose to the goal,
each sample projected back onto the closed chain (Gauss-Newton, minimum-norm correction, feet at the
start pose's feet); the samples are splined in the path parameter s, and
s(t) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7, tau = t / T, starts and stops at rest.
Units: t [s], lengths [m], angles [rad].
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from semiquad.model.floating import FloatingModel
from semiquad.walk.double_support.closed_chain import (
    DoubleSupportError,
    feet_positions,
    project_to_chain,
    wrap_angles,
)
from semiquad.walk.double_support.force_distribution import feasible_acceleration


@dataclass(frozen=True, eq=False)
class ReconfigurationPlan:
    """A rest-to-rest closed-chain path X_r(t), t in [0, duration] [s].

    Attributes:
        X_start, X_goal: end poses (7,) (X_goal projected onto the start pose's feet).
        feet: the held feet [P_0, P_5] (4,) [m].
        duration: T [s]. goal_projection: how far the requested goal was moved to fit the feet [rad, m].
        min_height: lowest joint point above the ground along the path, feet excluded [m].
    """

    X_start: NDArray[np.float64]
    X_goal: NDArray[np.float64]
    feet: NDArray[np.float64]
    duration: float
    goal_projection: float
    min_height: float
    _spline: CubicSpline = field(repr=False)
    _knots: list[float] = field(init=False, repr=False, compare=False)
    _coeffs: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # the spline's knots and per-interval coefficients, for one-time evaluation in one pass
        object.__setattr__(self, "_knots", self._spline.x.tolist())
        object.__setattr__(self, "_coeffs", np.ascontiguousarray(np.moveaxis(self._spline.c, 0, 1)))

    def spline_pieces(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The spline's knots (n,) [s] and per-interval coefficients (n - 1, 4, 7), highest power first
        (the numbers :meth:`reference` evaluates; copies)."""
        return np.array(self._knots), self._coeffs.copy()

    def reference(
        self, t: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """X_r, dX_r, ddX_r at time t, each (7,); after T the goal pose (at rest).

        The spline's value and derivatives from one interval look-up (the numbers of
        ``CubicSpline(t)``, ``(t, 1)``, ``(t, 2)``).
        """
        if t >= self.duration:
            return self.X_goal.copy(), np.zeros(7), np.zeros(7)
        t = max(float(t), 0.0)
        x = self._knots
        i = min(max(bisect.bisect_right(x, t) - 1, 0), len(x) - 2)
        d = t - x[i]
        # rows: value, first and second derivative of c3 d^3 + c2 d^2 + c1 d + c0
        V = np.array([[d * d * d, d * d, d, 1.0], [3 * d * d, 2 * d, 1.0, 0.0], [6 * d, 2.0, 0.0, 0.0]])
        r = V @ self._coeffs[i]
        return r[0], r[1], r[2]


def time_law(tau):
    """s(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7: rest to rest with zero acceleration and jerk
    at both ends, so the deceleration onto the goal fades like (1 - tau)^2 (the goal can sit close to
    the edge of the feet, where little deceleration is available)."""
    return 35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7


def phi(t, tb):
    """phi(t) = t^2/2 (1 - t/tb)^3 for 0 <= t < tb, else 0: phi(0) = phi'(0) = 0, phi''(0) = 1, and
    phi = phi' = phi'' = 0 from tb on (C2)."""
    t = np.clip(t, 0.0, tb)
    return 0.5 * t**2 * (1 - t / tb) ** 3


def straight_path(
    model: FloatingModel, X0: NDArray[np.float64], X_goal: npt.ArrayLike, *, samples: int = 41
) -> tuple[NDArray[np.float64], NDArray[np.float64], CubicSpline]:
    """The straight closed-chain path of the module doc, in the path parameter s in [0, 1]:
    (the goal wrapped to X0's turn, that goal projected onto X0's feet, the spline X_path(s) (7,))."""
    feet = feet_positions(model, X0)
    Xg = np.array(X_goal, dtype=float)
    Xg[2:] = X0[2:] + wrap_angles(Xg[2:] - X0[2:])
    Xg_p = project_to_chain(model, Xg, feet)
    s = np.linspace(0.0, 1.0, samples)
    path = [X0]
    for sk in s[1:]:
        guess = path[-1].copy()
        guess[2:] = X0[2:] + sk * (Xg_p[2:] - X0[2:])
        path.append(project_to_chain(model, guess, feet))
    path[-1] = Xg_p
    return Xg, Xg_p, CubicSpline(s, np.array(path), axis=0, bc_type="clamped")


def plan_reconfiguration(
    model: FloatingModel,
    X_start: npt.ArrayLike,
    X_goal: npt.ArrayLike,
    *,
    duration: float = 3.0,
    samples: int = 41,
    mu: float = 0.6,
    end_accelerations: bool = True,
    blend: float = 0.3,
) -> ReconfigurationPlan:
    """Plan the double support from X_start to (the closed-chain pose nearest) X_goal (see module doc).

    With ``end_accelerations``, the reference starts and ends with the feasible accelerations
    nearest zero (M metric) at rest, ddX_0 and ddX_1 (:func:`feasible_acceleration`): the shipped
    gait's end poses hold the centre of mass outside the feet, so zero acceleration there would need
    a pulling foot. They enter as X_path(s(t)) + ddX_0 phi(t) + ddX_1 phi(T - t), projected back
    onto the chain (phi: :func:`phi`, nonzero over ``blend`` [s] at each end), sampled at 4 ``samples``
    times and splined in t.

    Raises:
        DoubleSupportError: a projection fails or a joint other than the feet goes below the ground.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise DoubleSupportError(f"duration: expected > 0 s, found {duration!r}")
    X0 = np.asarray(X_start, dtype=float)
    feet = feet_positions(model, X0)
    Xg, Xg_p, path_spline = straight_path(model, X0, X_goal, samples=samples)
    T = float(duration)
    a0 = a1 = np.zeros(7)
    if end_accelerations:
        a0 = feasible_acceleration(model, X0, mu=mu)
        a1 = feasible_acceleration(model, Xg_p, mu=mu)
    t = np.linspace(0.0, T, 4 * samples)
    X = [X0]
    for tk in t[1:]:
        guess = path_spline(time_law(tk / T)) + a0 * phi(tk, blend) + a1 * phi(T - tk, blend)
        X.append(project_to_chain(model, guess, feet))
    X[-1] = Xg_p
    X = np.array(X)
    heights = model.joint_positions(X)[:, 1:5, 1]
    hmin = float(heights.min())
    if hmin < 0:
        raise DoubleSupportError(
            f"the reconfiguration path goes below the ground: lowest joint at {hmin:.3f} m, expected >= 0"
        )
    spline = CubicSpline(t, X, axis=0, bc_type="clamped")
    return ReconfigurationPlan(
        X0, Xg_p, feet, float(duration), float(np.max(np.abs(Xg_p - Xg))), hmin, spline
    )
