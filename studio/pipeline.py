"""The recompute pipeline: the fast part on every edit, the background part after it.

Fast (:func:`compute_fast`): constraints, every segment's reduced motion, forces and torques,
feasibility (:func:`semiquad.gait.compute_gait`), then alpha, beta, gamma on a theta grid and the
equilibria of each set (eq. 35). Background (:func:`compute_neighbours`): the neighbouring closed
orbits of the phase portrait. Both raise only :class:`~semiquad.errors.SemiQuadError`; the studio
shows the message as the diagnosis.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from semiquad.errors import SemiQuadError
from semiquad.gait import GaitResult, compute_gait
from semiquad.portrait import Orbit, orbit_family
from semiquad.reduced import Equilibrium, abg, equilibria
from semiquad.robot import Robot
from studio.design import Design

NEIGHBOURS = 4  # neighbouring orbits per set in the phase portrait
NEIGHBOUR_SPACING = 0.006  # [rad] between neighbouring starts


@dataclass(frozen=True)
class FastResult:
    """Everything the plots and the robot need after one edit (see the module docstring)."""

    revision: int
    design: Design
    gait: GaitResult = field(repr=False)
    theta: NDArray[np.float64] = field(repr=False)  # the front step's theta grid (k,)
    abg: dict[str, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = field(repr=False)
    equilibria: dict[str, list[Equilibrium]] = field(repr=False)
    elapsed: float = 0.0  # [s]


def front_sets(result: GaitResult) -> list[str]:
    """Names of the sets the front step runs, in order (the portrait's curves)."""
    out: list[str] = []
    for s in result.segments:
        if not s.segment.mirrored and s.segment.set not in out:
            out.append(s.segment.set)
    return out or [result.segments[0].segment.set]


def theta_range(result: GaitResult, pad: float = 0.03) -> tuple[float, float]:
    """The front step's theta range, padded [rad]."""
    segs = [s for s in result.segments if not s.segment.mirrored] or list(result.segments)
    lo = min(float(np.min(s.swing.theta)) for s in segs)
    hi = max(float(np.max(s.swing.theta)) for s in segs)
    return lo - pad, hi + pad


def compute_fast(robot: Robot, design: Design, revision: int, *, grid: int = 241) -> FastResult:
    """The fast part of a recompute (raises SemiQuadError with a diagnosis)."""
    tic = time.perf_counter()
    gait = design.to_gait()
    result = compute_gait(robot, gait)
    lo, hi = theta_range(result)
    th = np.linspace(lo, hi, grid)
    coeffs = {}
    eqs = {}
    for name in front_sets(result):
        cs = gait.sets[name]
        a, b, g = abg(robot, cs, th)
        coeffs[name] = (np.asarray(a), np.asarray(b), np.asarray(g))
        eqs[name] = equilibria(robot, cs, lo, hi, points=121)
    return FastResult(revision, design, result, th, coeffs, eqs, time.perf_counter() - tic)


def set_start(result: GaitResult, name: str) -> float:
    """Where the front step starts running set ``name`` [rad]."""
    for s in result.segments:
        if s.segment.set == name and not s.segment.mirrored:
            return float(s.swing.theta0)
    return float(result.segments[0].swing.theta0)


def neighbour_starts(result: GaitResult, name: str) -> NDArray[np.float64]:
    """Starts from rest of the neighbouring orbits of set ``name``: around its start, both sides."""
    th0 = set_start(result, name)
    k = np.arange(1, NEIGHBOURS // 2 + 1) * NEIGHBOUR_SPACING
    return np.sort(np.r_[th0 - k, th0 + k])


def compute_neighbours(robot: Robot, fast: FastResult, cancelled=lambda: False) -> dict[str, list[Orbit]]:
    """Neighbouring closed orbits of each front-step set; stops early (returns what it has) when
    ``cancelled()`` turns true."""
    out: dict[str, list[Orbit]] = {}
    for name in front_sets(fast.gait):
        orbits: list[Orbit] = []
        for th0 in neighbour_starts(fast.gait, name):
            if cancelled():
                return out
            orbits += orbit_family(robot, fast.gait.gait.sets[name], [float(th0)], samples=81)
        out[name] = orbits
    return out


__all__ = ["FastResult", "SemiQuadError", "compute_fast", "compute_neighbours", "front_sets", "theta_range"]
