"""A transverse controller's torque for one state in one compiled call instead of a few dozen numpy calls.

:class:`~semiquad.control.closed_loop.TransverseController` evaluates eqs. (48), (58), (61) and (73)
with vectorized numpy and scipy splines: ~0.4-1.2 ms for one state, most of it per-call overhead.
:class:`GainSchedule` precomputes, once per controller, what those calls rebuild every time:

* K(tau) (eq. 61) as per-interval cubics in plain floats, refitted exactly from the controller's own
  gain spline (four samples per interval between its knots; checked against it to 1e-10 relative
  at construction, else every call goes to the controller's gain);
* the phase tau: :meth:`semiquad.vhc.orbit.Orbit.project` for one state (nearest of the same 256
  samples in the scaled plane, two Newton steps on the orbit's own Hermite splines) in plain floats;
* Y*(theta) of the general integral I = dtheta^2 - Y*(theta) (eq. 20) as a cubic Hermite
  interpolant of Y* and dY*/dtheta (eq. 21) on a uniform grid over the orbit's theta range (checked
  against :meth:`~semiquad.vhc.orbit.Orbit.Y` at the midpoints, grid refined until within 1e-13 of
  max(1, |Y*|) [rad^2/s^2]); outside the range the orbit's own Y*;
* Phi, Phi', Phi'' (eq. 11) of the constraint set as one matrix of power-basis coefficients.

Per call: x_perp = [I, y, dy] (eq. 58), v = -K(tau) x_perp, and u = N^-1 (v - R) (eq. 48) from the
pinned model's compiled M, C dq, G (:meth:`semiquad.model.robot.Robot.dynamics_terms`), solved as
the one system [[M, -B], [E_L, 0]] [ddq; u] = [-(C dq + G); v + Phi''(theta) dtheta^2] (eqs. 45-47:
its first rows are eq. 45, its last ones ddy = E_L ddq - Phi'' dtheta^2 = v).
The torque equals the controller's to ~1e-12 relative (``tests/test_gain_schedule.py``). Where a
C compiler is available the whole evaluation runs as one compiled call on the same tables
(:mod:`semiquad.control.gain_kernel`); ``compiled=False`` keeps the numpy code.
Units: t, tau [s], q [rad], dq [rad/s], u [N m].
"""

from __future__ import annotations

import bisect
import logging
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline
from scipy.linalg.lapack import dgesv as _gesv

from semiquad.control.controller import TransverseController
from semiquad.control.gain_kernel import compiled_torque
from semiquad.vhc.orbit import Orbit, refine_projection

log = logging.getLogger(__name__)

PLANE_SAMPLES = 256  # periodic_orbit's default plane_samples: the projection's starting samples
GAIN_RTOL = 1e-10
Y_TOL = 1e-13

__all__ = ["GainSchedule", "PiecewiseCubic"]


class PiecewiseCubic:
    """f(x) (shape ``shape``) on knots x_0 < ... < x_k as one cubic per interval, in the scaled
    variable s = (x - x_i) / (x_{i+1} - x_i); outside the knots the end cubics extrapolate.

    Built by :meth:`refit` from any function that is a cubic on each interval (values at four points
    per interval determine it exactly).
    """

    def __init__(self, knots: NDArray[np.float64], coeffs: NDArray[np.float64], shape: tuple[int, ...]):
        self.knots = np.asarray(knots, dtype=float)
        self._x = self.knots.tolist()
        self._h = np.diff(self.knots).tolist()
        self.coeffs = coeffs  # (k, 4, size): c0 + c1 s + c2 s^2 + c3 s^3
        self.shape = shape

    @classmethod
    def refit(cls, f: Callable[[NDArray[np.float64]], NDArray[np.float64]], knots: npt.ArrayLike) -> PiecewiseCubic:
        """The cubic of each interval through f at four interior points (f vectorized: (k,) -> (k, ...));
        interior, so that a jump at a knot (a clipped or wrapped phase) stays out of the fit."""
        x = np.unique(np.asarray(knots, dtype=float))
        s = np.array([0.1, 0.4, 0.6, 0.9])
        h = np.diff(x)
        pts = x[:-1, None] + h[:, None] * s[None, :]
        vals = np.asarray(f(pts.ravel()), dtype=float)
        shape = vals.shape[1:]
        vals = vals.reshape(len(h), 4, -1)
        V = np.vander(s, 4, increasing=True)  # rows [1, s, s^2, s^3]
        coeffs = np.linalg.solve(V, vals)  # (k, 4, size)
        return cls(x, coeffs, shape)

    def interval(self, x: float) -> tuple[int, float]:
        """Index i of the interval holding x (clipped to the ends) and s in it."""
        i = min(max(bisect.bisect_right(self._x, x) - 1, 0), len(self._h) - 1)
        return i, (x - self._x[i]) / self._h[i]

    def __call__(self, x: float) -> NDArray[np.float64]:
        i, s = self.interval(x)
        return (np.array((1.0, s, s * s, s * s * s)) @ self.coeffs[i]).reshape(self.shape)

    def many(self, x: npt.ArrayLike) -> NDArray[np.float64]:
        """Vectorized evaluation, shape x.shape + shape."""
        x = np.asarray(x, dtype=float)
        i = np.clip(np.searchsorted(self.knots, x, side="right") - 1, 0, len(self._h) - 1)
        s = (x - self.knots[i]) / np.diff(self.knots)[i]
        c = self.coeffs[i]
        s = s[..., None]
        return (((c[..., 3, :] * s + c[..., 2, :]) * s + c[..., 1, :]) * s + c[..., 0, :]).reshape(x.shape + self.shape)


