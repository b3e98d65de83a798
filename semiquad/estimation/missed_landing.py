"""A swing foot that turns back just above the ground: the miss is seen, and the foot reaches down.

The thesis's steps land at the last segment's turning point with the foot at rest on the ground
(:mod:`semiquad.walk.landing`). A foot that turns a fraction of a millimetre high rocks back with
the orbit, about 2 s, and comes again; one that misses three times ends the walk ('fell': no
touchdown within the step's time). In MuJoCo with sensor noise that happened (docs/mujoco.md,
"Sensor noise"); the segment's transverse controller cannot correct so late (its
gain on q_n is 0.1-9 N m/rad: y settles in about 0.2 s).

:class:`MissedLanding` watches the end of a step's last segment and counts the misses; at the
REACH_AFTER-th it starts a :class:`LandingReach`: the last joint is shifted so that the foot goes
to REACH_BELOW under the stance foot's level, with a stiff servo of its own on that output.

Heights are the chain's kinematics at the measured pose, from the stance foot (the chain's
origin): the controller does not know the ground under the swing foot. On a spot lower than the
stance foot by d the reach goes only REACH_BELOW - d below it.

Units: t [s], angles [rad], lengths [m], speeds [m/s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.control.transverse import feedback_transform
from semiquad.errors import EstimationError
from semiquad.vhc.gait import SegmentResult
from semiquad.vhc.orbit import Orbit
from semiquad.walk.landing import smoothstep

REACH_AFTER = 2  # the approach after this many misses reaches: the first retry is the orbit's own
REACH_NEAR = 0.005  # [m]: a foot that turns back closer than this to the stance foot's level has missed
REACH_BELOW = 2e-3  # [m]: the reach aims this far below that level (1 mm: a 0.5 mm low spot was touched at < 1 N)
REACH_TIME = 0.03  # [s]: and takes this long
REACH_OMEGA = 60.0  # [rad/s]: its servo, critically damped
APPROACH_SPEED = 1e-3  # [m/s]: a swing foot that moves down faster than this approaches the ground
TOUCH_RISE = 5e-4  # [m]: a foot that touched has left the ground again once this much higher
WATCH_EVERY = 4  # the foot is looked at every 4th control sample (4 ms at 1 kHz; it turns over ~50 ms)
MISS_GAP = 0.5  # [s]: a second miss counts only this long after the first (the orbit rocks back in ~2 s;
#                 the measured foot speed's noise, ~2 mm/s at noise 3e-4, could restart an approach at once)


#: Bad settings of a miss watch or a reach. (the EstimationError stage's class itself)
MissedLandingError = EstimationError


@dataclass(frozen=True)
class LandingReach:
    """The swing foot's reach for the ground after missed landings (module doc).

    From time t0 [s] the chain's last joint is shifted by delta s(u) [rad], u = (t - t0) / duration
    clipped to [0, 1] (:func:`~semiquad.walk.landing.smoothstep`), then held. Its output y_n (the error
    from the shifted constraint) gets a servo of its own on top of the segment's controller,
    y_n'' += -omega^2 y_n - 2 omega dy_n, through the input map of eq. (47): du = N^-1 e_n dv with
    ``column`` = N^-1 e_n (n-1,) [kg m^2] taken at t0.

    Raises:
        MissedLandingError: duration or omega not > 0, a delta or column that is not finite.
    """

    t0: float
    duration: float
    delta: float
    omega: float
    column: tuple[float, ...]

    def __post_init__(self) -> None:
        if not (self.duration > 0 and self.omega > 0):
            raise MissedLandingError(f"reach: expected duration > 0 s and omega > 0 rad/s, found "
                                     f"{self.duration!r} s and {self.omega!r} rad/s")
        if not (math.isfinite(self.delta) and all(math.isfinite(c) for c in self.column)):
            raise MissedLandingError(f"reach: expected a finite shift and servo column, found {self.delta!r} rad "
                                     f"and {self.column!r}")

    def offset(self, t: float) -> tuple[float, float]:
        """(delta s(u) [rad], d/dt of it [rad/s]) at time t [s]."""
        v, dv = smoothstep((t - self.t0) / self.duration)
        return self.delta * v, self.delta * dv / self.duration

    def servo(self, x_perp: npt.ArrayLike) -> NDArray[np.float64]:
        """The servo's torque (n-1,) [N m] from x_perp = (I, y, dy) (2n-1,) of the shifted coordinates."""
        x = np.asarray(x_perp, dtype=float)
        m = (x.shape[-1] - 1) // 2
        w = self.omega
        return np.asarray(self.column) * (-w * w * float(x[m]) - 2.0 * w * float(x[2 * m]))


