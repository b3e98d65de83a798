"""The recompute pipeline: the fast part on every edit, the background part after it.

Fast (:func:`compute_fast`): constraints, every segment's reduced motion, forces and torques,
feasibility (:func:`semiquad.vhc.gait.compute_gait`), then alpha, beta, gamma on a theta grid and the
equilibria of each set (eq. 35). Background (:func:`compute_neighbours`): the neighbouring closed
orbits of the phase portrait. Both raise only :class:`~semiquad.errors.SemiQuadError`; the studio
shows the message as the diagnosis.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.vhc.gait import GaitResult, compute_gait
from semiquad.vhc.portrait import OrbitCurve, orbit_family
from semiquad.vhc.reduced import Equilibrium, coefficients
from semiquad.vhc.segment_reuse import SegmentCache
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


class PipelineError(SemiQuadError, RuntimeError):
    """A library result failed the studio's sanity checks (it is not shown)."""


def check_result(result: GaitResult) -> None:
    """Refuse results that cannot be drawn: non-finite samples, or sample times that disagree with
    the segment's duration (seen from ``half_swing`` when a segment starts moving just before its
    turning point)."""
    for i, s in enumerate(result.segments):
        p = s.profile
        span = float(p.t[-1] - p.t[0])
        if not (np.all(np.isfinite(p.t)) and np.all(np.isfinite(p.q)) and np.all(np.isfinite(p.F))):
            raise PipelineError(f"segment {i} ({s.label}): the motion has non-finite samples")
        if abs(span - s.swing.duration) > 1e-6 + 1e-3 * s.swing.duration:
            raise PipelineError(
                f"segment {i} ({s.label}): sample times span {span:.4g} s but the segment lasts "
                f"{s.swing.duration:.4g} s (the reduced-dynamics solution is inconsistent; it starts "
                f"{abs(s.swing.theta_end - s.swing.theta0):.2e} rad from its end)")


def compute_fast(robot: Robot, design: Design, revision: int, *, grid: int = 161, samples: int = 81,
                 cache: SegmentCache | None = None) -> FastResult:
    """The fast part of a recompute (raises SemiQuadError with a diagnosis); ``samples`` per segment
    (the time quadrature keeps its accuracy; 81 points are more than the plots show). With a
    ``cache``, segments an edit does not touch and mirrored ones are reused (:mod:`semiquad.vhc.segment_reuse`)."""
    tic = time.perf_counter()
    gait = design.to_gait()
    result = compute_gait(robot, gait, samples=samples, cache=cache)
    check_result(result)
    lo, hi = theta_range(result)
    th = np.linspace(lo, hi, grid)
    coeffs = {}
    eqs = {}
    for name in front_sets(result):
        cs = gait.sets[name]
        a, b, g = coefficients(robot, cs, th).unactuated
        coeffs[name] = (np.asarray(a), np.asarray(b), np.asarray(g))
        eqs[name] = grid_equilibria(th, coeffs[name][0], coeffs[name][2])
    return FastResult(revision, design, result, th, coeffs, eqs, time.perf_counter() - tic)


def grid_equilibria(theta: NDArray[np.float64], alpha: NDArray[np.float64],
                    gamma: NDArray[np.float64]) -> list[Equilibrium]:
    """Zeros of gamma on the grid (linear interpolation) and their stability by eq. (35), from
    samples already computed: d/dtheta (gamma / alpha) > 0 is stable. A plot marker, accurate to
    the grid's spacing squared; :func:`semiquad.vhc.reduced.equilibria` refines with brentq (~8 ms)."""
    out = []
    r = gamma / alpha
    for k in np.flatnonzero(np.sign(gamma[:-1]) * np.sign(gamma[1:]) < 0):
        w = gamma[k] / (gamma[k] - gamma[k + 1])
        th = float(theta[k] + w * (theta[k + 1] - theta[k]))
        slope = float((r[k + 1] - r[k]) / (theta[k + 1] - theta[k]))
        out.append(Equilibrium(th, slope > 0, slope))
    return out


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


def neighbour_key(fast: FastResult) -> tuple:
    """What :func:`compute_neighbours` depends on besides the robot: each front set and its starts
    (equal keys: the same orbits)."""
    g = fast.gait
    return tuple((name, g.gait.sets[name], tuple(neighbour_starts(g, name).tolist())) for name in front_sets(g))


def compute_neighbours(robot: Robot, fast: FastResult, *, cancel: threading.Event | None = None
                       ) -> dict[str, list[OrbitCurve]]:
    """Neighbouring closed orbits of each front-step set; stops early (returns what it has) once
    ``cancel`` is set (looked at between orbits)."""
    out: dict[str, list[OrbitCurve]] = {}
    for name in front_sets(fast.gait):
        orbits: list[OrbitCurve] = []
        for th0 in neighbour_starts(fast.gait, name):
            if cancel is not None and cancel.is_set():
                return out
            orbits += orbit_family(robot, fast.gait.gait.sets[name], [float(th0)], samples=81)
        out[name] = orbits
    return out


__all__ = ["FastResult", "SegmentCache", "SemiQuadError", "compute_fast", "compute_neighbours", "front_sets",
           "neighbour_key", "theta_range"]