def _gain_knots(controller: TransverseController) -> NDArray[np.float64]:
    """Where the controller's K(tau) may change its cubic: the gain's own ``knots`` when it has them,
    the periodic Riccati grid ``t`` otherwise, and the period's ends."""
    g = controller.riccati
    T = controller.orbit.period
    knots = getattr(g, "knots", None)
    if knots is None:
        knots = getattr(g, "t", None)
    if knots is None:
        knots = np.linspace(0.0, T, 801)
    knots = np.asarray(knots, dtype=float)
    return np.unique(np.concatenate([knots[(knots >= 0) & (knots <= T)], [0.0, T]]))


class _HermiteY:
    """Y*(theta) of an orbit as a cubic Hermite interpolant on a uniform grid (module doc)."""

    def __init__(self, orbit: Orbit):
        self.orbit = orbit
        lo, hi = orbit.theta_range
        n = max(16, int(math.ceil((hi - lo) / 5e-4)))
        for _ in range(6):
            th = np.linspace(lo, hi, n + 1)
            Y, dY = orbit.Y(th), orbit.dY(th)
            h = (hi - lo) / n
            # Hermite basis in s: c0 = Y_i, c1 = h dY_i, c2 = 3 (Y_i+1 - Y_i) - h (2 dY_i + dY_i+1),
            # c3 = 2 (Y_i - Y_i+1) + h (dY_i + dY_i+1)
            c0, c1 = Y[:-1], h * dY[:-1]
            c2 = 3 * (Y[1:] - Y[:-1]) - h * (2 * dY[:-1] + dY[1:])
            c3 = 2 * (Y[:-1] - Y[1:]) + h * (dY[:-1] + dY[1:])
            mid = 0.5 * (th[:-1] + th[1:])
            approx = ((c3 * 0.5 + c2) * 0.5 + c1) * 0.5 + c0
            err = float(np.max(np.abs(approx - orbit.Y(mid)) / np.maximum(1.0, np.abs(approx))))
            if err <= Y_TOL:
                break
            n *= 2
        self.error = err
        self.lo, self.hi, self.h, self.n = float(lo), float(hi), float(h), n
        self._c = np.stack([c0, c1, c2, c3], axis=1).tolist()

    def __call__(self, theta: float) -> float:
        if not (self.lo <= theta <= self.hi) or self.error > Y_TOL:
            return float(self.orbit.Y(theta))
        u = (theta - self.lo) / self.h
        i = min(int(u), self.n - 1)
        s = u - i
        c0, c1, c2, c3 = self._c[i]
        return ((c3 * s + c2) * s + c1) * s + c0


