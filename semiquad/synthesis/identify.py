"""Identify robot parameters from what a gait does (thesis section 4.2.3; docs/identification.md).

The thesis reports no lengths, masses or inertias for SemiQuad, only what its gait does: periods
and turning points of the reduced dynamics, eq. (12), of the sets C1 and C2 (eqs. 37-38), feet on
the ground in two configurations, a stance force inside the friction cone. :func:`fit` finds robot
parameters that reproduce such facts: it minimises, with ``scipy.optimize.least_squares`` from
several seeded starts,

    sum_k ((model_k(p) - value_k) / sigma_k)^2 + sum_j ((p_j - prior_j) / prior_sigma_j)^2

over the free parameters p (bounded, tied over links, see :mod:`semiquad.synthesis.identify_targets`); the
model values come from the closed form of eqs. (21)-(22) (:func:`semiquad.vhc.reduced.half_swing`).
:func:`identifiability` reads the facts' Jacobian: its singular values say which combinations of
parameters the facts fix and which they leave to the priors (the overall mass scale, for one: it
scales M and G of eq. 4 alike and changes no motion, but for the fixed rotor inertias Ia N^k).
"""

from __future__ import annotations

import datetime
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from semiquad.atomic_write import atomic_write
from semiquad.model.params import RobotParams, dumps_params, frozen_array, load_params
from semiquad.progress import Progress, cancelled, report
from semiquad.synthesis.identify_evaluate import (
    PENALTY,
    FitEvaluation,
    TargetResult,
    evaluate,
    params_from_values,
    values_from_params,
)
from semiquad.synthesis.identify_targets import (
    IdentifyError,
    IdentifyProblem,
    load_problem,
    problem_from_dict,
    set_intersection,
)

__all__ = [
    "FitEvaluation",
    "FitResult",
    "IdentifyError",
    "Identifiability",
    "TargetResult",
    "evaluate",
    "fit",
    "identifiability",
    "load_problem",
    "params_from_values",
    "problem_from_dict",
    "set_intersection",
    "values_from_params",
    "write_robot_file",
]

log = logging.getLogger(__name__)


# --- fitting ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Identifiability:
    """Singular values of the facts' Jacobian d(residual)/d(ln p) and the directions they leave free.

    ``J`` (facts x free parameters) is scaled per row by the target's tolerance, so a singular value
    s says: changing that combination of parameters by 100 % (relative) moves the facts by s
    tolerances. ``free_directions`` are the right singular vectors with s < rtol * s_max, and those
    the facts cannot see at all (more parameters than facts).
    """

    names: tuple[str, ...]
    singular_values: NDArray[np.float64]  # (k,), descending, padded with zeros to the parameter count
    vectors: NDArray[np.float64]  # (k, k): row i = direction of singular value i
    rtol: float
    mass_scale_projection: float  # |projection of the mass-scale direction onto the free subspace|

    @property
    def free_directions(self) -> NDArray[np.float64]:
        return self.vectors[self.singular_values < self.rtol * self.singular_values[0]]

    @property
    def mass_scale_free(self) -> bool:
        return self.mass_scale_projection > 0.99

    def text(self, top: int = 4) -> str:
        lines = [f"singular values of d(facts / tolerance)/d(ln p), largest first (free if < {self.rtol:g} x largest):"]
        for s, v in zip(self.singular_values, self.vectors):
            order = np.argsort(-np.abs(v))[:top]
            combo = " ".join(f"{v[i]:+.2f} {self.names[i]}" for i in order if abs(v[i]) >= 0.05)
            flag = "FREE " if s < self.rtol * self.singular_values[0] else "fixed"
            lines.append(f"  {flag} {s:10.4g}  {combo}")
        scale = "free (left to the priors)" if self.mass_scale_free else "fixed by the facts"
        lines.append(f"overall mass scale: {scale}"
                     f", projection onto the free subspace {self.mass_scale_projection:.4f}")
        return "\n".join(lines)


@dataclass(frozen=True)
class FitResult:
    problem: IdentifyProblem = field(repr=False)
    values: NDArray[np.float64]  # free parameters, problem.free order
    params: RobotParams = field(repr=False)
    evaluation: FitEvaluation
    cost: float  # 1/2 sum of squared residuals (facts, priors)
    start_costs: tuple[float, ...]
    start_values: NDArray[np.float64]  # (starts, k)
    identifiability: Identifiability
    seconds: float
    nfev: int
    cancelled: bool = False  # the caller's cancel stopped the starts or the polish early

    @property
    def spread(self) -> NDArray[np.float64]:
        """Relative spread of each free parameter over the starts that reached within 1 % of the best cost."""
        c = np.asarray(self.start_costs)
        near = self.start_values[c <= self.cost * 1.01 + 1e-12]
        return (near.max(axis=0) - near.min(axis=0)) / np.abs(self.values)