class MissedLanding:
    """Watches the swing foot over the end of a step's last segment; reaches down after missed landings.

    Once theta is past ``start`` of the way from the segment's start to its turning point,
    :meth:`shift` follows the foot's vertical speed v (the chain's kinematics at the measured q, dq;
    every WATCH_EVERY-th call). A foot that approached (v < -APPROACH_SPEED) and stops (v >= 0)
    less than REACH_NEAR above the stance foot's level, without any contact force, has missed; a
    foot on the ground is landing (the touchdown needs 1 N) and is not watched while it touches. One
    that touched and rises again (TOUCH_RISE above where it last touched: a lightly loaded foot reads
    0 N on single samples) without the touchdown has missed too (a spot lower than the stance
    foot, touched at under 1 N at the turning point: with the return gain of
    :class:`~semiquad.walk.half_orbit_gain.HalfOrbitGain` the orbit brought it back to the same
    light touch, and a watch that stopped at the first touch never reached).
    At the REACH_AFTER-th miss (misses at least MISS_GAP apart) it reaches: from its height h to
    REACH_BELOW under that level, delta = -(h + REACH_BELOW) / (dh/dq_n) at that pose, over
    REACH_TIME. The foot lands where it turned instead of rocking back once more.

    Attributes:
        misses: the misses seen; reach: the reach once it started, else None; landing: the foot
        touched the ground and has not left it since (TOUCH_RISE).

    Raises:
        MissedLandingError: ``start`` not in [0, 1).
    """

    def __init__(self, segment: SegmentResult, orbit: Orbit, start: float = 0.75):
        if not (0.0 <= start < 1.0):
            raise MissedLandingError(f"start: expected a fraction in [0, 1), found {start!r}")
        sw = segment.swing
        self.robot, self.orbit = segment.robot, orbit
        self.theta_from = float(sw.theta0) + start * (float(sw.theta_end) - float(sw.theta0))
        self.sign = 1.0 if sw.theta_end > sw.theta0 else -1.0
        self.watching = False
        self.approached = False
        self.landing = False
        self.h_touch = 0.0  # [m]: the foot's height at the last look that touched
        self.misses = 0
        self.t_miss = -math.inf
        self.calls = 0
        self.reach: LandingReach | None = None

    def shift(
        self, t: float, q: npt.ArrayLike, dq: npt.ArrayLike, qa: npt.ArrayLike, dqa: npt.ArrayLike,
        touching: bool = False,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The coordinates the segment's controller is fed at time t [s]: (qa, dqa) (n,) [rad, rad/s]
        (possibly already shifted by a :class:`~semiquad.walk.landing.LandingAim`) with the reach
        taken off q_n. q, dq (n,): the measured chain, which is watched; ``touching``: the swing foot
        has a (small) contact force."""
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
        if touching:  # on the ground: the touchdown's force ends the segment, or it rises again and missed
            self.landing = True
            self.h_touch = float(self.robot.joint_positions(q)[-1, 1])
            return None
        h: float | None = None  # the foot's height, computed once where it is needed
        if self.landing:  # touched: a miss only once the foot has clearly left (a light contact reads 0 N at times)
            h = float(self.robot.joint_positions(q)[-1, 1])
            if h < self.h_touch + TOUCH_RISE:
                return None
            self.landing = False
        if not self.watching:
            if self.sign * (q[0] - self.theta_from) < 0:
                return None
            self.watching = True
        J = self.robot.joint_jacobians(q)[-1]
        v = float(J[1] @ dq)
        if v < -APPROACH_SPEED:
            self.approached = True
        if not self.approached or v < 0 or t - self.t_miss < MISS_GAP:
            return None
        self.approached = False
        if h is None:
            h = float(self.robot.joint_positions(q)[-1, 1])
        if h >= REACH_NEAR:
            return None
        self.misses += 1
        self.t_miss = t
        dh = float(J[1, -1])
        if self.misses < REACH_AFTER or abs(dh) < 1e-6:
            return None
        N = feedback_transform(self.orbit.robot, self.orbit.cs, q, dq).N
        column = np.linalg.solve(N, np.eye(len(N))[:, -1])
        return LandingReach(t0=t, duration=REACH_TIME, delta=-(max(h, 0.0) + REACH_BELOW) / dh,
                            omega=REACH_OMEGA, column=tuple(column.tolist()))
