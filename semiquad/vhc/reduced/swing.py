"""A constraint set's motion from rest in closed form (eqs. 21-22) and its time by quadrature.

From rest at theta0 the motion runs to its turning point (Y = 0 again) or to a switching surface;
the time is t = int dtheta / sqrt(Y). This is what the studio uses on every edit.
Units: theta [rad], dtheta [rad/s], t [s].
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from semiquad.model.robot import CurveTerms, Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.reduced.coefficients import Coefficients, ReducedDynamicsError, acceleration, curve_terms
from semiquad.vhc.reduced.phase_integrals import PhaseIntegrals


@dataclass(frozen=True)
class HalfSwing:
    """The motion from (theta0, dtheta0) to its turning point (or another end), by the closed form.

    ``t, theta, dtheta, ddtheta`` are samples (shape (k,)) from the start to ``theta_end``; ``end`` says
    why it ends: 'turning' (dtheta = 0 at theta_end, the half period is ``duration``), 'touchdown',
    'switch' (theta reached ``theta_switch``) or 'range' (no turning point within the searched range:
    no oscillation).
    """

    theta0: float
    dtheta0: float
    direction: int
    theta_end: float
    duration: float
    end: Literal["turning", "touchdown", "switch", "range"]
    t: NDArray[np.float64] = field(repr=False)
    theta: NDArray[np.float64] = field(repr=False)
    dtheta: NDArray[np.float64] = field(repr=False)
    ddtheta: NDArray[np.float64] = field(repr=False)
    coefficients: Coefficients | None = field(default=None, repr=False)  # eqs. (12)-(13) at the samples
    terms: CurveTerms | None = field(default=None, repr=False)  # the same and the profile's kinematics there

    @property
    def period(self) -> float:
        """Full period of the rocking motion from rest (2 x the half swing), only for end == 'turning'."""
        if self.end != "turning" or self.dtheta0 != 0:
            raise ReducedDynamicsError(f"no closed oscillation from rest: the swing ended by {self.end!r}")
        return 2.0 * self.duration


def half_swing(
    robot: Robot,
    cs: ConstraintSet,
    theta0: float,
    dtheta0: float = 0.0,
    *,
    search: float = 0.6,
    theta_switch: float | None = None,
    stop_at_touchdown: bool = False,
    step: float = 1e-3,
    samples: int = 201,
) -> HalfSwing:
    """Solve eq. (12) from (theta0, dtheta0) to its turning point in closed form (eqs. 21-22).

    Args:
        search: how far from theta0 [rad] to look for the turning point.
        theta_switch: stop earlier where theta reaches this value (a switching surface theta = theta_s).
        stop_at_touchdown: stop where the swing foot reaches the ground moving down.
        step: spline sampling of a, b [rad], refined (down to step / 256) where step x |a| or the
            relative change of alpha per step exceeds 0.1 over the swing (near alpha = 0, the splines
            could otherwise make up a turning point); samples: output samples (the time quadrature
            uses 8 Gauss nodes between consecutive samples).

    Raises:
        ReducedDynamicsError: alpha vanishes on the way (naming theta), the splines do not resolve
            the motion even at the finest step (naming theta), or the state does not move.
    """
    theta0 = float(theta0)
    dtheta0 = float(dtheta0)
    if dtheta0 != 0:
        direction = int(np.sign(dtheta0))
    else:
        ddth0 = float(acceleration(robot, cs, theta0, 0.0))
        if abs(ddth0) < 1e-9:
            raise ReducedDynamicsError(f"theta0 = {theta0:.6f} rad is an equilibrium (gamma = 0): no motion")
        direction = 1 if ddth0 > 0 else -1
    Y0 = dtheta0**2
    # the splines must resolve a = 2 beta / alpha and alpha itself over the swing; where they do not
    # (alpha near 0, or a set that bends on a scale finer than the step) refine the step and solve again
    h = step
    while True:
        pint, theta_end, end = _find_end(robot, cs, theta0, direction, Y0, search, theta_switch,
                                         stop_at_touchdown, h)
        r, where = _resolution(pint, theta0, theta_end)
        if r <= _RESOLVED:
            break
        if h <= step / _MAX_REFINEMENT:
            raise ReducedDynamicsError(
                f"the closed form does not resolve the motion from theta0 = {theta0:.6f} rad near theta = "
                f"{where:.6f} rad (alpha = {float(np.interp(where, pint.theta, pint.alpha)):.3g}): "
                f"step x max(|2 beta/alpha|, |d alpha|/|alpha|) = {r:.3g} > {_RESOLVED} even with a "
                f"{h:.3g} rad step (alpha nearly vanishes, or the set bends faster than that)"
            )
        h = max(h * 0.5 * _RESOLVED / r, step / _MAX_REFINEMENT)
    if abs(theta_end - theta0) < 1e-12:
        raise ReducedDynamicsError(f"no motion from theta0 = {theta0:.6f} rad")
    # time by quadrature in phi: theta = theta0 + span (1 - cos phi) / 2, phi in [0, pi], whose
    # dtheta/dphi vanishes at both ends and cancels the 1/sqrt(Y) singularities of a swing from or to rest
    span = theta_end - theta0
    floor = _rest_floor(pint, theta0, theta_end, Y0, end)
    # samples, uniform in phi; cumulative time by 8-point Gauss-Legendre on each sub-interval (a
    # composite rule, so that a switch just short of a turning point, where Y nearly vanishes at the
    # end, is still resolved)
    q = _phi_quadrature(samples)
    th = theta0 + span * q.one_minus_cos / 2  # theta(phi) at the samples
    pieces = q.half * np.sum(q.weights * _dt_dphi(pint, theta0, span, q, Y0, floor), axis=-1)
    t = np.concatenate([[0.0], np.cumsum(pieces)])
    duration = float(t[-1])
    Y = np.clip(pint.Y(th, Y0), 0.0, None)
    if end == "turning":
        Y[-1] = 0.0
    dth = direction * np.sqrt(Y)
    terms = curve_terms(robot, cs, th)
    co = Coefficients(terms.alpha, terms.beta, terms.gamma)
    ddth = -(co.beta[:, 0] * Y + co.gamma[:, 0]) / co.alpha[:, 0]
    return HalfSwing(theta0, dtheta0, direction, float(theta_end), duration, end, t, th, dth, ddth, co, terms)


# the splines of PhaseIntegrals are trusted where step x |a| and the relative change of alpha per step
# stay below _RESOLVED (the thesis sets: 0.021 and 0.011 at the 1e-3 rad default); else the step is
# refined down to step / _MAX_REFINEMENT
_RESOLVED = 0.1
_MAX_REFINEMENT = 256


def _find_end(robot, cs, theta0, direction, Y0, search, theta_switch, stop_at_touchdown, step):
    """(PhaseIntegrals, theta_end, end) of the swing from theta0 with splines every ``step`` rad."""
    # look for the turning point in a short window first (most swings are small), then the full one
    for window in sorted({min(search, 0.15), min(search, 0.3), search}):
        far = theta0 + direction * window
        if theta_switch is not None and 0 < (theta_switch - theta0) * direction < window:
            far = theta_switch
        pad = 4 * step  # keep theta0 and the far end off the splines' boundary, where they are least accurate
        pint = PhaseIntegrals(robot, cs, theta0, min(theta0, far) - pad, max(theta0, far) + pad, step)
        grid = pint.theta if direction > 0 else pint.theta[::-1]
        grid = np.concatenate([[theta0], grid[(grid - theta0) * direction > 0]])  # Y(theta0) = Y0
        Yg = pint.Y(grid, Y0)
        neg = np.flatnonzero(Yg[1:] <= 0)
        if neg.size or pint.singular_ahead(direction) is not None or far == theta_switch:
            break
    end: Literal["turning", "touchdown", "switch", "range"] = "range"
    theta_end = float(grid[-1])
    # first sign change of Y after the start: the turning point
    if neg.size:
        k = int(neg[0]) + 1
        theta_end = pint.zero_of_Y(float(grid[k - 1]), float(grid[k]), Y0) if Yg[k] < 0 else float(grid[k])
        end = "turning"
    singular = pint.singular_ahead(direction)
    if singular is not None and end != "turning":
        raise ReducedDynamicsError(
            f"alpha(theta) vanishes at theta = {singular:.6f} rad before the motion ends: "
            "the constraint set is singular there"
        )
    if (theta_switch is not None and (theta_switch - theta0) * direction > 0
            and (theta_end - theta_switch) * direction >= 0):
        theta_end, end = float(theta_switch), "switch"
    if stop_at_touchdown:
        td = _touchdown_theta(robot, cs, grid, theta_end, direction)
        if td is not None:
            theta_end, end = td, "touchdown"
    return pint, theta_end, end


def _resolution(pint, theta0, theta_end):
    """max over the spline nodes within a step of [theta0, theta_end] of step x max(|2 beta / alpha|,
    |alpha_{i+1} - alpha_i| / min |alpha|), and the theta [rad] where it is largest."""
    th, al = pint.theta, pint.alpha
    h = float(th[1] - th[0])
    lo, hi = min(theta0, theta_end) - h, max(theta0, theta_end) + h
    sel = np.flatnonzero((th >= lo) & (th <= hi))
    if sel.size == 0:
        return 0.0, theta0
    sel = np.arange(max(int(sel[0]) - 1, 0), min(int(sel[-1]) + 2, th.size))
    a = h * np.abs(2 * pint.beta[sel] / al[sel])
    rel = np.abs(np.diff(al[sel])) / np.minimum(np.abs(al[sel][1:]), np.abs(al[sel][:-1]))
    both = np.maximum(a, np.concatenate([rel, [0.0]]) if rel.size else 0.0)
    k = int(np.argmax(both))
    return float(both[k]), float(th[sel][k])


@functools.lru_cache(maxsize=8)
def _gauss(k: int):
    """Gauss-Legendre nodes and weights on [-1, 1] (cached; read-only)."""
    x, w = np.polynomial.legendre.leggauss(k)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


class _PhiQuadrature(NamedTuple):
    """The samples' phi grid and its composite 8-point Gauss-Legendre rule, with cos and sin at the
    samples and nodes (functions of the sample count only: cached, read-only)."""

    one_minus_cos: NDArray[np.float64]  # 1 - cos(phi) at the samples (k,)
    half: NDArray[np.float64]  # half widths of the k - 1 sub-intervals
    weights: NDArray[np.float64]  # (8,)
    node_one_minus_cos: NDArray[np.float64]  # 1 - cos(phi) at the nodes (k - 1, 8)
    node_sin: NDArray[np.float64]  # sin(phi) at the nodes


@functools.lru_cache(maxsize=8)
def _phi_quadrature(samples: int) -> _PhiQuadrature:
    ph = np.linspace(0.0, math.pi, samples)
    xs, ws = _gauss(8)
    mid = (ph[1:] + ph[:-1]) / 2
    half = (ph[1:] - ph[:-1]) / 2
    nodes = mid[:, None] + half[:, None] * xs[None, :]
    out = _PhiQuadrature(1 - np.cos(ph), half, ws, 1 - np.cos(nodes), np.sin(nodes))
    for a in out:
        a.setflags(write=False)
    return out


def _dt_dphi(pint, theta0, span, q: _PhiQuadrature, Y0, Y_floor):
    """dt/dphi = |dtheta/dphi| / sqrt(Y(theta(phi))) at the quadrature's nodes, with Y kept above
    ``Y_floor(theta)``: near a rest end Y is tiny and the splines' O(step^4) error could make it negative."""
    th = theta0 + span * q.node_one_minus_cos / 2  # theta(phi)
    dth_dphi = span * q.node_sin / 2
    Y = np.maximum(pint.Y(th, Y0), Y_floor(th))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.abs(dth_dphi) / np.sqrt(Y)
    return np.where(np.abs(dth_dphi) > 0, r, 0.0)


