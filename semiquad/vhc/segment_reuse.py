"""Reusing gait segments between calls of :func:`~semiquad.vhc.gait.compute_gait` (section 4.2.3).

Two kinds of reuse, both exact up to the round-off of the closed form (a test compares them with a
fresh computation):

* **Same inputs.** A segment's motion depends only on its model, its constraint set, its start
  (theta0, dtheta0), its switching surface and the sample count; an edit of one set leaves the
  segments of the others as they were. :class:`SegmentCache` keeps the last few by those inputs.
* **Mirror image run backwards.** On a front-back symmetric robot the hind step runs the mirrored
  sets on the same model (:func:`~semiquad.model.symmetry.hind_step_robot`, case 'mirror'). A
  mirrored segment that starts from rest at theta' = pi - theta_e, where a front segment of the same
  set that started from rest at theta_s came to rest (its turning point), is that segment mirrored
  and run backwards in time: eq. (12) is invariant under t -> -t, and the mirror maps every absolute
  angle a to pi - a (q -> pi e1 - q), so theta'(t) = pi - theta(T - t) and its turning point is
  pi - theta_s. :func:`mirrored_swing` and :func:`mirrored_profile` map the samples:

      theta' = pi - theta(T - t),  dtheta' = dtheta(T - t),  ddtheta' = -ddtheta(T - t),
      q' = pi e1 - q,  dq' = dq,  ddq' = -ddq,  tau' = -tau  (all at T - t),
      alpha' = alpha, beta' = -beta, gamma' = -gamma (eqs. 12-13; M(q') = M(q), G(q') = -G(q)),
      (Fx, Fy)' = (-Fx, Fy), swing foot and COM (-x, y), swing foot velocity (vx, -vy).

  The closed form samples theta uniformly in phi, theta = theta0 + span (1 - cos phi) / 2, which is
  symmetric under the reversal: the mapped samples are the ones a fresh computation takes.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Hashable
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from semiquad.vhc.constraints import ConstraintSet, mirror
from semiquad.vhc.profile import MotionProfile
from semiquad.vhc.reduced import HalfSwing
from semiquad.vhc.reduced.coefficients import Coefficients

_FLIP_X = np.array([-1.0, 1.0])
_FLIP_Y = np.array([1.0, -1.0])


class SegmentCache:
    """The last ``size`` segments' (half swing, unshifted profile) by their inputs, and mirrored sets.

    Give one to :func:`~semiquad.vhc.gait.compute_gait` (``cache=``) to reuse segments an edit does not
    touch and, on a front-back symmetric robot, the hind step's mirror images of the front step.
    Thread-safe; counters :attr:`hits`, :attr:`mirrored` and :attr:`misses` say what the last calls did
    (:meth:`count` adds to them under the cache's lock).
    """

    def __init__(self, size: int = 32):
        self.size = int(size)
        self._lock = threading.Lock()
        self._segments: OrderedDict[Hashable, tuple[HalfSwing, MotionProfile]] = OrderedDict()
        self._mirrors: OrderedDict[ConstraintSet, ConstraintSet] = OrderedDict()
        self.hits = 0
        self.mirrored = 0
        self.misses = 0

    def count(self, kind: Literal["hits", "mirrored", "misses"]) -> None:
        """Add one to the counter ``kind``: 'hits' (reused), 'mirrored' (mapped from the front step) or
        'misses' (solved)."""
        with self._lock:
            setattr(self, kind, getattr(self, kind) + 1)

    def get(self, key: Hashable) -> tuple[HalfSwing, MotionProfile] | None:
        with self._lock:
            v = self._segments.get(key)
            if v is not None:
                self._segments.move_to_end(key)
            return v

    def put(self, key: Hashable, value: tuple[HalfSwing, MotionProfile]) -> None:
        with self._lock:
            self._segments[key] = value
            self._segments.move_to_end(key)
            while len(self._segments) > self.size:
                self._segments.popitem(last=False)

    def mirror(self, cs: ConstraintSet) -> ConstraintSet:
        """:func:`~semiquad.vhc.constraints.mirror` of ``cs``, remembered (sets compare by content)."""
        with self._lock:
            m = self._mirrors.get(cs)
            if m is not None:
                self._mirrors.move_to_end(cs)
                return m
        m = mirror(cs)
        with self._lock:
            self._mirrors[cs] = m
            while len(self._mirrors) > self.size:
                self._mirrors.popitem(last=False)
        return m

    def clear(self) -> None:
        with self._lock:
            self._segments.clear()
            self._mirrors.clear()


def segment_key(params: NDArray[np.float64], cs: ConstraintSet, label: str, theta0: float, dtheta0: float,
                until: str, theta_switch: float | None, samples: int, search: float) -> Hashable:
    """Everything a segment's (half swing, profile) depends on: the model's parameter vector, the
    constraint set (by content), the profile's name, the start, the switching surface, the sampling."""
    return (params.tobytes(), cs.phase, cs.coeffs.shape, cs.coeffs.tobytes(), label, float(theta0),
            float(dtheta0), until, None if theta_switch is None else float(theta_switch), int(samples),
            float(search))


def mirrors_back(front: HalfSwing, theta0: float, dtheta0: float, until: str, search: float) -> bool:
    """Whether a mirrored segment of the same set starting at (theta0, dtheta0) with switching surface
    ``until`` is ``front`` mirrored and run backwards (see the module docstring): ``front`` went from
    rest to rest (its turning point) and the segment starts from rest at pi - front.theta_end."""
    return (until == "turning" and dtheta0 == 0.0 and front.dtheta0 == 0.0 and front.end == "turning"
            and abs(front.theta_end - front.theta0) < search
            and abs((math.pi - front.theta_end) - theta0) <= 1e-12)


def _rev(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.ascontiguousarray(a[::-1])


def mirrored_swing(front: HalfSwing) -> HalfSwing:
    """``front`` mirrored and run backwards in time (module docstring): from rest at
    pi - front.theta_end to rest at pi - front.theta0, same duration, same samples (k,)."""
    T = front.duration
    co = front.coefficients
    mco = None if co is None else Coefficients(_rev(co.alpha), -_rev(co.beta), -_rev(co.gamma))
    t = T - front.t[::-1]
    t[0] = 0.0
    return HalfSwing(math.pi - front.theta_end, 0.0, front.direction, math.pi - front.theta0, T, "turning",
                     t, math.pi - front.theta[::-1], _rev(front.dtheta), -_rev(front.ddtheta), mco)


def mirrored_profile(front: MotionProfile, swing: HalfSwing, name: str) -> MotionProfile:
    """The profile of :func:`mirrored_swing` from the (unshifted) profile of the front segment."""
    q = _rev(front.q)
    q = -q
    q[:, 0] += math.pi
    return MotionProfile(
        name=name, t=swing.t, theta=swing.theta, dtheta=swing.dtheta, ddtheta=swing.ddtheta,
        q=q, dq=_rev(front.dq), ddq=-_rev(front.ddq), tau=-_rev(front.tau),
        unactuated_residual=-_rev(front.unactuated_residual), F=_rev(front.F) * _FLIP_X,
        friction_ratio=_rev(front.friction_ratio), swing_foot=_rev(front.swing_foot) * _FLIP_X,
        swing_foot_velocity=_rev(front.swing_foot_velocity) * _FLIP_Y, com=_rev(front.com) * _FLIP_X,
    )


__all__ = ["SegmentCache", "mirrored_profile", "mirrored_swing", "mirrors_back", "segment_key"]
