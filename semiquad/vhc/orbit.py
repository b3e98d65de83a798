"""The periodic orbit of the reduced dynamics that the controller stabilises (thesis sections 4.3, 5).

A constraint set started at rest at theta0 rocks between theta0 and its turning point (section 4.3):
eq. (12) is solved in closed form (:func:`semiquad.vhc.reduced.half_swing`) for the first half period, and
the second half is the first run backwards in time (theta*(T - t) = theta*(t),
dtheta*(T - t) = -dtheta*(t)), so the orbit is exactly T-periodic.

What lives here:

* the orbit's samples and its Hermite interpolation theta*(t), dtheta*(t), ddtheta*(t) for any t
  (wrapped modulo T);
* Y*(theta) = dtheta*^2 as a function of theta (eqs. 21-22 as the errata give them) and the general
  integral of eq. (20) relative to the orbit, I(theta, dtheta) = dtheta^2 - Y*(theta);
* the projection of a state onto the orbit in the (theta, dtheta) plane (:meth:`Orbit.project`), the
  phase used to schedule the gain.

Turning points: there dtheta* = 0 and theta is not a valid phase (two branches meet), but I stays a
good transverse coordinate: grad I = (-Y*'(theta), 2 dtheta) = (2 gamma / alpha, 0) is non-zero and
orthogonal to the orbit's tangent (0, ddtheta*) as long as the turning point is not an equilibrium.
The projection works in the plane scaled by the orbit's half range in theta and its largest |dtheta|,
where the orbit is close to a circle: the nearest point is unique everywhere except near its centre.

Units: theta [rad], dtheta [rad/s], t [s].
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, SupportsFloat, cast

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.reduced import PhaseIntegrals, ReducedDynamicsError, coefficients, half_swing

if TYPE_CHECKING:
    from scipy.interpolate import CubicHermiteSpline


def _cubic_jet(sp: CubicHermiteSpline, s: NDArray[np.float64]):
    """(value, first, second derivative) of a cubic piecewise polynomial at s (k,) in one pass
    (the same numbers as ``sp(s)``, ``sp(s, 1)``, ``sp(s, 2)``; three times fewer calls)."""
    x, c = sp.x, sp.c
    i = np.clip(np.searchsorted(x, s, side="right") - 1, 0, len(x) - 2)
    d = s - x[i]
    c3, c2, c1, c0 = c[0, i], c[1, i], c[2, i], c[3, i]
    return ((c3 * d + c2) * d + c1) * d + c0, (3 * c3 * d + 2 * c2) * d + c1, 6 * c3 * d + 2 * c2


def _cubic_jet_one(sp: CubicHermiteSpline, s: float) -> tuple[float, float, float]:
    """:func:`_cubic_jet` at one point, in Python floats."""
    x = sp.x
    i = min(max(bisect.bisect_right(x, s) - 1, 0), len(x) - 2)
    d = s - float(x[i])
    c3, c2, c1, c0 = (float(v) for v in sp.c[:, i])
    return ((c3 * d + c2) * d + c1) * d + c0, (3 * c3 * d + 2 * c2) * d + c1, 6 * c3 * d + 2 * c2


Jet = Callable[[float], tuple[float, float, float]]


def refine_projection(jet_theta: Jet, jet_dtheta: Jet, tau: float, dt: float, T: float,
                      scale: tuple[float, float, float], px: float, py: float) -> tuple[float, float]:
    """Two Newton steps on the squared distance, in the scaled (theta, dtheta) plane, from the point
    (px, py) to the orbit (theta*(tau), dtheta*(tau)), from the nearest sample ``tau`` [s] and kept
    within one sample spacing ``dt`` of it; returns (tau in [0, T), distance). ``jet_*(s)`` give the
    value and its first two derivatives in s; ``scale`` = (c, h, w): theta -> (theta - c) / h,
    dtheta -> dtheta / w. Shared by :meth:`Orbit._project_one` and the walk's gain schedule."""
    c, h, w = scale
    tau0 = tau
    for _ in range(2):
        s = tau % T
        th, dx, ddx = jet_theta(s)
        dth, dy, ddy = jet_dtheta(s)
        cx, cy = (th - c) / h - px, dth / w - py
        dx, dy, ddx, ddy = dx / h, dy / w, ddx / h, ddy / w
        g = cx * dx + cy * dy
        dg = dx * dx + dy * dy + cx * ddx + cy * ddy
        step = -g / (dg if dg > 0 else dx * dx + dy * dy)
        tau = min(max(tau + step, tau0 - dt), tau0 + dt)
    s = tau % T
    return s, math.hypot((jet_theta(s)[0] - c) / h - px, jet_dtheta(s)[0] / w - py)


