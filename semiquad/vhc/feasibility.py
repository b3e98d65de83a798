"""Feasibility checks along a motion (thesis sections 2.3, 4.2.2): one line per check, where and by how much.

Checks on a :class:`~semiquad.vhc.profile.MotionProfile`: the stance foot stays on the ground (Fy > 0) and
inside the friction cone |Fx| <= mu Fy, the swing foot stays above the ground (to a tolerance, since
it starts and ends on it), joint ranges, joint speed and torque limits from the robot file. Gait
checks add the configuration jump at each switching surface, and at each step's end the swing foot's
touchdown velocity and its height (the step must end with the foot on the ground).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.model.params import Limits
from semiquad.vhc.profile import MotionProfile

LAND_TOL = 2e-3  # [m] a step's last segment that ends with the swing foot this close to the ground has landed


@dataclass(frozen=True)
class Check:
    """One check. ``margin`` > 0 means satisfied by that much (in ``unit``); < 0 violated by that much."""

    name: str
    ok: bool
    margin: float
    unit: str
    message: str
    t: float | None = None
    theta: float | None = None
    where: str = ""

    def line(self) -> str:
        mark = "OK  " if self.ok else "FAIL"
        return f"[{mark}] {self.where + ': ' if self.where else ''}{self.name}: {self.message}"


@dataclass(frozen=True)
class FeasibilityReport:
    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if not c.ok)

    def text(self) -> str:
        return "\n".join(c.line() for c in self.checks)

    def __add__(self, other: FeasibilityReport) -> FeasibilityReport:
        return FeasibilityReport(self.checks + other.checks)


def check_profile(
    p: MotionProfile, limits: Limits, *, mu: float = 0.6, ground_tol: float = 1e-3, where: str | None = None
) -> FeasibilityReport:
    """All single-set checks for a motion profile (see module docstring)."""
    where = p.name if where is None else where
    out: list[Check] = []
    t, th = p.t, p.theta

    def add(name, margin, unit, k, message):  # message(ok): the text before "at t = ..."
        margin = float(margin)
        ok = margin >= 0
        tk, thk = float(t[k]), float(th[k])
        out.append(Check(name, ok, margin, unit, f"{message(ok)} at t = {tk:.3f} s, theta = {thk:.4f} rad",
                         tk, thk, where))

    Fy = p.F[:, 1]
    k = int(Fy.argmin())
    f = float(Fy[k])
    add("contact", f, "N", k, lambda ok: f"min Fy = {f:.3f} N > 0" if ok else
        f"Fy = {f:.3f} N <= 0: the stance foot lifts off")
    ratio = p.friction_ratio
    k = int(ratio.argmax())
    r = float(ratio[k])
    add("friction", mu - r, "", k, lambda ok: f"max |Fx|/Fy = {r:.3f} <= mu = {mu:g}" if ok else
        f"|Fx|/Fy = {r:.3f} > mu = {mu:g} (by {r - mu:.3f}): the foot slides")
    y = p.swing_foot[:, 1]
    k = int(y.argmin())
    h = float(y[k])
    add("clearance", h + ground_tol, "m", k, lambda ok: f"swing foot min height {1e3 * h:.2f} mm" if ok else
        f"swing foot {1e3 * -h:.2f} mm below the ground (tolerance {1e3 * ground_tol:g} mm)")
    if limits.q_min is not None and limits.q_max is not None:
        lo, hi = limits.q_min, limits.q_max
        k, j, v = _least(np.minimum(p.q - lo, hi - p.q))
        qv = float(p.q[k, j])
        add("joint range", v, "rad", k, lambda ok: f"joints within range (closest: q{j + 1}, {v:.3f} rad inside)"
            if ok else f"q{j + 1} = {qv:.4f} rad outside [{lo[j]:g}, {hi[j]:g}] by {-v:.4f} rad")
    if limits.dq_max is not None:
        dq_max = limits.dq_max
        k, i, sv = _least(dq_max - np.abs(p.dq))
        s = abs(float(p.dq[k, i]))
        add("joint speed", sv, "rad/s", k, lambda ok: f"max |dq{i + 1}| = {s:.3f} <= {dq_max[i]:g} rad/s" if ok
            else f"|dq{i + 1}| = {s:.3f} rad/s over the limit {dq_max[i]:g} by {-sv:.3f}")
    if limits.tau_max is not None:
        tau_max = limits.tau_max
        k, c, tv = _least(tau_max - np.abs(p.tau))
        a = abs(float(p.tau[k, c]))
        add("torque", tv, "N m", k, lambda ok: f"max |tau{c + 2}| = {a:.3f} <= {tau_max[c]:g} N m" if ok
            else f"|tau{c + 2}| = {a:.3f} N m over the limit {tau_max[c]:g} by {-tv:.3f}")
    return FeasibilityReport(tuple(out))


def _least(m: NDArray[np.float64]) -> tuple[int, int, float]:
    """(sample k, column j, value) of the smallest entry of a (samples, columns) margin array."""
    k, j = divmod(int(m.argmin()), m.shape[1])
    return k, j, float(m[k, j])


def check_switch(jump: float, *, where: str, theta: float, t: float, tol: float = 5e-3) -> Check:
    """Configuration continuity at a switching surface: max |q_before - q_after| [rad] <= tol."""
    ok = jump <= tol
    msg = f"configuration jump {1e3 * jump:.2f} mrad" + ("" if ok else f" > {1e3 * tol:g} mrad")
    return Check("continuity at switch", ok, tol - jump, "rad", msg + f" at theta = {theta:.4f} rad", t, theta, where)


def check_landing_height(height: float, *, where: str, theta: float, t: float, tol: float = LAND_TOL) -> Check:
    """The swing foot's height [m] where a step's last segment ends: |height| <= tol (the step must end
    with the foot on the ground; a turning point above it is a missed landing, one below it went
    through the ground, which the clearance check reports too)."""
    h = float(height)
    ok = abs(h) <= tol
    msg = f"swing foot {1e3 * h:.2f} mm from the ground where the step ends" + (
        "" if ok else f" (expected within {1e3 * tol:g} mm: {'a missed landing' if h > 0 else 'below the ground'})")
    return Check("landing height", ok, tol - abs(h), "m", f"{msg} at t = {t:.3f} s, theta = {theta:.4f} rad",
                 t, theta, where)


def check_touchdown(velocity: npt.ArrayLike, *, where: str, theta: float, t: float, tol: float = 0.05,
                    step: str = "balanced") -> Check:
    """Swing foot velocity [m/s] at touchdown: |v| <= tol for a 'balanced' step (the thesis's impact
    model stops the motion there); a 'leap' lands with speed on purpose (the walk's impact map takes
    it), so its check passes and only reports the speed (margin 0)."""
    vx, vy = (float(v) for v in np.asarray(velocity, dtype=float))
    speed = float(np.hypot(vx, vy))
    if step == "leap":
        msg = f"touchdown velocity ({vx:.4f}, {vy:.4f}) m/s, |v| = {speed:.4f} (a leap: landing with speed is intended)"
        return Check("touchdown velocity", True, 0.0, "m/s", msg, t, theta, where)
    ok = speed <= tol
    msg = f"touchdown velocity ({vx:.4f}, {vy:.4f}) m/s, |v| = {speed:.4f}" + ("" if ok else f" > {tol:g} m/s")
    return Check("touchdown velocity", ok, tol - speed, "m/s", msg, t, theta, where)
