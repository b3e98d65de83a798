"""Regions of attraction of a closed loop (thesis section 6): sampled, and per joint by bisection.

* :func:`region_of_attraction`: random configuration offsets from the orbit's rest point and a scan
  of each joint alone; which return to the orbit.
* :func:`joint_offset_limits`: per coordinate (q1..qn, dq1..dqn) and sign, the largest offset from the
  rest point that still converges, by a batched bisection (all 4n directions simulated together in
  each step, so the cost is ``1 + bisections`` batched runs). It measures the thesis's remark that the
  controller rejects disturbances "with the exception of disturbances to the first link".

A run *converges* when it stays 'ok' (:func:`semiquad.control.closed_loop.simulate_batch`: no
divergence) and its distance to the orbit (:meth:`semiquad.vhc.orbit.Orbit.distance`) after
``periods`` periods is below ``tol``.
"""

from __future__ import annotations

import threading
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.control.closed_loop import simulate_batch
from semiquad.control.controller import Controller
from semiquad.progress import Progress, check_cancel, report
from semiquad.vhc.orbit import Orbit


class RegionOfAttraction(NamedTuple):
    """A sampled region-of-attraction estimate.

    Attributes:
        offsets: the sampled configuration offsets (s, n) [rad]; converged: (s,) bool.
        fraction: share of the samples that converged.
        safe_offset: per joint, the largest |offset| [rad] such that every scanned offset of that joint
            alone, of either sign, up to it converged (n,); NaN where not scanned.
        scan: the scanned magnitudes [rad].
        final_distance: distance to the orbit at the end of each sampled run (s,).
    """

    offsets: NDArray[np.float64]
    converged: NDArray[np.bool_]
    fraction: float
    safe_offset: NDArray[np.float64]
    scan: NDArray[np.float64]
    final_distance: NDArray[np.float64]


def converged_starts(
    orbit: Orbit, controller: Controller, q0: NDArray[np.float64], dq0: NDArray[np.float64], *, periods: float,
    tol: float, cancel: threading.Event | None = None,
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """(converged (b,), final distance (b,)) of a batched run from the starts (q0, dq0) (b, n);
    ``cancel`` is looked at between the integrator's steps (raises :class:`semiquad.progress.Cancelled`)."""
    run = simulate_batch(orbit, controller, q0, dq0, periods=periods, samples_per_period=4, cancel=cancel)
    d = orbit.distance(run.q[-1], run.dq[-1])
    ok = np.array([s == "ok" for s in run.status]) & np.isfinite(d) & (d < tol)
    return ok, d


def region_of_attraction(
    orbit: Orbit,
    controller: Controller,
    *,
    samples: int = 32,
    amplitude: npt.ArrayLike = 0.5,
    scan: npt.ArrayLike = (0.05, 0.1, 0.2, 0.4, 0.7, 1.0),
    joints: npt.ArrayLike | None = None,
    periods: float = 4.0,
    tol: float = 1e-2,
    seed: int = 0,
) -> RegionOfAttraction:
    """Sample configuration offsets from the orbit's rest point and report which return to the orbit.

    Random offsets: uniform in [-amplitude, amplitude] per joint (scalar or (n,) [rad]), seeded.
    Per-joint scan: each joint alone at +-``scan`` magnitudes.
    """
    n = orbit.robot.n
    rng = np.random.default_rng(seed)
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (n,))
    offs = rng.uniform(-1.0, 1.0, (samples, n)) * amp
    q_rest, dq_rest = orbit.state(0.0)
    conv, dist = converged_starts(orbit, controller, q_rest + offs, np.broadcast_to(dq_rest, offs.shape),
                                  periods=periods, tol=tol)
    scan = np.sort(np.asarray(scan, dtype=float))
    js = np.arange(n) if joints is None else np.asarray(joints, dtype=int)
    safe = np.full(n, np.nan)
    rows, owners = [], []
    for j in js:
        for s in scan:
            for sign in (1.0, -1.0):
                o = np.zeros(n)
                o[j] = sign * s
                rows.append(o)
                owners.append((j, s))
    if rows:
        O = np.array(rows)
        ok, _ = converged_starts(orbit, controller, q_rest + O, np.broadcast_to(dq_rest, O.shape), periods=periods,
                                 tol=tol)
        for j in js:
            best = 0.0
            for s in scan:
                if all(ok[i] for i, (jj, ss) in enumerate(owners) if jj == j and ss == s):
                    best = s
                else:
                    break
            safe[j] = best
    return RegionOfAttraction(offs, conv, float(conv.mean()), safe, scan, dist)