def _prior_residuals(z: NDArray[np.float64]) -> NDArray[np.float64]:
    return z


def fit(
    problem: IdentifyProblem,
    *,
    starts: int | None = None,
    seed: int | None = None,
    max_nfev: int | None = None,
    polish_nfev: int | None = None,
    x0: NDArray[np.float64] | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> FitResult:
    """Fit the free parameters to the targets from several seeded starts (see module docstring).

    Each start runs ``max_nfev`` iterations; the best is then polished with ``polish_nfev`` more.
    Start 1 is ``x0`` (free-parameter values) if given, else the priors; the others are drawn
    from N(prior, (spread * prior_sigma)^2), clipped inside the bounds, with ``seed``.
    Variables are z = (p - prior) / prior_sigma, so the prior residuals are z.

    ``progress(fraction, message)`` after each start and after the polish (:mod:`semiquad.progress`);
    ``cancel`` is looked at before each start and the polish: once set, the best start so far is
    returned (``FitResult.cancelled``).
    """
    free = problem.free
    opts = problem.fit
    starts = opts.starts if starts is None else starts
    seed = opts.seed if seed is None else seed
    max_nfev = opts.max_nfev if max_nfev is None else max_nfev
    polish_nfev = opts.polish_nfev if polish_nfev is None else polish_nfev
    if starts < 1:
        raise IdentifyError(f"starts: expected at least 1, found {starts}")
    prior = np.array([p.prior for p in free])
    sig = np.array([p.prior_sigma for p in free], dtype=float)  # free parameters have a prior_sigma
    lo = (np.array([p.bounds[0] for p in free]) - prior) / sig
    hi = (np.array([p.bounds[1] for p in free]) - prior) / sig
    nfev = 0

    def fun(z: NDArray[np.float64]) -> NDArray[np.float64]:
        nonlocal nfev
        nfev += 1
        ev = evaluate(problem, params_from_values(problem, prior + sig * z))
        return np.concatenate([ev.residuals, _prior_residuals(z)])

    rng = np.random.default_rng(seed)
    inner = lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo)
    z_starts = [np.zeros(len(free)) if x0 is None else (np.asarray(x0, dtype=float) - prior) / sig]
    for _ in range(starts - 1):
        for _attempt in range(20):  # draw until every motion exists (no penalty residual)
            z = np.clip(rng.normal(0.0, opts.spread, len(free)), *inner)
            if np.all(np.abs(fun(z)) < PENALTY):
                break
        z_starts.append(z)
    t0 = time.perf_counter()
    best = None
    costs, finals = [], []
    stopped = False
    steps = starts + (1 if polish_nfev > 0 else 0)
    for k, z0 in enumerate(z_starts):
        if k > 0 and cancelled(cancel):
            stopped = True
            break
        z0 = np.clip(z0, *inner)
        before = nfev
        r = least_squares(fun, z0, bounds=(lo, hi), method="trf", x_scale=1.0, diff_step=opts.diff_step,
                          max_nfev=max_nfev, xtol=1e-10, ftol=1e-10, gtol=1e-10)
        costs.append(float(r.cost))
        finals.append(prior + sig * r.x)
        if best is None or r.cost < best.cost:
            best = r
        log.info("start %d/%d: cost %.6g (best %.6g), %d evaluations", k + 1, starts, r.cost, best.cost, nfev - before)
        report(progress, (k + 1) / steps, f"start {k + 1} of {starts}: cost {r.cost:.6g}, best {best.cost:.6g} "
               f"({nfev - before} evaluations, {time.perf_counter() - t0:.1f} s)")
    assert best is not None
    # polish the best start to convergence (the flat, prior-held directions)
    if polish_nfev > 0 and not stopped and not cancelled(cancel):
        before = nfev
        r = least_squares(fun, best.x, bounds=(lo, hi), method="trf", x_scale=1.0, diff_step=opts.diff_step,
                          max_nfev=polish_nfev, xtol=1e-10, ftol=1e-10, gtol=1e-10)
        if r.cost <= best.cost:
            best = r
        log.info("polished: cost %.6g, %d evaluations", best.cost, nfev - before)
        report(progress, 1.0, f"polishing the best start: cost {r.cost:.6g}, best {best.cost:.6g} "
               f"({nfev - before} evaluations, {time.perf_counter() - t0:.1f} s)")
    values = prior + sig * best.x
    params = params_from_values(problem, values)
    ident = identifiability(problem, values)
    return FitResult(problem, values, params, evaluate(problem, params), float(best.cost), tuple(costs),
                     np.array(finals), ident, time.perf_counter() - t0, nfev, stopped or cancelled(cancel))


