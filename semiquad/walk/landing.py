"""A step's last segment aims its swing foot below the ground, so that it lands before the turning point.

The thesis's balanced steps land at the last segment's turning point, where the swing foot comes to
rest on the ground: the shipped gait's foot reaches the ground there to within 1 um (a grazing
touchdown). A foot that ends that segment a millimetre high, from sensor noise or a robot that is
not the model, rocks back up with the orbit and never lands (measured in MuJoCo: noise 3e-4 rad,
the hind foot turned 0.8-1.8 mm above the ground three times, docs/mujoco.md).

:class:`LandingAim` shifts the last segment's constraint on the chain's last joint (the swing knee,
q_n) over the second half of the segment's theta range,

    q_n = phi_n(theta) + delta s(u),   u = (theta - theta_a) / (theta_e - theta_a) clipped to [0, 1],
    s(u) = 3 u^2 - 2 u^3,              delta = -depth / (dh/dq_n)  at the turning point,

theta_a halfway from the segment's start to its turning point theta_e, h the swing foot's height:
to first order the foot ends ``depth`` below the ground, so it lands before the turning point with a
small downward speed. The controller of the segment is kept: it is fed the shifted coordinates
(q_n - delta s, dq_n - delta s'(u) dtheta / (theta_e - theta_a)), so it tracks the shifted
constraint.

Units: angles [rad], lengths [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.control.transverse import feedback_transform
from semiquad.errors import SemiQuadError
from semiquad.vhc.gait import SegmentResult
from semiquad.vhc.orbit import Orbit


class LandingError(SemiQuadError, ValueError):
    """A landing aim cannot be built (bad depth, a segment that does not move)."""


@dataclass(frozen=True)
class LandingAim:
    """The shift of the chain's last joint over [theta_a, theta_e] (module doc); delta [rad]."""

    theta_a: float
    theta_e: float
    delta: float

    def offset(self, theta: float, dtheta: float) -> tuple[float, float]:
        """(delta s(u), d/dt of it) at (theta [rad], dtheta [rad/s])."""
        w = self.theta_e - self.theta_a
        u = (theta - self.theta_a) / w
        if u <= 0.0:
            return 0.0, 0.0
        if u >= 1.0:
            return self.delta, 0.0
        return self.delta * u * u * (3.0 - 2.0 * u), self.delta * 6.0 * u * (1.0 - u) * dtheta / w

    def shift(
        self, q: npt.ArrayLike, dq: npt.ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The coordinates the segment's controller is fed: (q, dq) (n,) with the shift taken off q_n."""
        q = np.array(q, dtype=float)
        dq = np.array(dq, dtype=float)
        d, dd = self.offset(float(q[0]), float(dq[0]))
        q[-1] -= d
        dq[-1] -= dd
        return q, dq


def landing_aim(segment: SegmentResult, depth: float) -> LandingAim:
    """The aim of a step's last segment: its swing foot ``depth`` [m] below the ground at the turning point.

    Raises:
        LandingError: depth not in (0, 0.05] m, a segment without a turning point, or a swing foot whose
            height does not depend on q_n there.
    """
    if not (np.isfinite(depth) and 0 < depth <= 0.05):
        raise LandingError(f"depth: expected 0 < depth <= 0.05 m, found {depth!r}")
    sw = segment.swing
    if sw.end != "turning" or sw.theta_end == sw.theta0:
        raise LandingError(f"segment {segment.label}: expected a turning point, found the end {sw.end!r}")
    q_end = segment.profile.q[-1]
    dh = float(segment.robot.joint_jacobians(q_end)[-1, 1, -1])
    if abs(dh) < 1e-6:
        raise LandingError(f"segment {segment.label}: the swing foot's height does not move with q_n "
                           f"(dh/dq_n = {dh:.3g} m/rad)")
    th0, the = float(sw.theta0), float(sw.theta_end)
    return LandingAim(theta_a=0.5 * (th0 + the), theta_e=the, delta=-float(depth) / dh)


@dataclass(frozen=True)
class LandingReach:
    """The swing knee's reach for the ground after missed landings (:class:`MissedLanding`).

    From time t0 [s] the chain's last joint is shifted by delta s(u) [rad], u = (t - t0) / duration
    clipped to [0, 1] (the smoothstep s of :class:`LandingAim`), then held. Its output y_n (the error
    from the shifted constraint) gets a servo of its own on top of the segment's controller,
    y_n'' += -omega^2 y_n - 2 omega dy_n, through the input map of eq. (47): du = N^-1 e_n dv with
    ``column`` = N^-1 e_n (n-1,) [1 / (kg m^2)] taken at t0. The segment's transverse controller
    alone tracks y in about 0.2 s (its gain on q_n is ~0.1-9 N m/rad), while the foot rises again
    from its turning point at ~0.6 m/s^2 and must come down within a few tens of ms."""

    t0: float
    duration: float
    delta: float
    omega: float
    column: tuple[float, ...]

    def offset(self, t: float) -> tuple[float, float]:
        """(delta s(u) [rad], d/dt of it [rad/s]) at time t [s]."""
        u = (t - self.t0) / self.duration
        if u <= 0.0:
            return 0.0, 0.0
        if u >= 1.0:
            return self.delta, 0.0
        return self.delta * u * u * (3.0 - 2.0 * u), self.delta * 6.0 * u * (1.0 - u) / self.duration

    def servo(self, x_perp: npt.ArrayLike) -> NDArray[np.float64]:
        """The servo's torque (n-1,) [N m] from x_perp = (I, y, dy) (2n-1,) of the shifted coordinates."""
        x = np.asarray(x_perp, dtype=float)
        m = (x.shape[-1] - 1) // 2
        w = self.omega
        return np.asarray(self.column) * (-w * w * float(x[m]) - 2.0 * w * float(x[2 * m]))


REACH_AFTER = 2  # the approach after this many misses reaches: the first retry is the orbit's own
REACH_NEAR = 0.005  # [m]: a swing foot that turns back closer than this to the ground has missed it
REACH_BELOW = 2e-3  # [m]: the reach aims this far below the ground (1 mm: a 0.5 mm low spot was touched at < 1 N)
REACH_TIME = 0.03  # [s]: and takes this long
REACH_OMEGA = 60.0  # [rad/s]: its servo, critically damped
APPROACH_SPEED = 1e-3  # [m/s]: a swing foot that moves down faster than this approaches the ground
WATCH_EVERY = 4  # the foot is looked at every 4th control sample (4 ms at 1 kHz; it turns over ~50 ms)


class MissedLanding:
    """Watches the swing foot over the end of a step's last segment; reaches down after missed landings.

    The thesis's steps land at the last segment's turning point with the foot at rest on the ground
    (:class:`LandingAim`). A foot that turns a fraction of a millimetre high rocks back with the
    orbit, about 2 s, and comes again: in MuJoCo with a one-sample delay most front-stance steps turn
    0.05 mm high once and land the second time, but some miss three times and the walk stops
    (docs/mujoco.md). Once theta is past ``start`` of the way from the segment's start to its turning
    point, :meth:`shift` follows the foot's vertical speed v (the chain's kinematics at the measured
    q, dq: the stance foot is the origin; every WATCH_EVERY-th call). A foot that approached the
    ground (v < -APPROACH_SPEED) and stops (v >= 0) less than REACH_NEAR above it, without contact,
    has missed; at the
    REACH_AFTER-th miss it reaches (:class:`LandingReach`) from its height h to REACH_BELOW under
    the ground, delta = -(h + REACH_BELOW) / (dh/dq_n) at that pose, over REACH_TIME: it lands
    where it turned instead of rocking back once more.

    Attributes:
        misses: the misses seen; reach: the reach once it started, else None.
    """

    def __init__(self, segment: SegmentResult, orbit: Orbit, start: float = 0.75):
        sw = segment.swing
        self.robot, self.orbit = segment.robot, orbit
        self.theta_from = float(sw.theta0) + start * (float(sw.theta_end) - float(sw.theta0))
        self.sign = 1.0 if sw.theta_end > sw.theta0 else -1.0
        self.watching = False
        self.approached = False
        self.misses = 0
        self.calls = 0
        self.reach: LandingReach | None = None

    def shift(
        self, t: float, q: npt.ArrayLike, dq: npt.ArrayLike, qa: npt.ArrayLike, dqa: npt.ArrayLike,
        touching: bool = False,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The coordinates the segment's controller is fed at time t [s]: (qa, dqa) (n,) [rad, rad/s]
        (the measured q, dq, possibly already shifted by a :class:`LandingAim`) with the reach taken
        off q_n; q, dq (n,): the measured chain, which :meth:`shift` watches; ``touching``: the swing
        foot has a (small) contact force: a foot that stops on the ground is landing, not missing."""
        if self.reach is None:
            self.calls += 1
            if self.calls % WATCH_EVERY:
                return np.asarray(qa, dtype=float), np.asarray(dqa, dtype=float)
            self.reach = self._watch(t, np.asarray(q, dtype=float), np.asarray(dq, dtype=float), touching)
            if self.reach is None:
                return np.asarray(qa, dtype=float), np.asarray(dqa, dtype=float)
        qa = np.array(qa, dtype=float)
        dqa = np.array(dqa, dtype=float)
        d, dd = self.reach.offset(t)
        qa[-1] -= d
        dqa[-1] -= dd
        return qa, dqa

    def _watch(
        self, t: float, q: NDArray[np.float64], dq: NDArray[np.float64], touching: bool
    ) -> LandingReach | None:
        if not self.watching:
            if self.sign * (q[0] - self.theta_from) < 0:
                return None
            self.watching = True
        J = self.robot.joint_jacobians(q)[-1]
        v = float(J[1] @ dq)
        if v < -APPROACH_SPEED:
            self.approached = True
        if not self.approached or v < 0 or touching:
            return None
        self.approached = False
        h = float(self.robot.joint_positions(q)[-1, 1])
        if h >= REACH_NEAR:
            return None
        self.misses += 1
        dh = float(J[1, -1])
        if self.misses < REACH_AFTER or abs(dh) < 1e-6:
            return None
        N = feedback_transform(self.orbit.robot, self.orbit.cs, q, dq).N
        column = np.linalg.solve(N, np.eye(len(N))[:, -1])
        return LandingReach(t0=t, duration=REACH_TIME, delta=-(max(h, 0.0) + REACH_BELOW) / dh,
                            omega=REACH_OMEGA, column=tuple(column.tolist()))
