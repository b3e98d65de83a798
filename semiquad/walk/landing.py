"""A step's last segment aims its swing foot below the ground, so that it lands before the turning point.

The thesis's balanced steps land at the last segment's turning point, where the swing foot comes to
rest on the ground: the shipped gait's foot reaches the ground there to within 1 um (a grazing
touchdown). A foot that ends that segment a millimetre high, from sensor noise or a robot that is
not the model, rocks back up with the orbit and never lands (measured in MuJoCo: noise 3e-4 rad,
the hind foot turned 0.8-1.8 mm above the ground three times, docs/mujoco.md).

:class:`LandingAim` shifts the last segment's constraint over the second half of the segment's
theta range, on the chain's last joint (the swing knee, q_n: ``direction='knee'``) or on its last
two (the swing hip and knee, q_{n-1} and q_n: ``'vertical'``),

    q_n = phi_n(theta) + delta s(u)   (and q_{n-1} = phi_{n-1}(theta) + delta_prev s(u)),
    u = (theta - theta_a) / (theta_e - theta_a) clipped to [0, 1],   s(u) = 3 u^2 - 2 u^3,
    knee:     delta = -depth / (dh/dq_n)   at the turning point,
    vertical: J (delta_prev, delta) = (0, -depth),   J the swing foot's (x, h) Jacobian on q_{n-1}, q_n,

theta_a halfway from the segment's start to its turning point theta_e, h the swing foot's height:
to first order the foot ends ``depth`` below the ground (straight below where it turned, for
'vertical'), so it lands before the turning point with a small downward speed. The controller of
the segment is kept: it is fed the shifted coordinates (q - delta s, dq - delta s'(u) dtheta /
(theta_e - theta_a)), so it tracks the shifted constraint.

The knee aim also moves the foot along the ground, 1.6 mm forward for each mm down on C1m and
0.35 mm back on C2. In MuJoCo without noise a 1 mm knee aim landed the hind-stance steps (C2)
2.7 mm long, the vertical one 0.9 mm. With noise 1e-3 rad, the delay and the state estimator a
1 mm aim walked 20 steps on 4 of 6 seeds (knee) and 9 of 12 (vertical). Without the estimator at
noise 3e-4 the vertical aim failed where the knee aim walks (docs/mujoco.md, "Sensor noise").

The vertical aim is first order only. On C2 the two joints are nearly aligned (34 mrad of knee
and 19 of hip per mm), and its 1 mm lands 0.985 mm down and 0.05 mm sideways (C1m: 0.996 mm and
7 um).

Units: angles [rad], lengths [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import WalkError
from semiquad.vhc.gait import SegmentResult

AimDirection = Literal["knee", "vertical"]


def smoothstep(u: float) -> tuple[float, float]:
    """(s(u), ds/du) of s(u) = 3 u^2 - 2 u^3 on u clipped to [0, 1] (0 and 1 outside it, slope 0)."""
    if u <= 0.0:
        return 0.0, 0.0
    if u >= 1.0:
        return 1.0, 0.0
    return u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u)


#: A landing aim cannot be built (bad depth, a segment that does not move). (the WalkError stage's
#: class itself)
LandingError = WalkError


@dataclass(frozen=True)
class LandingAim:
    """The shift of the chain's last two joints over [theta_a, theta_e] (module doc): delta [rad] of
    q_n, delta_prev [rad] of q_{n-1}."""

    theta_a: float
    theta_e: float
    delta: float
    delta_prev: float = 0.0

    def ramp(self, theta: float, dtheta: float) -> tuple[float, float]:
        """(s(u), d/dt of it [1/s]) at (theta [rad], dtheta [rad/s]): the fraction of the shift taken."""
        w = self.theta_e - self.theta_a
        v, dv = smoothstep((theta - self.theta_a) / w)
        return v, dv * dtheta / w

    def offset(self, theta: float, dtheta: float) -> tuple[float, float]:
        """(delta s(u), d/dt of it) of q_n at (theta [rad], dtheta [rad/s]); q_{n-1}'s are the same
        with delta_prev."""
        v, rate = self.ramp(theta, dtheta)
        return self.delta * v, self.delta * rate

    def shift(
        self, q: npt.ArrayLike, dq: npt.ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The coordinates the segment's controller is fed: (q, dq) (n,) with the shift taken off
        q_{n-1} and q_n."""
        q = np.array(q, dtype=float)
        dq = np.array(dq, dtype=float)
        v, rate = self.ramp(float(q[0]), float(dq[0]))
        q[-1] -= self.delta * v
        dq[-1] -= self.delta * rate
        if self.delta_prev:
            q[-2] -= self.delta_prev * v
            dq[-2] -= self.delta_prev * rate
        return q, dq


def landing_aim(segment: SegmentResult, depth: float, direction: AimDirection = "knee") -> LandingAim:
    """The aim of a step's last segment: its swing foot ``depth`` [m] below the ground at the turning
    point, by the knee or straight down (module doc).

    Raises:
        LandingError: depth not in (0, 0.05] m, an unknown direction, a segment without a turning
            point, or a swing foot whose height does not depend on q_n there (straight down: that the
            last two joints cannot move straight down).
    """
    if not (np.isfinite(depth) and 0 < depth <= 0.05):
        raise LandingError(f"depth: expected 0 < depth <= 0.05 m, found {depth!r}")
    if direction not in ("knee", "vertical"):
        raise LandingError(f"direction: expected 'knee' or 'vertical', found {direction!r}")
    sw = segment.swing
    if sw.end != "turning" or sw.theta_end == sw.theta0:
        raise LandingError(f"segment {segment.label}: expected a turning point, found the end {sw.end!r}")
    q_end = segment.profile.q[-1]
    J = segment.robot.joint_jacobians(q_end)[-1]  # (x, h) of the swing foot
    th0, the = float(sw.theta0), float(sw.theta_end)
    if direction == "vertical":
        J2 = J[:, -2:]
        if abs(float(np.linalg.det(J2))) < 1e-9:
            raise LandingError(f"segment {segment.label}: the swing foot cannot move straight down with "
                               f"q_(n-1) and q_n (det J = {float(np.linalg.det(J2)):.3g} m^2)")
        prev, last = np.linalg.solve(J2, np.array([0.0, -float(depth)])).tolist()
        return LandingAim(theta_a=0.5 * (th0 + the), theta_e=the, delta=last, delta_prev=prev)
    dh = float(J[1, -1])
    if abs(dh) < 1e-6:
        raise LandingError(f"segment {segment.label}: the swing foot's height does not move with q_n "
                           f"(dh/dq_n = {dh:.3g} m/rad)")
    return LandingAim(theta_a=0.5 * (th0 + the), theta_e=the, delta=-float(depth) / dh)
