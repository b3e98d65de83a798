"""Motions for playback with their overlays: a walk or a closed-loop run as world joint points over time,
with the total centre of mass, the stance foot and the ground reaction at each sample.

The overlays are computed from the points alone, so that they follow the robot wherever it walks:
link k's centre of mass lies on the segment P_k P_{k+1} at c_k = s_k (or l_k - s_k when the file
gives it from the link's end) from P_k (eq. 26); the stance foot is the lower foot (the hind foot in
a tie); the ground reaction is the total external force on the robot, F = M (c'' + g e_y) (Newton's
law for the centre of mass; it equals the stance force in single support), with c'' by central
differences on the (uneven) samples and capped at :data:`F_CAP` times the weight for drawing (an
impact is an impulse, not a force). :func:`measured_track` takes an engine's measured contact
forces instead (MuJoCo's), drawn at the feet's centre of pressure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from semiquad.model.params import RobotParams

F_CAP = 3.0  # [-] drawn force at most 3 M g
TIE = 1e-3  # [m] feet at heights this close are both down (the hind foot is the stance foot then)


@dataclass(frozen=True)
class WalkTrack:
    """A motion for playback: world joint points (k, n+1, 2) at increasing times t (k,) [s], and per sample
    the total centre of mass (k, 2) [m], the stance foot (k, 2) [m] and the ground reaction (k, 2) [N]
    (zeros when the track was made without the robot's parameters)."""

    t: NDArray[np.float64]
    points: NDArray[np.float64]
    com: NDArray[np.float64] | None = None
    stance: NDArray[np.float64] | None = None
    force: NDArray[np.float64] | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0

    def _blend(self, t: float) -> tuple[int, float]:
        t = float(np.clip(t + self.t[0], self.t[0], self.t[-1]))
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        span = self.t[k + 1] - self.t[k]
        return k, 0.0 if span <= 0 else float((t - self.t[k]) / span)

    def points_at(self, t: float) -> NDArray[np.float64]:
        """The points at time t [s] from the track's start (linear between the uneven samples)."""
        k, f = self._blend(t)
        return (1 - f) * self.points[k] + f * self.points[k + 1]

    def overlays_at(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
        """(COM (2,), stance foot (2,), ground reaction (2,) [N]) at time t [s], None without overlays."""
        if self.com is None or self.stance is None or self.force is None:
            return None
        k, f = self._blend(t)
        j = k if f < 0.5 else k + 1  # the stance foot jumps at touchdown: never blend two feet
        com = (1 - f) * self.com[k] + f * self.com[k + 1]
        return com, self.stance[j], (1 - f) * self.force[k] + f * self.force[k + 1]


def centre_of_mass(params: RobotParams, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Total centre of mass (..., 2) [m] of world joint points (..., n+1, 2), eq. (26)."""
    P = np.asarray(points, dtype=float)
    l = np.asarray(params.l, dtype=float)
    c = np.where(np.asarray(params.s_from_end, dtype=bool), l - params.s, params.s)
    frac = (c / l)[:, None]
    coms = P[..., :-1, :] + frac * (P[..., 1:, :] - P[..., :-1, :])
    m = np.asarray(params.m, dtype=float)
    return np.einsum("k,...ki->...i", m, coms) / m.sum()


def capped(params: RobotParams, F: NDArray[np.float64]) -> NDArray[np.float64]:
    """Forces (k, 2) [N] scaled down to at most :data:`F_CAP` times the robot's weight, for drawing."""
    norm = np.linalg.norm(F, axis=1, keepdims=True)
    cap = F_CAP * float(np.sum(params.m)) * params.g
    return np.where(norm > cap, F * cap / np.maximum(norm, 1e-300), F)


def make_track(params: RobotParams, t: NDArray[np.float64], points: NDArray[np.float64]) -> WalkTrack:
    """A track with its overlays (see the module docstring); t (k,) increasing [s], points (k, n+1, 2)."""
    t = np.asarray(t, dtype=float)
    P = np.asarray(points, dtype=float)
    com = centre_of_mass(params, P)
    hind_down = P[:, 0, 1] <= P[:, -1, 1] + TIE  # both down: the hind foot
    stance = np.where(hind_down[:, None], P[:, 0, :], P[:, -1, :])
    M = float(np.sum(params.m))
    tu, first = np.unique(t, return_index=True)  # a phase change repeats its time: one sample of it
    acc = np.zeros_like(com)
    if len(tu) >= 3:
        a = np.gradient(np.gradient(com[first], tu, axis=0), tu, axis=0)
        acc = np.stack([np.interp(t, tu, a[:, i]) for i in range(2)], axis=-1)
    F = M * (acc + np.array([0.0, params.g]))
    return WalkTrack(t, P, com, stance, capped(params, F))


def measured_track(params: RobotParams, t: NDArray[np.float64], points: NDArray[np.float64],
                   F_hind: NDArray[np.float64], F_front: NDArray[np.float64]) -> WalkTrack:
    """A track whose ground reaction is measured (an engine's contact forces, (k, 2) each [N]) instead of
    derived from the COM: the force drawn is F_hind + F_front, at the feet's centre of pressure
    x = (Fy_h x_h + Fy_f x_f) / (Fy_h + Fy_f) (the hind foot alone, or the front foot alone, when only
    one carries load; the lower foot when neither carries 1 N)."""
    t = np.asarray(t, dtype=float)
    P = np.asarray(points, dtype=float)
    Fh, Ff = np.asarray(F_hind, dtype=float), np.asarray(F_front, dtype=float)
    h, f = P[:, 0, :], P[:, -1, :]
    wh, wf = np.maximum(Fh[:, 1], 0.0), np.maximum(Ff[:, 1], 0.0)
    total = wh + wf
    share = np.where(total > 1.0, wf / np.maximum(total, 1e-300), (f[:, 1] < h[:, 1]).astype(float))
    stance = (1 - share)[:, None] * h + share[:, None] * f
    return WalkTrack(t, P, centre_of_mass(params, P), stance, capped(params, Fh + Ff))