def identifiability(problem: IdentifyProblem, values: NDArray[np.float64], *, rtol: float = 1e-3,
                    step: float = 1e-5) -> Identifiability:
    """SVD of the facts' Jacobian with respect to ln p at ``values`` (central differences, ``step``).

    Only targets of role 'fact' count: the priors (and the total-mass prior) are what settles the
    directions reported free.
    """
    free = problem.free
    facts = [i for i, t in enumerate(problem.targets) if t.role == "fact"]
    tol = np.array([problem.targets[i].tolerance or problem.targets[i].sigma for i in facts])
    sigma = np.array([problem.targets[i].sigma for i in facts])

    def g(v: NDArray[np.float64]) -> NDArray[np.float64]:
        r = evaluate(problem, params_from_values(problem, v)).residuals[facts]
        return r * sigma / tol

    J = np.zeros((len(facts), len(free)))
    for j in range(len(free)):
        d = np.zeros(len(free))
        d[j] = step
        J[:, j] = (g(values * np.exp(d)) - g(values * np.exp(-d))) / (2 * step)
    _, s, Vt = np.linalg.svd(J, full_matrices=True)
    s = np.concatenate([s, np.zeros(len(free) - len(s))])
    mass = np.array([1.0 if p.kind == "mass" else 0.0 for p in free])
    fr = Vt[s < rtol * s[0]]
    proj = float(np.linalg.norm(fr @ mass) / np.linalg.norm(mass)) if mass.any() and fr.size else 0.0
    return Identifiability(tuple(p.name for p in free), s, Vt, rtol, proj)


# --- output ---------------------------------------------------------------------------------------


def _round(params: RobotParams, digits: int = 7) -> RobotParams:
    import dataclasses

    def r(a: NDArray[np.float64]) -> NDArray[np.float64]:
        return frozen_array(np.array([float(f"{x:.{digits}g}") for x in a]))

    l = r(params.l)
    # s from the rounded COM fraction times the rounded length, so that s3 = l3 / 2 stays exact and
    # the robot stays exactly symmetric front to back (semiquad.model.symmetry)
    s = frozen_array(r(params.s / params.l) * l)
    return dataclasses.replace(params, l=l, s=s, m=r(params.m), Iy=r(params.Iy))


def write_robot_file(result: FitResult, output: str | Path, *, target_path: str, keep_limits: bool = True,
                     command: str = "") -> FitEvaluation:
    """Write the identified robot (rounded to 7 digits) with its provenance; returns the evaluation
    of the rounded file. The [limits] of an existing ``output`` are kept (``keep_limits``), else the
    target file's."""
    import dataclasses

    from semiquad import __version__

    out = Path(output)
    limits = result.problem.limits
    if keep_limits and out.exists():
        limits = load_params(out).limits
    params = dataclasses.replace(_round(result.params), limits=limits)
    ev = evaluate(result.problem, params)
    date = datetime.date.today().isoformat()
    facts = "; ".join(f"{t.target.name} = {t.model:.6g}" for t in ev.targets if t.target.role == "fact")
    provenance = (f"identified, not measured: semiquad identify {__version__} on {date} from {target_path} "
                  f"(sha256 {result.problem.text_hash[:12]}); fits {facts}")
    params = dataclasses.replace(params, provenance=provenance)
    header = [
        "SemiQuad, single support model (thesis section 2.3.1, Figure 2): 5 links from the stance foot:",
        "stance shin, stance thigh, platform (hip to hip), swing thigh, swing shin.",
        "IDENTIFIED, NOT MEASURED: the thesis publishes no lengths, masses or inertias. These values were fitted",
        "to what its gait does (periods, turning points, feet on the ground, friction) with priors;",
        "several robots fit those facts, so this is one plausible SemiQuad, not the real one.",
        f"Generated by: {command or 'semiquad identify ' + target_path + ' -o ' + str(output)}",
        f"Tool: semiquad {__version__}, date {date}, target file {target_path}"
        f" (sha256 {result.problem.text_hash[:16]})",
        f"Fit: {len(result.start_costs)} starts, best cost {result.cost:.6g}, {result.nfev} evaluations, "
        f"{result.seconds:.1f} s",
        "Targets (model vs thesis, on the rounded values below):",
        *("  " + line for line in ev.text().splitlines()),
        "Identifiability (which parameter combinations the facts fix):",
        *("  " + line for line in result.identifiability.text().splitlines()),
        "Fitted values (free parameters): " + ", ".join(
            f"{p.name} = {v:.6g}" for p, v in zip(result.problem.free, result.values)),
        f"Reproduction tolerance: rerunning reproduces each fitted value to {REPRODUCE_RTOL:g} (relative).",
        "Units: m, kg, kg m^2, m/s^2, rad, N m.",
    ]
    atomic_write(out, dumps_params(params, "\n".join(header)))
    return ev


#: the relative agreement a rerun promises on each fitted value: the facts fix only some combinations
#: (see the identifiability report); along the prior-held directions the cost is flat and the
#: optimiser stops within about this much of the optimum.
REPRODUCE_RTOL = 1e-2
