"""Equilibria of the reduced dynamics, eq. (35): gamma(theta) = 0, and their kind (thesis section 4.2.1)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.reduced.coefficients import coefficients


class Equilibrium(NamedTuple):
    theta: float
    stable: bool  # d/dtheta (gamma / alpha) > 0, eq. (35)
    slope: float  # d/dtheta (gamma / alpha) at theta


def _gamma(robot: Robot, cs: ConstraintSet, theta) -> NDArray[np.float64]:
    """gamma(theta) = e1' G(Phi(theta)) alone (no M, C needed)."""
    return robot.gravity(cs.q(theta))[..., 0]


def equilibria(robot: Robot, cs: ConstraintSet, lo: float, hi: float, *, points: int = 801) -> list[Equilibrium]:
    """Zeros of gamma in [lo, hi] and their stability by eq. (35), d/dtheta (gamma / alpha) > 0.

    Brackets from ``points`` samples, refined together by the Illinois variant of regula falsi to
    machine precision; the slope by a central difference of gamma / alpha.
    """
    th = np.linspace(lo, hi, points)
    g = _gamma(robot, cs, th)
    k = np.flatnonzero((np.sign(g[:-1]) * np.sign(g[1:]) < 0) | (g[:-1] == 0))
    if k.size == 0:
        return []
    a, b = th[k].copy(), th[k + 1].copy()
    fa, fb = g[k].copy(), g[k + 1].copy()
    root = np.where(fa == 0, a, np.nan)
    for _ in range(100):
        live = np.isnan(root)
        if not live.any():
            break
        c = np.where(live, b - fb * (b - a) / np.where(fb != fa, fb - fa, 1.0), root)
        fc = _gamma(robot, cs, c)
        done = live & ((fc == 0) | (np.abs(b - a) < 4e-16 * np.maximum(1.0, np.abs(c))))
        root = np.where(done, c, root)
        left = (np.sign(fc) == np.sign(fb))
        # Illinois: halve the retained end's value when the same end is kept twice
        fa = np.where(live & left, fa / 2, np.where(live, fb, fa))
        a = np.where(live & ~left, b, a)
        b = np.where(live, c, b)
        fb = np.where(live, fc, fb)
    root = np.where(np.isnan(root), b, root)
    h = 1e-6
    al, _, ga = coefficients(robot, cs, np.concatenate([root - h, root + h])).unactuated
    ratio = ga / al
    slope = (ratio[root.size:] - ratio[: root.size]) / (2 * h)
    return [Equilibrium(float(t), bool(m > 0), float(m)) for t, m in zip(root, slope)]