class OffsetLimits(NamedTuple):
    """Per coordinate and sign, the largest converging offset from the orbit's rest point.

    Attributes:
        controller: the controller's name.
        labels: 'q1'..'qn', 'dq1'..'dqn' (2n,).
        positive, negative: the largest converging +offset and |-offset| (2n,) [rad] or [rad/s]; the
            true limit lies in [value, value + resolution); equal to ``max_offset`` when that converged.
        max_offset: the largest offset tried per coordinate (2n,); resolution: (2n,) after the bisection.
    """

    controller: str
    labels: tuple[str, ...]
    positive: NDArray[np.float64]
    negative: NDArray[np.float64]
    max_offset: NDArray[np.float64]
    resolution: NDArray[np.float64]


def joint_offset_limits(
    orbit: Orbit,
    controller: Controller,
    *,
    max_q: float = 1.5,
    max_dq: float = 1.5,
    bisections: int = 5,
    periods: float = 4.0,
    tol: float = 1e-2,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> OffsetLimits:
    """The largest offset of each coordinate alone, of each sign, that converges (module docstring).

    Assumes convergence is monotone along each direction (bisection). First all 4n directions at the
    largest offset (``max_q`` [rad] on q_i, ``max_dq`` [rad/s] on dq_i), then ``bisections`` halvings of
    the bracket [converged, diverged]: resolution max / 2^bisections. Cost: 1 + ``bisections`` batched
    runs of 4n starts over ``periods`` periods.

    Raises:
        semiquad.progress.Cancelled: ``cancel`` was set (looked at between the integrator's steps).
    """
    n = orbit.robot.n
    labels = tuple(f"q{i + 1}" for i in range(n)) + tuple(f"dq{i + 1}" for i in range(n))
    top = np.r_[np.full(n, max_q), np.full(n, max_dq)]
    dirs = np.concatenate([np.eye(2 * n), -np.eye(2 * n)])  # (4n, 2n): +e_i then -e_i
    amax = np.r_[top, top]
    lo = np.zeros(4 * n)
    hi = amax.copy()
    q_rest, dq_rest = orbit.state(0.0)

    def trial(a):
        x = dirs * a[:, None]
        ok, _ = converged_starts(orbit, controller, q_rest + x[:, :n], dq_rest + x[:, n:], periods=periods, tol=tol,
                                 cancel=cancel)
        return ok

    total = bisections + 1
    check_cancel(cancel, "the region-of-attraction bisection")
    ok = trial(amax)
    lo[ok] = amax[ok]
    for k in range(bisections):
        report(progress, (k + 1) / total, f"bisection {k + 1} of {bisections}")
        check_cancel(cancel, "the region-of-attraction bisection")
        mid = 0.5 * (lo + hi)
        open_ = lo < amax
        ok = trial(np.where(open_, mid, 0.0))
        lo = np.where(open_ & ok, mid, lo)
        hi = np.where(open_ & ~ok, mid, hi)
    report(progress, 1.0, "done")
    return OffsetLimits(getattr(controller, "name", "controller"), labels, lo[: 2 * n], lo[2 * n :], top,
                        top / 2**bisections)


__all__ = ["OffsetLimits", "RegionOfAttraction", "converged_starts", "joint_offset_limits", "region_of_attraction"]
