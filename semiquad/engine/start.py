"""Where a MuJoCo walk starts: the gait's first state on the plant's robot.

Units: lengths [m], angles [rad], speeds [m/s, rad/s].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from semiquad.model.floating import floating_from_pinned
from semiquad.model.params import RobotParams
from semiquad.model.robot import Robot
from semiquad.walk.plan import WalkPlan


def start_state(
    plan: WalkPlan, params: RobotParams, clearance: float = 5e-4
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The gait's first state (pinned q, dq of its first segment) on the plant's robot ``params``,
    hind foot at the origin, the last joint q_n moved so that the swing (front) foot starts
    ``clearance`` [m] above the ground: the gait's pose has it on the ground (-5 um), where the
    first torques would push it into the ground (the own-model walk's first step is not held either)."""
    seg = plan.gait.segments[0]
    robot = plan.robot if params is plan.robot.params else Robot(params)
    q = np.array(seg.profile.q[0], dtype=float)
    for _ in range(20):
        y = float(robot.joint_positions(q)[-1, 1]) - clearance
        if abs(y) < 1e-10:
            break
        q[-1] -= y / float(robot.joint_jacobians(q)[-1, 1, -1])
    return floating_from_pinned(robot, q, seg.profile.dq[0])
