"""The closed form of eqs. (20)-(22): Y(theta) = dtheta^2 along solutions of eq. (12), and I.

Eq. (21), dY/dtheta + a Y = b with a = 2 beta / alpha, b = -2 gamma / alpha, solved as the errata give
it: Y(theta) = exp(-A(theta)) [Y0 + int_{theta0}^{theta} exp(A(s)) b(s) ds], A(theta) = int_{theta0}^{theta} a.
The general integral of eq. (20) is I = dtheta^2 - Y(theta; theta0, dtheta0) (:func:`general_integral`).
Units: theta [rad], dtheta [rad/s], Y [rad^2/s^2].
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.reduced.coefficients import ReducedDynamicsError, coefficients


class _Antiderivative:
    """G(x) = int_{x_0}^{x} f on a uniform grid, from samples of f and f', with O(h^4) error.

    Node values by the end-corrected trapezoid rule, h/2 (f_i + f_i+1) + h^2/12 (f'_i - f'_i+1); between
    nodes the cubic Hermite interpolant of G, whose derivatives at the nodes are f_i themselves. The
    sums run outward from node ``anchor`` (G = 0 there), so that a large integral far from it (where
    exp(A) is huge) cannot swamp the values near it by cancellation.
    """

    def __init__(self, x: NDArray[np.float64], f: NDArray[np.float64], df: NDArray[np.float64],
                 anchor: int = 0):
        self.x0 = float(x[0])
        self.h = float(x[1] - x[0])
        self.f = f
        steps = 0.5 * self.h * (f[:-1] + f[1:]) + self.h**2 / 12 * (df[:-1] - df[1:])
        below = -np.cumsum(steps[:anchor][::-1])[::-1]
        self.nodes = np.concatenate([below, [0.0], np.cumsum(steps[anchor:])])

    def basis(self, t) -> tuple:
        """The piece index and the four Hermite weights at t (shared by every antiderivative on the
        same grid: :meth:`at`)."""
        t = np.asarray(t, dtype=float)
        u = (t - self.x0) / self.h
        i = np.minimum(np.maximum(np.floor(u).astype(np.intp), 0), self.nodes.size - 2)
        s = u - i
        s2, s3 = s * s, s * s * s
        return i, 2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * self.h, 3 * s2 - 2 * s3, (s3 - s2) * self.h

    def at(self, basis) -> NDArray[np.float64]:
        """The interpolant at the points of ``basis`` (from :meth:`basis` of this grid)."""
        i, w0, w1, w2, w3 = basis
        G, f = self.nodes, self.f
        j = i + 1
        return w0 * G[i] + w1 * f[i] + w2 * G[j] + w3 * f[j]

    def __call__(self, t) -> NDArray[np.float64]:
        return self.at(self.basis(t))

    def value(self, x: float) -> float:
        """The interpolant at one point, in plain floats (the same arithmetic as :meth:`__call__`)."""
        return self.value_and_slope(x)[0]

    def value_and_slope(self, x: float) -> tuple[float, float]:
        """(G(x), G'(x)) of the interpolant at one point, in plain floats."""
        u = (x - self.x0) / self.h
        i = min(max(math.floor(u), 0), self.nodes.size - 2)
        s = u - i
        s2, s3 = s * s, s * s * s
        G, f, h = self.nodes, self.f, self.h
        v = ((2 * s3 - 3 * s2 + 1) * G[i] + (s3 - 2 * s2 + s) * h * f[i]
             + (3 * s2 - 2 * s3) * G[i + 1] + (s3 - s2) * h * f[i + 1])
        d = (6 * s2 - 6 * s) * (G[i] - G[i + 1]) / h + (3 * s2 - 4 * s + 1) * f[i] + (3 * s2 - 2 * s) * f[i + 1]
        return float(v), float(d)

    def solve(self, y: float, lo: float, hi: float) -> float:
        """The x in [lo, hi] where the interpolant equals y, given it crosses y there (bracketed
        Newton on the cubic pieces in plain floats, to the last bits of x)."""
        def g(x: float) -> tuple[float, float]:  # value - y and slope at x
            v, d = self.value_and_slope(x)
            return v - y, d

        a, b = (lo, hi) if lo < hi else (hi, lo)
        ga, _ = g(a)
        x = 0.5 * (a + b)
        for _ in range(100):
            gx, dx = g(x)
            if gx == 0.0:
                return x
            if (gx < 0) == (ga < 0):
                a, ga = x, gx
            else:
                b = x
            step = gx / dx if dx != 0 else math.inf
            nx = x - step
            if abs(step) <= 4e-16 * max(1.0, abs(x)):  # converged (the step is below x's last bits)
                return nx
            if not (a < nx < b):  # outside the bracket: bisect
                nx = 0.5 * (a + b)
            if abs(nx - x) <= 4e-16 * max(1.0, abs(x)) or b - a <= 4e-16 * max(1.0, abs(x)):
                return nx
            x = nx
        return x


class PhaseIntegrals:
    """A(theta) and F(theta) = int exp(A) b on an interval (:class:`_Antiderivative`, error O(step^4)).

    Y(theta; Y0) = exp(-A(theta)) (Y0 + F(theta)) solves eq. (21) with Y(theta0) = Y0; a and b are
    sampled every ``step`` rad.
    """

    def __init__(self, robot: Robot, cs: ConstraintSet, theta0: float, lo: float, hi: float, step: float = 1e-3):
        lo, hi = min(lo, theta0), max(hi, theta0)
        n = max(8, int(math.ceil((hi - lo) / step)) + 1)
        th = np.linspace(lo, hi, n)
        al, be, ga = coefficients(robot, cs, th).unactuated
        self.theta0 = float(theta0)
        # alpha changing sign, or nearly vanishing, makes eq. (12) singular: keep the stretch around
        # theta0 free of it and remember where it ends (singular_below / singular_above)
        i0 = int(np.argmin(np.abs(th - theta0)))
        bad = (np.abs(al) < 1e-6 * np.max(np.abs(al))) | (np.sign(al) != np.sign(al[i0]))
        if bad[i0]:
            raise ReducedDynamicsError(f"alpha(theta) vanishes at theta = {theta0:.6f} rad (the start)")
        left = np.flatnonzero(bad[:i0])
        right = np.flatnonzero(bad[i0:]) + i0
        self.singular_below = float(_crossing(th, al, int(left[-1]) + 1)) if left.size else None
        self.singular_above = float(_crossing(th, al, int(right[0]))) if right.size else None
        keep = slice(int(left[-1]) + 1 if left.size else 0, int(right[0]) if right.size else len(th))
        th, al, be, ga = th[keep], al[keep], be[keep], ga[keep]
        if th.size < 4:
            raise ReducedDynamicsError(f"alpha(theta) vanishes within {step:g} rad of theta0 = {theta0:.6f} rad")
        self.theta = th
        self.alpha, self.beta, self.gamma = al, be, ga
        a = 2 * be / al
        b = -2 * ga / al
        h = float(th[1] - th[0])
        i0 = int(np.argmin(np.abs(th - theta0)))
        A = _Antiderivative(th, a, _gradient(a, h), i0)
        A0 = A.value(self.theta0)
        ex = np.exp(A.nodes - A0)
        e = ex * b  # integrand of F at the nodes, and its derivative
        de = ex * (a * b + _gradient(b, h))
        F = _Antiderivative(th, e, de, i0)
        F0 = F.value(self.theta0)
        self._Araw, self._A0 = A, A0
        self._Fraw, self._F0 = F, F0

    def singular_ahead(self, direction: int) -> float | None:
        """Where alpha vanishes next when moving in ``direction`` (+1 / -1), if inside the interval."""
        return self.singular_above if direction > 0 else self.singular_below

    def zero_of_Y(self, lo: float, hi: float, Y0: float = 0.0) -> float:
        """Where Y(theta; Y0) = 0 in [lo, hi], given Y changes sign there: the zero of Y0 + F (exp(-A) > 0)."""
        return self._Fraw.solve(self._F0 - Y0, lo, hi)

    def A(self, theta: npt.ArrayLike) -> NDArray[np.float64]:
        return self._Araw(theta) - self._A0

    def Y(self, theta: npt.ArrayLike, Y0: float = 0.0) -> NDArray[np.float64]:
        """dtheta^2 along the solution through (theta0, sqrt(Y0)), eq. (22) corrected."""
        w = self._Araw.basis(theta)  # A and F share the grid: one set of Hermite weights
        return np.exp(-(self._Araw.at(w) - self._A0)) * (Y0 + (self._Fraw.at(w) - self._F0))


def _gradient(f: NDArray[np.float64], h: float) -> NDArray[np.float64]:
    """``np.gradient(f, h, edge_order=2)`` of a 1-D array (the same arithmetic, without its overhead)."""
    out = np.empty_like(f)
    out[1:-1] = (f[2:] - f[:-2]) / (2.0 * h)
    out[0] = (-1.5 / h) * f[0] + (2.0 / h) * f[1] + (-0.5 / h) * f[2]
    out[-1] = (0.5 / h) * f[-3] + (-2.0 / h) * f[-2] + (1.5 / h) * f[-1]
    return out


def _crossing(x, y, k):
    """Linear estimate of where y changes sign between samples k-1 and k (or at k)."""
    if k == 0 or y[k] == 0:
        return x[k]
    return x[k - 1] - y[k - 1] * (x[k] - x[k - 1]) / (y[k] - y[k - 1])


def general_integral(
    robot: Robot, cs: ConstraintSet, theta, dtheta, theta0: float, dtheta0: float, *, step: float = 1e-3
) -> NDArray[np.float64]:
    """The general integral of eq. (20), I(theta, dtheta; theta0, dtheta0), vectorized.

    I = dtheta^2 - exp(-A(theta)) dtheta0^2 + int_{theta0}^{theta} exp(-int_s^theta a) (2 gamma / alpha)(s) ds,
    zero along every solution of eq. (12) through (theta0, dtheta0).
    """
    theta = np.asarray(theta, dtype=float)
    lo, hi = float(np.min(theta)), float(np.max(theta))
    pi_ = PhaseIntegrals(robot, cs, theta0, lo - step, hi + step, step)
    for s in (pi_.singular_below, pi_.singular_above):
        if s is not None:
            raise ReducedDynamicsError(f"alpha(theta) vanishes at theta = {s:.6f} rad")
    return np.asarray(dtheta, dtype=float) ** 2 - pi_.Y(theta, dtheta0**2)