def _rest_floor(pint, theta0, theta_end, Y0, end):
    """Half the linear law Y ~ |b| |theta - theta_e| at each rest end (b = -2 gamma / alpha = dY/dtheta
    where Y = 0), as a lower bound for Y near those ends."""
    b = -2 * pint.gamma / pint.alpha
    ends = []
    if Y0 == 0:
        ends.append(theta0)
    if end == "turning":
        ends.append(theta_end)
    slopes = [abs(float(np.interp(e, pint.theta, b))) for e in ends]

    near = 0.05 * abs(theta_end - theta0)

    def floor(th):
        out = np.full(np.shape(th), 1e-300)
        for e, k in zip(ends, slopes):
            d = np.abs(th - e)
            out = np.where(d < near, np.maximum(out, 0.5 * k * d), out)
        return out

    return floor


def _touchdown_theta(robot, cs, grid, theta_end, direction):
    """First theta (in the direction of motion) where the swing foot comes down to y = 0."""
    sel = grid[(grid - theta_end) * direction <= 0]
    if sel.size < 3:
        return None
    y = robot.swing_foot(cs.q(sel))[:, 1]
    # skip the start if the foot begins on the ground: look for a crossing from above to below
    above = y > 1e-9
    for k in range(1, len(sel)):
        if above[k - 1] and y[k] <= 0:
            from scipy.optimize import brentq  # here: scipy.optimize costs 0.35 s to import

            f = lambda t: float(robot.swing_foot(cs.q(t))[1])  # noqa: E731
            return float(brentq(f, sel[k - 1], sel[k])) if y[k] < 0 else float(sel[k])
    return None