@dataclass(frozen=True, eq=False)
class Orbit:
    """A T-periodic rocking orbit of eq. (12), built by :func:`periodic_orbit`.

    Attributes:
        robot, cs: the model and the constraint set.
        theta0: the rest point where t = 0 [rad]; theta_turn: the other turning point [rad].
        period: T [s].
        t, theta, dtheta, ddtheta: samples over one full period, shape (k,), t[0] = 0, t[-1] = T.
    """

    robot: Robot
    cs: ConstraintSet
    theta0: float
    theta_turn: float
    period: float
    t: NDArray[np.float64] = field(repr=False)
    theta: NDArray[np.float64] = field(repr=False)
    dtheta: NDArray[np.float64] = field(repr=False)
    ddtheta: NDArray[np.float64] = field(repr=False)
    _integrals: PhaseIntegrals = field(repr=False)
    _theta_spline: CubicHermiteSpline = field(repr=False)
    _dtheta_spline: CubicHermiteSpline = field(repr=False)
    _plane: NDArray[np.float64] = field(repr=False)  # dense samples (m, 2) in the scaled plane
    _plane_t: NDArray[np.float64] = field(repr=False)
    theta_range: tuple[float, float] = (0.0, 0.0)  # where Y*(theta) and I are defined [rad]

    # --- the orbit in time ---------------------------------------------------------------------

    def wrap(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """t modulo T, in [0, T)."""
        return np.mod(np.asarray(t, dtype=float), self.period)

    def at(self, t: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """theta*(t), dtheta*(t), ddtheta*(t), each shape t.shape (t wrapped modulo T)."""
        s = self.wrap(t)
        th = self._theta_spline(s)
        dth = self._dtheta_spline(s)
        a, b, g = coefficients(self.robot, self.cs, th).unactuated
        return th, dth, -(b * dth**2 + g) / a

    def state(self, t: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """q*(t), dq*(t) on the constraint manifold, each shape t.shape + (n,)."""
        th, dth, _ = self.at(t)
        return self.cs.state(th, dth)

    # --- the general integral, eq. (20) ---------------------------------------------------------

    def Y(self, theta: npt.ArrayLike) -> NDArray[np.float64]:
        """Y*(theta) = dtheta*^2 of the orbit as a function of theta (eq. 22 corrected) [rad^2/s^2].

        Negative outside [theta0, theta_turn]; defined on :attr:`theta_range`.
        """
        return self._integrals.Y(theta, 0.0)

    def dY(self, theta: npt.ArrayLike) -> NDArray[np.float64]:
        """dY*/dtheta = -a Y* + b, a = 2 beta / alpha, b = -2 gamma / alpha (eq. 21)."""
        theta = np.asarray(theta, dtype=float)
        al, be, ga = coefficients(self.robot, self.cs, theta).unactuated
        return -(2 * be / al) * self.Y(theta) - 2 * ga / al

    def general_integral(self, theta: npt.ArrayLike, dtheta: npt.ArrayLike) -> NDArray[np.float64]:
        """I(theta, dtheta) = dtheta^2 - Y*(theta), eq. (20) relative to the orbit [rad^2/s^2].

        Zero on the orbit; positive outside it (a larger swing), negative inside.
        """
        return np.asarray(dtheta, dtype=float) ** 2 - self.Y(theta)

    # --- projection onto the orbit ---------------------------------------------------------------

    @property
    def scale(self) -> tuple[float, float, float]:
        """(theta_centre [rad], theta half range [rad], max |dtheta*| [rad/s]) of the scaled plane."""
        c = 0.5 * (self.theta0 + self.theta_turn)
        return c, 0.5 * abs(self.theta_turn - self.theta0), float(np.max(np.abs(self.dtheta)))

    def to_plane(self, theta: npt.ArrayLike, dtheta: npt.ArrayLike) -> NDArray[np.float64]:
        """(theta, dtheta) in the scaled plane, shape (..., 2) (dimensionless)."""
        c, h, w = self.scale
        return np.stack([(np.asarray(theta, float) - c) / h, np.asarray(dtheta, float) / w], axis=-1)

    def project(self, theta: npt.ArrayLike, dtheta: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Phase tau in [0, T) of the nearest orbit point in the scaled (theta, dtheta) plane.

        Returns (tau [s], distance in the scaled plane), each shape theta.shape. The nearest of the
        dense samples is refined by two Newton steps on (c(tau) - p) . c'(tau) = 0 along the Hermite
        splines, so tau is a smooth function of the state (away from the orbit's centre).
        """
        if np.ndim(theta) == 0 and np.ndim(dtheta) == 0:
            # 0-d: a number or a 0-d array
            tau, dist = self._project_one(float(cast(SupportsFloat, theta)), float(cast(SupportsFloat, dtheta)))
            return np.asarray(tau), np.asarray(dist)
        p = self.to_plane(theta, dtheta)
        shape = p.shape[:-1]
        p = p.reshape(-1, 2)
        P = self._plane
        m = P.shape[0] - 1  # last sample repeats the first
        d2 = ((p[:, None, :] - P[None, :m, :]) ** 2).sum(-1)
        tau = self._plane_t[np.argmin(d2, axis=1)]
        c, h, w = self.scale
        dt = self._plane_t[1]
        tau0 = tau
        for _ in range(2):
            s = self.wrap(tau)
            th, dx, ddx = _cubic_jet(self._theta_spline, s)
            dth, dy, ddy = _cubic_jet(self._dtheta_spline, s)
            cx, cy = (th - c) / h - p[:, 0], dth / w - p[:, 1]
            dx, dy, ddx, ddy = dx / h, dy / w, ddx / h, ddy / w
            g = cx * dx + cy * dy
            dg = dx * dx + dy * dy + cx * ddx + cy * ddy
            step = -g / np.where(dg > 0, dg, dx * dx + dy * dy)
            tau = np.clip(tau + step, tau0 - dt, tau0 + dt)
        s = self.wrap(tau)
        dist = np.hypot((self._theta_spline(s) - c) / h - p[:, 0], self._dtheta_spline(s) / w - p[:, 1])
        return s.reshape(shape), dist.reshape(shape)

    def signed_phase(self, tau: npt.ArrayLike) -> NDArray[np.float64]:
        """tau [s] in [0, T) as a phase in (-T/4, 3T/4]: a state a little before the rest point
        counts as negative, so a half orbit from the rest point runs over [0, T/2]."""
        tau = np.asarray(tau, dtype=float)
        return np.where(tau > 0.75 * self.period, tau - self.period, tau)

    def signed_phase_one(self, tau: float) -> float:
        """:meth:`signed_phase` of one phase in Python floats (a controller's hot path)."""
        T = self.period
        return tau - T if tau > 0.75 * T else tau

    def _project_one(self, theta: float, dtheta: float) -> tuple[float, float]:
        """:meth:`project` for one state in Python floats (the same steps; a controller's hot path)."""
        c, h, w = self.scale
        px, py = (theta - c) / h, dtheta / w
        P = self._plane
        m = P.shape[0] - 1
        k = int(np.argmin((P[:m, 0] - px) ** 2 + (P[:m, 1] - py) ** 2))
        tau = float(self._plane_t[k])
        dt = float(self._plane_t[1])
        T = self.period
        return refine_projection(lambda s: _cubic_jet_one(self._theta_spline, s),
                                 lambda s: _cubic_jet_one(self._dtheta_spline, s), tau, dt, T, (c, h, w), px, py)

    def distance(self, q: npt.ArrayLike, dq: npt.ArrayLike, *, samples: int = 512) -> NDArray[np.float64]:
        """Euclidean distance of full states (q, dq) to the orbit in R^{2n}, shape q.shape[:-1].

        Nearest of ``samples`` orbit samples, refined on the two adjacent chords. Mixes [rad] and
        [rad/s] as they are.
        """
        ts = np.linspace(0.0, self.period, samples + 1)
        qs, dqs = self.state(ts)
        X = np.concatenate([qs, dqs], axis=-1)
        x = np.concatenate([np.asarray(q, float), np.asarray(dq, float)], axis=-1)
        shape = x.shape[:-1]
        x = x.reshape(-1, X.shape[1])
        k = np.argmin(((x[:, None, :] - X[None, :samples]) ** 2).sum(-1), axis=1)
        best = np.full(x.shape[0], np.inf)
        for j in (np.mod(k - 1, samples), k):
            a, ab = X[j], X[j + 1] - X[j]
            s = np.clip(((x - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
            best = np.minimum(best, np.sqrt(((a + s[:, None] * ab - x) ** 2).sum(-1)))
        return best.reshape(shape)


def periodic_orbit(
    robot: Robot,
    cs: ConstraintSet,
    theta0: float,
    *,
    samples: int = 401,
    step: float = 2e-4,
    margin: float = 0.5,
    plane_samples: int = 256,
) -> Orbit:
    """The rocking orbit of eq. (12) from rest at ``theta0``.

    Args:
        samples: samples of the half swing (uniform in the half swing's angle map, denser near the
            turning points); the full period has 2 samples - 1.
        step: spline sampling of a, b for Y*(theta) [rad].
        margin: Y*(theta) and I are defined on [min - margin, max + margin] of the orbit's theta, cut
            short where alpha would vanish [rad].
        plane_samples: dense samples for :meth:`Orbit.project`.

    Raises:
        ReducedDynamicsError: the motion from rest does not turn back (no closed orbit), or alpha
            vanishes on it.
    """
    hs = half_swing(robot, cs, theta0, 0.0, samples=samples, step=step)
    if hs.end != "turning":
        raise ReducedDynamicsError(f"no rocking orbit from rest at theta0 = {theta0:.6f} rad: "
                                   f"the swing ends by {hs.end!r}")
    T = hs.period
    t = np.concatenate([hs.t, T - hs.t[::-1][1:]])
    th = np.concatenate([hs.theta, hs.theta[::-1][1:]])
    dth = np.concatenate([hs.dtheta, -hs.dtheta[::-1][1:]])
    ddth = np.concatenate([hs.ddtheta, hs.ddtheta[::-1][1:]])
    lo, hi = min(theta0, hs.theta_end), max(theta0, hs.theta_end)
    grid = np.linspace(lo - margin, hi + margin, 2001)
    al = coefficients(robot, cs, grid).unactuated[0]
    bad = np.flatnonzero(np.sign(al) != np.sign(coefficients(robot, cs, 0.5 * (lo + hi)).unactuated[0]))
    if bad.size:
        inside = grid[bad]
        below, above = inside[inside < lo], inside[inside > hi]
        lo_m = below.max() + 0.05 * margin if below.size else lo - margin
        hi_m = above.min() - 0.05 * margin if above.size else hi + margin
    else:
        lo_m, hi_m = lo - margin, hi + margin
    integrals = PhaseIntegrals(robot, cs, theta0, lo_m, hi_m, step)
    from scipy.interpolate import CubicHermiteSpline  # here: scipy loads with the first orbit, not at import

    ths = CubicHermiteSpline(t, th, dth)
    dths = CubicHermiteSpline(t, dth, ddth)
    orbit = Orbit(
        robot, cs, float(theta0), float(hs.theta_end), float(T), t, th, dth, ddth, integrals, ths, dths,
        np.zeros((1, 2)), np.zeros(1), (float(lo_m), float(hi_m)),
    )
    tp = np.linspace(0.0, T, plane_samples + 1)
    plane = orbit.to_plane(ths(tp), dths(tp))
    plane[-1] = plane[0]
    object.__setattr__(orbit, "_plane", plane)
    object.__setattr__(orbit, "_plane_t", tp)
    return orbit
