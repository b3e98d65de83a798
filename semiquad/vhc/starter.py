"""A first constraint set for any robot: a standing pose, a small lean, a rocking orbit (section 4.2).

For a robot without a gait file the design starts from one linear constraint set of eq. (36) through
two poses taken from the robot:

* the standing pose q*: a folded chain (links in the first half of the chain's length point up, links
  in the second half down, a link across the middle horizontal: both feet on the ground for a
  symmetric walker), turned about the stance foot until the centre of mass is straight above it, so
  gamma(theta*) = 0 (an equilibrium of eq. 12); a 2-link chain stands straight up;
* the lean: theta0 = theta* - lean with phi0 = phi* - K lean.

The slope K = s d (d the direction of dG_1/dq_{2..n}, the joints that move the centre of mass most)
is chosen so that the linearised reduced dynamics at theta* oscillates with
omega^2 = gamma'(theta*) / alpha(theta*) = g / h, the simple pendulum of the centre of mass's height h
(gamma' = dG_1/dq Phi', alpha = e1' M Phi', Phi' = [1, K]). Started at rest at theta0, eq. (12) then
rocks between theta0 and about theta* + lean (:func:`semiquad.vhc.orbit.periodic_orbit`). A smaller
lean or another omega is tried where that orbit does not close. Units: rad, s.

Whether the mirrored step is offered: :func:`semiquad.model.symmetry.is_front_back_symmetric`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import ConstraintError
from semiquad.model.robot import Robot
from semiquad.model.symmetry import is_front_back_symmetric
from semiquad.vhc.constraints import ConstraintSet, linear_constraints
from semiquad.vhc.gait import Gait, Segment
from semiquad.vhc.reduced import ReducedDynamicsError, half_swing

#: omega^2 / (g / h) tried in turn, and how often the lean is halved
OMEGA_FACTORS = (1.0, 0.5, 2.0)
HALVINGS = 3


#: No rocking constraint set was found from the robot's standing pose. (the ConstraintError stage's
#: class itself)
StarterError = ConstraintError


@dataclass(frozen=True)
class StarterDesign:
    """The proposed start of a design.

    Attributes:
        gait: one set ``S1`` run from rest at theta0 to its turning point.
        pose: the standing pose q* (n,) [rad]; lean: theta* - theta0 [rad]; slope: K (n-1,).
        period: the rocking orbit's period T [s]; theta_turn: its other turning point [rad].
        mirrored_step: whether the robot is front-back symmetric (the mirrored step can be offered).
    """

    gait: Gait
    pose: NDArray[np.float64]
    lean: float
    slope: NDArray[np.float64]
    period: float
    theta_turn: float
    mirrored_step: bool


def absolute_to_joint(a: npt.ArrayLike) -> NDArray[np.float64]:
    """Absolute link angles a (n,) -> q (eq. 25: q1 = a1, q_k = a_{k-1} - a_k) [rad]."""
    a = np.asarray(a, dtype=float)
    return np.r_[a[0], a[:-1] - a[1:]]


def standing_pose(robot: Robot) -> NDArray[np.float64]:
    """The folded chain turned until its centre of mass is above the stance foot, q* (n,) [rad]."""
    l = robot.params.l
    if robot.n < 3:
        a = np.full(robot.n, math.pi / 2)
    else:
        cum = np.r_[0.0, np.cumsum(l)]
        half = 0.5 * cum[-1]
        tol = 1e-12 * cum[-1]
        a = np.where(cum[1:] <= half + tol, math.pi / 2, np.where(cum[:-1] >= half - tol, -math.pi / 2, 0.0))
    q = absolute_to_joint(a)
    c = robot.com(q)
    q[0] += math.pi / 2 - math.atan2(c[1], c[0])
    return q


def rocking_slope(robot: Robot, pose: npt.ArrayLike, omega2: float) -> NDArray[np.float64]:
    """K (n-1,) with gamma'(theta*) / alpha(theta*) = omega2 [1/s^2] at the pose (see the module docstring)."""
    q = np.asarray(pose, dtype=float)
    H = robot.gravity_jacobian(q)[0]
    M = robot.mass_matrix(q)[0]
    norm = float(np.linalg.norm(H[1:]))
    if norm == 0.0:
        raise StarterError("the actuated joints do not move the centre of mass at the standing pose (dG_1/dq = 0)")
    d = H[1:] / norm
    den = float(H[1:] @ d - omega2 * (M[1:] @ d))
    if den == 0.0:
        raise StarterError(f"no slope gives omega^2 = {omega2:.4g} 1/s^2 at the standing pose")
    return ((omega2 * M[0] - H[0]) / den) * d


def starter_design(
    robot: Robot, *, lean: float = 0.05, pose: npt.ArrayLike | None = None, name: str = "S1"
) -> StarterDesign:
    """Propose one rocking linear constraint set for ``robot`` (see the module docstring).

    Args:
        lean: theta* - theta0 [rad], > 0 (halved up to :data:`HALVINGS` times if no orbit closes).
        pose: the standing pose q* (n,) [rad] (default :func:`standing_pose`); its theta is kept.

    Raises:
        StarterError: no slope and lean give a closed rocking orbit.
    """
    if not (math.isfinite(lean) and lean > 0):
        raise StarterError(f"lean: expected an angle > 0 rad, found {lean!r}")
    q = standing_pose(robot) if pose is None else np.array(pose, dtype=float)
    if q.shape != (robot.n,) or not np.all(np.isfinite(q)):
        raise StarterError(f"pose: expected {robot.n} finite angles, found {q.tolist()}")
    h = max(float(robot.com(q)[1]), 1e-3)
    tried = []
    for k in range(HALVINGS + 1):
        e = lean / 2**k
        for f in OMEGA_FACTORS:
            try:
                K = rocking_slope(robot, q, f * robot.params.g / h)
                cs = linear_constraints(q[0] - e, q[1:] - K * e, q[0], q[1:], name=name)
                sw = half_swing(robot, cs, q[0] - e, 0.0, search=max(0.6, 4 * e))
            except (ReducedDynamicsError, StarterError) as err:
                tried.append(f"lean {e:.4g}, omega factor {f:g}: {err}")
                continue
            if sw.end == "turning":
                return _design(robot, cs, q, e, K, sw.period, sw.theta_end, name)
            tried.append(f"lean {e:.4g}, omega factor {f:g}: the swing ends by {sw.end!r}")
    raise StarterError(f"{robot.params.name}: no rocking constraint set from the standing pose "
                       f"{np.round(q, 4).tolist()}"
                       f" (tried: {'; '.join(tried[:4])})")


def _design(robot: Robot, cs: ConstraintSet, q, lean, K, period, theta_turn, name) -> StarterDesign:
    sym = is_front_back_symmetric(robot.params)
    notes = (f"Starter design for {robot.params.name}: standing pose q* = {np.round(q, 6).tolist()} rad, lean "
             f"{lean:.4g} rad, rocking period {period:.4g} s. Front-back symmetric: {'yes' if sym else 'no'} "
             f"(the mirrored step is {'offered' if sym else 'not offered'}).")
    gait = Gait(sets={name: cs}, segments=(Segment(name, start_theta=float(q[0] - lean)),),
                name=f"{robot.params.name} starter", notes=notes)
    return StarterDesign(gait, q, float(lean), np.asarray(K, dtype=float), float(period), float(theta_turn), sym)


def starter_gait(robot: Robot, **kwargs) -> Gait:
    """:func:`starter_design`'s gait (keyword arguments as there)."""
    return starter_design(robot, **kwargs).gait
