"""Reparameterise a recorded motion by virtual holonomic constraints (thesis section 3 and 7.1).

The thesis's procedure, step by step, and the test it never ran:

1. Split the recording where all joint velocities nearly vanish (section 3.4, point 1):
   :func:`split_at_rest`.
2. Find a monotone phase theta = F(q, alpha) with the basis of eq. (30),
   F = sum_i alpha_i1 q_i + alpha_i2 cos q_i + alpha_i3 cos(q_i/2) + alpha_i4 cos(q_i/4),
   by maximising the minimum over the samples of eq. (31), O = dF/dq dq: :func:`find_phase`. O is
   linear in alpha, so with the box |alpha_ij| <= 1 the max-min is a linear program, solved exactly
   (``method="lp"``, the default); ``method="differential_evolution"`` is the thesis's genetic
   search (seeded), kept for comparison.
3. Fit polynomial constraints q_i = phi_i(theta) by the stacked least squares of eqs. (32)-(34),
   position, velocity and acceleration rows each optional and weighted: :func:`fit_constraints`;
   report the fit error of q, dq and ddq per joint.
4. Insert the fitted constraints into the reduced dynamics, eq. (12), integrate from the recording's
   start and compare with the recording (section 7.1): :func:`compare_reduced`; with and without
   the acceleration rows: :func:`reparameterize` with ``weights=(1, 1, 0)``.

The phase is normalised per segment: theta = (F(q) - F(q_start)) / (F(q_end) - F(q_start)) * 0.5, so
it runs from 0 to 0.5 [rad-like, dimensionless] over the segment (within the default search range of
:func:`~semiquad.vhc.reduced.half_swing`). The constraint sets are of phase ``"general"``: every q_i,
q1 included, is a polynomial of theta. Any motion of the robot, not only a constrained one, obeys
eq. (12) along its own path, so a perfect fit reproduces the recording exactly; what the comparison
measures is the fit's error, amplified by the dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import differential_evolution, linprog

from semiquad.errors import SynthesisError
from semiquad.model.robot import Robot
from semiquad.synthesis.recording import Recording
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.gait import Gait, Segment
from semiquad.vhc.reduced import ReducedDynamicsError, integrate

PhaseMethod = Literal["lp", "differential_evolution"]
PHASE_SPAN = 0.5  # theta runs from 0 to PHASE_SPAN over each segment


#: The recording cannot be reparameterised as asked (no motion, no monotone phase, bad options). (the
#: SynthesisError stage's class itself)
ReparamError = SynthesisError


# --- 1. splitting ----------------------------------------------------------------------------------


def split_at_rest(
    rec: Recording, *, rel_tol: float = 0.03, abs_tol: float = 0.0, min_samples: int = 12
) -> list[tuple[int, int]]:
    """Sample ranges [start, stop) between the instants where all joint velocities nearly vanish.

    A sample is at rest when max_i |dq_i| <= max(abs_tol, rel_tol * the recording's maximum) [rad/s];
    the motion is split into the maximal runs of moving samples with at least ``min_samples`` samples.
    """
    speed = np.max(np.abs(rec.dq), axis=1)
    thr = max(float(abs_tol), float(rel_tol) * float(speed.max()))
    moving = speed > thr
    out: list[tuple[int, int]] = []
    k = 0
    m = len(rec)
    while k < m:
        if not moving[k]:
            k += 1
            continue
        j = k
        while j < m and moving[j]:
            j += 1
        if j - k >= min_samples:
            out.append((k, j))
        k = j
    if not out:
        raise ReparamError(
            f"{rec.source}: expected at least one interval of motion with >= {min_samples} samples above "
            f"{thr:.3g} rad/s, found none (max joint speed {speed.max():.3g} rad/s)"
        )
    return out


# --- 2. the phase, eqs. (30)-(31) ------------------------------------------------------------------


def phase_basis(q: npt.ArrayLike, dq: npt.ArrayLike | None = None, ddq: npt.ArrayLike | None = None):
    """Basis of eq. (30) and its time derivatives, each shape (..., n, 4).

    B = [q, cos q, cos(q/2), cos(q/4)]; dB/dt = B'(q) dq (eq. 31); d2B/dt2 = B'(q) ddq + B''(q) dq^2.
    Returns B, or (B, dB) with dq, or (B, dB, ddB) with dq and ddq.
    """
    q = np.asarray(q, dtype=float)
    B = np.stack([q, np.cos(q), np.cos(q / 2), np.cos(q / 4)], axis=-1)
    if dq is None:
        return B
    dq = np.asarray(dq, dtype=float)[..., None]
    d1 = np.stack([np.ones_like(q), -np.sin(q), -np.sin(q / 2) / 2, -np.sin(q / 4) / 4], axis=-1)
    dB = d1 * dq
    if ddq is None:
        return B, dB
    d2 = np.stack([np.zeros_like(q), -np.cos(q), -np.cos(q / 2) / 4, -np.cos(q / 4) / 16], axis=-1)
    ddB = d1 * np.asarray(ddq, dtype=float)[..., None] + d2 * dq**2
    return B, dB, ddB


@dataclass(frozen=True, eq=False)
class Phase:
    """theta = (F(q, alpha) - offset) / scale, F of eq. (30).

    Attributes:
        alpha: coefficients alpha_ij, shape (n, 4) (read-only), |alpha_ij| <= 1.
        offset, scale: F at the segment's first sample, and (F_end - F_start) / PHASE_SPAN.
        min_rate: the maximised minimum of eq. (31) over the samples, in F per second (> 0).
        method: how alpha was found.
    """

    alpha: NDArray[np.float64] = field(repr=False)
    offset: float
    scale: float
    min_rate: float
    method: str = "lp"

    def __post_init__(self):
        if not (np.isfinite(self.scale) and self.scale != 0 and np.isfinite(self.offset)):
            raise ReparamError(f"Phase: expected a finite offset and a finite scale != 0, found "
                               f"offset {self.offset!r}, scale {self.scale!r}")
        a = np.array(self.alpha, dtype=float)
        a.setflags(write=False)
        object.__setattr__(self, "alpha", a)

    def theta(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """theta(q), shape (...)."""
        return (np.einsum("...ij,ij->...", phase_basis(q), self.alpha) - self.offset) / self.scale

    def rates(self, q, dq, ddq):
        """(theta, dtheta, ddtheta), each shape (...) [1, 1/s, 1/s^2]."""
        B, dB, ddB = phase_basis(q, dq, ddq)
        f = lambda X: np.einsum("...ij,ij->...", X, self.alpha) / self.scale  # noqa: E731
        return f(B) - self.offset / self.scale, f(dB), f(ddB)


def find_phase(
    rec: Recording,
    *,
    method: PhaseMethod = "lp",
    seed: int = 0,
    max_samples: int = 400,
    maxiter: int = 300,
) -> Phase:
    """Maximise min_k O(q_k, dq_k, alpha) of eq. (31) over |alpha_ij| <= 1 (see module docstring).

    Args:
        rec: one segment of a recording (no rest inside: see :func:`split_at_rest`).
        method: ``"lp"`` (exact linear program) or ``"differential_evolution"`` (seeded, ``maxiter``).
        max_samples: the samples used (evenly thinned beyond this, always keeping both ends).

    Raises:
        ReparamError: no alpha makes eq. (31) positive on every sample (the motion stops inside).
    """
    m = len(rec)
    idx = np.unique(np.linspace(0, m - 1, min(m, max_samples)).round().astype(int))
    _, dB = phase_basis(rec.q[idx], rec.dq[idx])
    G = dB.reshape(len(idx), -1)  # O_k = G_k . alpha
    nvar = G.shape[1]
    if method == "lp":
        c = np.zeros(nvar + 1)
        c[-1] = -1.0
        A = np.hstack([-G, np.ones((len(idx), 1))])
        res = linprog(c, A_ub=A, b_ub=np.zeros(len(idx)), bounds=[(-1, 1)] * nvar + [(None, None)], method="highs")
        if res.status != 0:
            raise ReparamError(f"phase LP failed: {res.message}")
        a = res.x[:nvar]
    elif method == "differential_evolution":
        res = differential_evolution(lambda a: -np.min(G @ a), [(-1, 1)] * nvar, seed=seed, maxiter=maxiter,
                                     tol=0, polish=False, updating="deferred", vectorized=False)
        a = res.x
    else:
        raise ReparamError(f"method: expected 'lp' or 'differential_evolution', found {method!r}")
    alpha = a.reshape(rec.n, 4)
    O = np.einsum("kij,ij->k", phase_basis(rec.q, rec.dq)[1], alpha)
    omin = float(O.min())
    if omin <= 0:
        raise ReparamError(
            f"{rec.source}: no monotone phase: the best minimum of eq. (31) is {omin:.3g} <= 0 "
            "(expected > 0); split the recording where the joints rest (split_at_rest)"
        )
    F = np.einsum("kij,ij->k", phase_basis(rec.q), alpha)
    advance = float(F[-1] - F[0])
    if not advance > 0:
        raise ReparamError(
            f"{rec.source}: the phase F(q) does not advance over the segment (F_end - F_start = {advance:.3g}, "
            "expected > 0) although eq. (31) is positive: the positions do not follow the velocities "
            "(constant q columns with moving dq?)"
        )
    return Phase(alpha, float(F[0]), advance / PHASE_SPAN, omin, method)


# --- 3. the stacked least squares, eqs. (32)-(34) --------------------------------------------------


class FitErrors(NamedTuple):
    """RMS and max |error| per joint of the fitted q, dq, ddq against the recording, each (n,)."""

    q_rms: NDArray[np.float64]  # [rad]
    q_max: NDArray[np.float64]
    dq_rms: NDArray[np.float64]  # [rad/s]
    dq_max: NDArray[np.float64]
    ddq_rms: NDArray[np.float64]  # [rad/s^2]
    ddq_max: NDArray[np.float64]


def design_matrix(theta, dtheta, ddtheta, order: int, weights=(1.0, 1.0, 1.0)) -> NDArray[np.float64]:
    """The matrix A of eq. (34), columns b_0..b_n, with the three row blocks scaled by ``weights``.

    Rows with weight 0 are left out. Shape (rows, order + 1).
    """
    th, dth, ddth = (np.asarray(v, dtype=float)[:, None] for v in (theta, dtheta, ddtheta))
    k = np.arange(order + 1, dtype=float)[None, :]
    P = th**k
    P1 = np.where(k >= 1, k * th ** np.maximum(k - 1, 0), 0.0)
    P2 = np.where(k >= 2, k * (k - 1) * th ** np.maximum(k - 2, 0), 0.0)
    blocks = [P, P1 * dth, P1 * ddth + P2 * dth**2]
    return np.vstack([w * b for w, b in zip(weights, blocks) if w != 0])


def fit_constraints(
    rec: Recording, phase: Phase, *, order: int = 9, weights: Sequence[float] = (1.0, 1.0, 1.0), name: str = ""
) -> tuple[ConstraintSet, FitErrors]:
    """Least-squares polynomial constraints of eq. (34) for every joint, and their errors.

    Args:
        order: polynomial order n of eq. (32).
        weights: (w_q, w_dq, w_ddq) multiplying the position, velocity and acceleration rows of
            eq. (34); 0 leaves a block out. The thesis used (1, 1, 1).
    Returns:
        The constraint set (phase ``"general"``, coefficients highest power first) and the errors.
    """
    w = tuple(float(v) for v in weights)
    if len(w) != 3 or any(v < 0 or not np.isfinite(v) for v in w) or w[0] == w[1] == 0:
        raise ReparamError(f"weights: expected three finite values >= 0 with w_q or w_dq > 0, found {weights!r}")
    if not (1 <= order <= 20):
        raise ReparamError(f"order: expected 1 to 20, found {order}")
    th, dth, ddth = phase.rates(rec.q, rec.dq, rec.ddq)
    A = design_matrix(th, dth, ddth, order, w)
    rhs = np.vstack([wk * Y for wk, Y in zip(w, (rec.q, rec.dq, rec.ddq)) if wk != 0])
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    b, *_ = np.linalg.lstsq(A / scale, rhs, rcond=None)
    b = b / scale[:, None]  # (order + 1, n), b_0 first
    cs = ConstraintSet(b[::-1].T.copy(), "general", {"kind": "polynomial"}, name)
    q, dq, ddq = cs.state(th, dth, ddth)
    e = (q - rec.q, dq - rec.dq, ddq - rec.ddq)
    rms = [np.sqrt(np.mean(x**2, axis=0)) for x in e]
    mx = [np.max(np.abs(x), axis=0) for x in e]
    return cs, FitErrors(rms[0], mx[0], rms[1], mx[1], rms[2], mx[2])


# --- 4. the reduced dynamics against the recording (section 7.1) ----------------------------------


@dataclass(frozen=True)
class Comparison:
    """Eq. (12) of the fitted constraints integrated from the recording's first sample.

    ``q_max`` / ``dq_max``: max |error| per joint over the compared samples, shape (n,);
    ``t`` (k,) the compared sample times; ``q`` (k, n) the simulated angles there; ``covered`` the
    fraction of the recording's duration the integration reached; ``message`` why it stopped early.
    """

    q_max: NDArray[np.float64]
    q_rms: NDArray[np.float64]
    dq_max: NDArray[np.float64]
    theta_max: float  # max |theta_sim - theta_rec|
    covered: float
    t: NDArray[np.float64] = field(repr=False)
    q: NDArray[np.float64] = field(repr=False)
    message: str = ""


def compare_reduced(robot: Robot, cs: ConstraintSet, phase: Phase, rec: Recording) -> Comparison:
    """Integrate eq. (12) for ``cs`` from the recording's first (theta, dtheta) and compare in time."""
    th, dth, _ = phase.rates(rec.q, rec.dq, rec.ddq)
    t_rel = rec.t - rec.t[0]
    message = ""
    try:
        sol = integrate(robot, cs, float(th[0]), float(dth[0]), t_max=float(t_rel[-1]), stop_at=(),
                        rtol=1e-10, atol=1e-11)
        ts, ths, dths = sol.t, sol.theta, sol.dtheta
        if sol.end != "t_max":
            message = f"stopped by {sol.end}"
    except ReducedDynamicsError as e:
        message = str(e)
        ts, ths, dths = np.array([0.0]), th[:1], dth[:1]
    sel = t_rel <= ts[-1] + 1e-12
    if ts.size >= 2:
        from semiquad.vhc.reduced import acceleration

        spl = CubicHermiteSpline(ts, ths, dths)
        dspl = CubicHermiteSpline(ts, dths, acceleration(robot, cs, ths, dths))
        th_s, dth_s = spl(t_rel[sel]), dspl(t_rel[sel])
    else:
        th_s, dth_s = th[:1], dth[:1]
    q_s, dq_s = cs.state(th_s, dth_s)
    eq = q_s - rec.q[sel]
    edq = dq_s - rec.dq[sel]
    return Comparison(
        q_max=np.max(np.abs(eq), axis=0),
        q_rms=np.sqrt(np.mean(eq**2, axis=0)),
        dq_max=np.max(np.abs(edq), axis=0),
        theta_max=float(np.max(np.abs(th_s - th[sel]))),
        covered=float(ts[-1] / t_rel[-1]) if t_rel[-1] > 0 else 1.0,
        t=rec.t[sel],
        q=q_s,
        message=message,
    )


# --- the whole procedure ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SegmentFit:
    """One interval between rests: samples [start, stop), its phase, constraints, errors, comparison."""

    start: int
    stop: int
    phase: Phase
    constraints: ConstraintSet
    errors: FitErrors
    comparison: Comparison | None
    theta0: float  # phase at the first sample (0)
    dtheta0: float  # its rate there [1/s]


@dataclass(frozen=True)
class Reparameterization:
    """The result of :func:`reparameterize` for one weighting of eq. (34)."""

    recording: Recording = field(repr=False)
    weights: tuple[float, float, float]
    order: int
    segments: tuple[SegmentFit, ...]

    def to_gait(self, *, name: str = "") -> Gait:
        """A gait file's content: set R1, R2, ... (phase 'general'), each segment from its recorded
        start (theta0, dtheta0) to theta = PHASE_SPAN."""
        sets = {s.constraints.name: s.constraints for s in self.segments}
        segs = tuple(
            Segment(s.constraints.name, until="theta", theta_switch=PHASE_SPAN, start_theta=s.theta0,
                    start_dtheta=s.dtheta0)
            for s in self.segments
        )
        w = self.weights
        return Gait(sets, segs, name=name or f"reparameterised {self.recording.source}",
                    notes=f"semiquad reparam: order {self.order}, weights q/dq/ddq = {w[0]:g}/{w[1]:g}/{w[2]:g}, "
                          f"samples {', '.join(f'{s.start}-{s.stop - 1}' for s in self.segments)}")


def reparameterize(
    robot: Robot | None,
    rec: Recording,
    *,
    order: int = 9,
    weights: Sequence[float] = (1.0, 1.0, 1.0),
    method: PhaseMethod = "lp",
    seed: int = 0,
    rel_tol: float = 0.03,
    min_samples: int = 12,
    segments: Sequence[tuple[int, int]] | None = None,
) -> Reparameterization:
    """Split, find phases, fit, and (with a robot) compare the reduced dynamics with the recording.

    ``segments`` overrides the automatic split (sample ranges [start, stop)). ``robot=None`` skips
    the comparison.
    """
    if robot is not None and robot.n != rec.n:
        raise ReparamError(f"the recording has {rec.n} joints, the robot {robot.n}")
    ranges = list(segments) if segments is not None else split_at_rest(rec, rel_tol=rel_tol, min_samples=min_samples)
    out = []
    for i, (a, b) in enumerate(ranges):
        if not (0 <= a < b <= len(rec)) or b - a < max(order + 1, 3):
            raise ReparamError(f"segment {i}: expected 0 <= start < stop <= {len(rec)} with >= {order + 1} samples, "
                               f"found ({a}, {b})")
        seg = rec.slice(a, b)
        ph = find_phase(seg, method=method, seed=seed)
        cs, err = fit_constraints(seg, ph, order=order, weights=weights, name=f"R{i + 1}")
        cmp_ = compare_reduced(robot, cs, ph, seg) if robot is not None else None
        th, dth, _ = ph.rates(seg.q[:1], seg.dq[:1], seg.ddq[:1])
        out.append(SegmentFit(a, b, ph, cs, err, cmp_, float(th[0]), float(dth[0])))
    w = tuple(float(v) for v in weights)
    return Reparameterization(rec, (w[0], w[1], w[2]), order, tuple(out))
