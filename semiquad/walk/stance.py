"""The stance chain of a walk: which foot is pinned, and the pinned coordinates from it (eq. 29).

With the hind foot as stance the chain is the pinned model's own; with the front foot it is
renumbered from that foot (:func:`semiquad.model.symmetry.reversed_coordinates`, q'_1 = a_n + pi,
q'_j = -q_{n+2-j}), and the stance chain's torques map back as u_k = -u'_{n-k} (the same joints, the
opposite sense).

Units: angles [rad], lengths [m], torques [N m].
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.model.floating import floating_from_pinned, pinned_from_floating
from semiquad.model.robot import Robot
from semiquad.model.symmetry import reversed_coordinates

Stance = Literal["hind", "front"]


def reversed_velocity(dq: NDArray[np.float64]) -> NDArray[np.float64]:
    """The velocity part of :func:`reversed_coordinates` (it is affine: its constant pi dropped)."""
    out = reversed_coordinates(dq)
    out[..., 0] -= np.pi
    return out


def stance_coordinates(
    X: npt.ArrayLike, dX: npt.ArrayLike, stance: Stance
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pinned (q, dq), each (n,), of the chain from the stance foot (eq. 29; renumbered for 'front')."""
    q, dq = pinned_from_floating(X, dX)
    if stance == "front":
        return reversed_coordinates(q), reversed_velocity(dq)
    return q, dq


def on_branch(q: npt.ArrayLike, theta_ref: float) -> NDArray[np.float64]:
    """q with q_1 = theta moved by a multiple of 2 pi next to ``theta_ref`` (an orbit's theta0)."""
    q = np.array(q, dtype=float)
    q[..., 0] = theta_ref + np.angle(np.exp(1j * (q[..., 0] - theta_ref)))
    return q


def joint_torques(u_stance: NDArray[np.float64], stance: Stance) -> NDArray[np.float64]:
    """Torques on the hip and knee joints qh1..qh(n-1) from the stance chain's torques (n-1,) [N m]."""
    return -u_stance[::-1] if stance == "front" else u_stance


def swing_point(stance: Stance, n: int) -> int:
    """Index of the swing foot among the joint points P_0..P_n."""
    return n if stance == "hind" else 0


def pose_from_stance(
    robot: Robot, qs: NDArray[np.float64], stance: Stance, foot: NDArray[np.float64]
) -> NDArray[np.float64]:
    """X (n+2,) of the stance chain's pinned q (n,) with the stance foot at ``foot`` (2,) [m]."""
    if stance == "hind":
        return floating_from_pinned(robot, qs, foot=foot)
    qh = reversed_coordinates(qs)  # an involution: back to the chain from the hind foot
    P = robot.joint_positions(qh)
    return floating_from_pinned(robot, qh, foot=foot - (P[-1] - P[0]))


def stance_floats(X: list[float], dX: list[float], stance: Stance, theta0: float) -> tuple[list[float], list[float]]:
    """:func:`semiquad.walk.stance.stance_coordinates` of one state X, dX (7,) then
    :func:`~semiquad.walk.stance.on_branch` (q_1 moved by turns next to ``theta0``): pinned q, dq (5,)
    [rad, rad/s] in plain floats, the same arithmetic as numpy's bit for bit (a controller's hot path)."""
    pi = math.pi
    q = [X[2] + X[3] + X[4], X[3] - pi, X[4] - pi, X[5] - pi, X[6] - pi]  # eq. (29)
    dq = [dX[2] + dX[3] + dX[4], dX[3], dX[4], dX[5], dX[6]]
    if stance == "front":  # semiquad.model.symmetry.reversed_coordinates; its velocity drops the pi
        q = [q[0] - (q[1] + q[2] + q[3] + q[4]) + pi, -q[4], -q[3], -q[2], -q[1]]
        dq = [dq[0] - (dq[1] + dq[2] + dq[3] + dq[4]) + pi - pi, -dq[4], -dq[3], -dq[2], -dq[1]]
    d = q[0] - theta0
    q[0] = theta0 + float(np.arctan2(math.sin(d), math.cos(d)))  # numpy's angle(exp(i d)): its arctan2
    return q, dq