class _Projection:
    """:meth:`Orbit.project` for one state in plain floats (the same samples and Newton steps)."""

    def __init__(self, orbit: Orbit):
        self.T = orbit.period
        self.c, self.hw, self.w = orbit.scale
        tp = np.linspace(0.0, self.T, PLANE_SAMPLES + 1)
        th, dth, _ = orbit.at(tp)
        plane = orbit.to_plane(th, dth)[:-1]
        self.px, self.py = np.ascontiguousarray(plane[:, 0]), np.ascontiguousarray(plane[:, 1])
        self.tp = tp.tolist()
        self.dt = float(tp[1])
        ths = CubicHermiteSpline(orbit.t, orbit.theta, orbit.dtheta)
        dths = CubicHermiteSpline(orbit.t, orbit.dtheta, orbit.ddtheta)
        self.x = ths.x.tolist()
        self.cth = ths.c.T.tolist()
        self.cdth = dths.c.T.tolist()
        self._last: tuple[float, float, tuple[float, float]] = (math.nan, math.nan, (math.nan, math.nan))

    def _jet(self, c: list[list[float]], s: float) -> tuple[float, float, float]:
        x = self.x
        i = min(max(bisect.bisect_right(x, s) - 1, 0), len(x) - 2)
        d = s - x[i]
        c3, c2, c1, c0 = c[i]
        return ((c3 * d + c2) * d + c1) * d + c0, (3 * c3 * d + 2 * c2) * d + c1, 6 * c3 * d + 2 * c2

    def __call__(self, theta: float, dtheta: float) -> tuple[float, float]:
        last = self._last  # (theta, dtheta, result), replaced whole: consistent across threads
        if theta == last[0] and dtheta == last[1]:  # the same state again (an ODE solver's events
            return last[2]  # look at the state its last stage evaluated)
        r = self._compute(theta, dtheta)
        self._last = (theta, dtheta, r)
        return r

    def _compute(self, theta: float, dtheta: float) -> tuple[float, float]:
        c, h, w = self.c, self.hw, self.w
        px, py = (theta - c) / h, dtheta / w
        k = int(np.argmin((self.px - px) ** 2 + (self.py - py) ** 2))
        return refine_projection(lambda s: self._jet(self.cth, s), lambda s: self._jet(self.cdth, s),
                                 self.tp[k], self.dt, self.T, (c, h, w), px, py)


