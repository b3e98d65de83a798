"""Front-back symmetry and the hind step's model (thesis section 4.2.3).

The hind step mirrors the front step: in the mirrored picture every absolute angle a becomes pi - a
(:func:`semiquad.vhc.constraints.mirror`), and the stance is the front foot. Those mirrored coordinates
number the chain from the front foot: link 1 is the front shin, link n the hind shin. The mirror image
is the same robot only when it is symmetric front to back (identical legs, platform COM midway between
the hips); otherwise the hind step must use the chain renumbered from the front foot
(:func:`reversed_params`): links in reverse order, each COM distance measured from its new first joint.
"""

from __future__ import annotations

import dataclasses
import weakref
from typing import Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.model.params import Limits, RobotParams
from semiquad.model.robot import Robot


def reversed_params(params: RobotParams) -> RobotParams:
    """The same robot as a chain numbered from its last link (the front foot).

    Link j of the new chain is link n+1-j of the old one; its COM lies at l - c from its new first
    joint. The file convention (``s``, ``s_from_end``) is kept per new link position, so that a
    symmetric robot gives back exactly its own parameters. Rotor j (joint j+1) is old rotor n+1-j.
    """
    c_new = (params.l - params.com_distance)[::-1]
    sfe = params.s_from_end
    s_new = np.where(np.array(sfe), params.l[::-1] - c_new, c_new)
    # new joint j >= 2 is old joint n+2-j with its sign flipped (see reversed_coordinates); the ankle
    # angle q1 is measured on another link, so its range is kept as given.
    lim = params.limits
    q_min = q_max = None
    if lim.q_min is not None and lim.q_max is not None:
        q_min = frozen_array(np.r_[lim.q_min[0], -lim.q_max[1:][::-1]])
        q_max = frozen_array(np.r_[lim.q_max[0], -lim.q_min[1:][::-1]])
    limits = Limits(
        q_min=q_min,
        q_max=q_max,
        dq_max=None if lim.dq_max is None else frozen_array(np.r_[lim.dq_max[0], lim.dq_max[1:][::-1]]),
        tau_max=None if lim.tau_max is None else frozen_array(lim.tau_max[::-1]),
    )
    return dataclasses.replace(
        params,
        name=params.name + " (from the front foot)",
        l=frozen_array(params.l[::-1]),
        s=frozen_array(s_new),
        m=frozen_array(params.m[::-1]),
        Iy=frozen_array(params.Iy[::-1]),
        Ia=frozen_array(params.Ia[::-1]),
        limits=limits,
    )


def frozen_array(a) -> NDArray[np.float64]:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def is_front_back_symmetric(params: RobotParams, *, rtol: float = 1e-9) -> bool:
    """Whether the chain renumbered from the front foot has the same physical parameters."""
    return bool(np.allclose(reversed_params(params).vector(), params.vector(), rtol=rtol, atol=1e-12))


#: each robot's hind-step model, remembered while the robot lives (a gait computes it on every call)
_HIND: weakref.WeakKeyDictionary[Robot, tuple[RobotParams, Robot | None]] = weakref.WeakKeyDictionary()


def hind_step_robot(robot: Robot) -> tuple[Robot, Literal["mirror", "reversed"]]:
    """The model for the hind step and which case applies.

    'mirror': the robot is symmetric front to back, so the mirrored constraints run on the same model.
    'reversed': it is not, so they run on the chain renumbered from the front foot.
    """
    known = _HIND.get(robot)
    if known is None or known[0] is not robot.params:
        hind = None if is_front_back_symmetric(robot.params) else Robot(reversed_params(robot.params))
        known = _HIND[robot] = (robot.params, hind)  # None: the robot itself (a value must not hold its key)
    return (robot, "mirror") if known[1] is None else (known[1], "reversed")


def reversed_coordinates(q: npt.ArrayLike) -> NDArray[np.float64]:
    """The same pose in the renumbered chain's coordinates (not mirrored): shape (..., n).

    Old link k runs from P_{k-1} to P_k at absolute angle a_k; in the new chain it is traversed from
    P_k, at a_k + pi. Hence q'_1 = a_n + pi and q'_j = -q_{n+2-j} for j >= 2.
    """
    q = np.asarray(q, dtype=float)
    a_n = q[..., 0] - np.sum(q[..., 1:], axis=-1)
    out = np.empty_like(q)
    out[..., 0] = a_n + np.pi
    out[..., 1:] = -q[..., 1:][..., ::-1]
    return out