class GainSchedule:
    """One-state evaluation of a :class:`TransverseController` (module doc).

    Attributes:
        controller: the wrapped controller (its orbit, linearization, riccati, schedule).
        gain_exact: K(tau) is the refitted piecewise cubic (else the controller's gain per call).
        gain_error: largest relative error of the refit at the check points.
        Y_error: largest error of the Y* interpolant at its midpoints (relative to max(1, |Y*|)).
    """

    def __init__(self, controller: TransverseController, *, compiled: bool = True):
        self.controller = controller
        orbit = controller.orbit
        self.orbit = orbit
        self.schedule = controller.schedule
        self.name = controller.name
        robot = orbit.robot
        self.robot = robot
        n = robot.n
        self.n = n
        # K(tau), exact refit checked at random interior points
        knots = _gain_knots(controller)
        self.K = PiecewiseCubic.refit(controller.riccati.gain, knots)
        rng = np.random.default_rng(0)
        h = np.diff(self.K.knots)
        x = (self.K.knots[:-1, None] + h[:, None] * rng.uniform(0.05, 0.95, (len(h), 3))).ravel()
        ref = controller.riccati.gain(x)
        scale = np.max(np.abs(ref), axis=(-2, -1), keepdims=True) + 1e-300
        self.gain_error = float(np.max(np.abs(self.K.many(x) - ref) / scale))
        self.gain_exact = self.gain_error <= GAIN_RTOL
        if not self.gain_exact:
            log.warning("gain refit off by %.3g (relative): every call evaluates the controller's own gain "
                        "(slower, no compiled kernel)", self.gain_error)
        self._Y = _HermiteY(orbit)
        self.Y_error = self._Y.error
        self._project = _Projection(orbit)
        # Phi, Phi', Phi'' of rows 2..n in the power basis, highest power first
        c = np.asarray(orbit.cs.coeffs, dtype=float)
        deg = c.shape[1] - 1
        rows = []
        for k in (0, 1, 2):
            for r in c[1:]:
                d = np.polyder(r, k) if k else r
                rows.append(np.concatenate([np.zeros(deg + 1 - len(d)), d]))
        self._poly = np.array(rows)  # (3 (n-1), deg + 1)
        self._pow = np.arange(deg, -1, -1, dtype=float)
        self._A = np.zeros((2 * n - 1, 2 * n - 1))  # [[M, -B], [E_L, 0]], E_L = [-Phi', I]
        self._A[:n, n:] = -robot.B
        self._A[n:, 1:n] = np.eye(n - 1)
        self._kernel = None
        if compiled and self.gain_exact and self.Y_error <= Y_TOL and deg + 1 <= 16:
            pr, hy = self._project, self._Y
            self._kernel = compiled_torque(robot, {
                "px": pr.px, "py": pr.py, "tp": pr.tp, "xo": pr.x, "cth": pr.cth, "cdth": pr.cdth,
                "cY": hy._c, "poly": self._poly, "pow": self._pow, "gk": self.K.knots,
                "gc": self.K.coeffs, "n": n, "NP": len(pr.px), "NKo": len(pr.x), "NY": hy.n,
                "deg1": deg + 1, "NKg": len(self.K.knots), "schedule": float(self.schedule == "time"),
                "c": pr.c, "h": pr.hw, "w": pr.w, "T": pr.T, "lo": hy.lo, "hi": hy.hi, "hY": hy.h,
            })

    @property
    def compiled(self) -> bool:
        """Whether :meth:`evaluate` runs the compiled kernel (:mod:`semiquad.control.gain_kernel`)."""
        return self._kernel is not None

    # --- the pieces ---------------------------------------------------------------------------------

    def project(self, theta: float, dtheta: float) -> tuple[float, float]:
        """(tau [s], distance in the scaled plane): :meth:`Orbit.project` for one state."""
        return self._project(float(theta), float(dtheta))

    def phase(self, t: float, theta: float, dtheta: float) -> float:
        """tau [s] in [0, T): t mod T ('time' schedule) or the projection of (theta, dtheta)."""
        if self.schedule == "time":
            return float(t) % self.orbit.period
        return self._project(float(theta), float(dtheta))[0]

    def Y(self, theta: float) -> float:
        """Y*(theta) [rad^2/s^2] (eq. 22)."""
        return self._Y(float(theta))

    def gain(self, tau: float) -> NDArray[np.float64]:
        """K(tau), shape (p, m)."""
        if self.gain_exact:
            return self.K(float(tau))
        return self.controller.riccati.gain(float(tau))

    # --- the controller ---------------------------------------------------------------------------

    def evaluate(self, t: float, q: npt.ArrayLike, dq: npt.ArrayLike):
        """(u (n-1,), v (n-1,), x_perp (2n-1,), tau) for one state, as TransverseController.evaluate."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        if self._kernel is not None:
            r = self._kernel(float(t), q, dq)
            if r is not None:
                return r
        th, dth = float(q[0]), float(dq[0])
        n = self.n
        m = n - 1
        phi = self._poly @ (th**self._pow)
        d1, d2 = phi[m : 2 * m], phi[2 * m :]
        x = np.empty(2 * m + 1)
        x[0] = dth * dth - self._Y(th)
        x[1 : 1 + m] = q[1:] - phi[:m]
        x[1 + m :] = dq[1:] - d1 * dth
        tau = self.phase(t, th, dth)
        v = -(self.gain(tau) @ x)
        M, c, G = self.robot.dynamics_terms(q, dq)
        # eq. (48) as one system: M ddq - B u = -(C dq + G), E_L ddq = v + Phi'' dtheta^2
        A = self._A.copy()
        A[:n, :n] = M
        A[n:, 0] = -d1
        b = np.empty(n + m)
        b[:n] = -(c + G)
        b[n:] = v + d2 * (dth * dth)
        lu, piv, sol, info = _gesv(A, b)
        if info != 0:  # singular: the controller's own solves say so
            return self.controller.evaluate(t, q, dq)
        u = sol[n:]
        return u, v, x, tau

    def torque(self, t, q, dq) -> NDArray[np.float64]:
        """u (n-1,) [N m] of eq. (73) for one state; batches go to the controller."""
        if np.ndim(q) != 1 or np.ndim(dq) != 1:
            return self.controller.torque(t, q, dq)
        return self.evaluate(float(np.asarray(t)), q, dq)[0]
