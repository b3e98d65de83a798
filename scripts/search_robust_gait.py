"""Research search (docs/mujoco.md, "Session 9"): a gait whose steps survive ideal tracking on mismatched robots.

    python scripts/search_robust_gait.py --family zone|thesis|through [--robots 20] [--maxiter 40] [--popsize 6]
        [--seed 0] [--xc-min 0.03] [--x X1,X2,...] [--confirm 50] [--decompose] [--walk]

A robot of the robustness study (:func:`semiquad.engine.robustness.draw_samples`, +-10 % masses,
inertias and COM distances, +-2 % lengths, seed 0) *passes* when, with the gait's constraints held
exactly (:func:`semiquad.vhc.ideal_tracking.ideal_tracking` on that robot, any pose jump accepted at
an early turn, then judged here), every step lands with a gap <= 3 mm, every switch either reaches its
surface or turns at most 2.5 mrad before it or where the next set's pose agrees within 5 mrad, and
every profile check on the plant passes (contact, friction 0.6, 20 N m, joint range and speed,
clearance): the tolerance the MuJoCo controller was measured to absorb (docs/mujoco.md, "The gait
under perfect tracking").

Families (a front step, the hind step its mirror run from rest at the touchdown, like the thesis):
- ``thesis``: linear C1, C2 (eq. 36; theta0, phi0 (4), thetap, phip (4) each, 20 parameters within
  bounds around the thesis's eqs. 37-38), switching and landing at turning points (rest to rest).
- ``through``: the same sets, C1 until theta = theta0 + ds (passed with speed), C2 until touchdown;
  the hind step C2m until pi - theta_s, C1m until touchdown (21 parameters).
- ``zone``: one polynomial set per step (no switch). q2, q3 quadratic in u = (theta - theta0) /
  dtheta; q4, q5 by inverse kinematics of a designed swing-foot path, fitted by degree-8 polynomials
  over u in [-0.2, 1.2]: x = D + step * smoothstep(u), y = 4 c u (1 - u) + H 4^p (u (1 - u))^p
  (p >= 3: the foot stays within a few mm of the ground over a stretch of theta at both ends, a
  landing zone for the front step's touchdown and for the hind step's, which ends at C's start pose).
  Parameters (13): theta0, q2, q3, D | dtheta, q2, q3 at the end, step | bends of q2, q3 | c, H, p.

Score (minimised): the mean over the robots of a badness (0 passing; 0.2 + 0.8 min(1, excess / 30 mm
or 30 mrad) for a landing gap or a switch shortfall; 0.5 limits; 0.9 dynamics) plus small terms:
nominal torque over 17 N m, COM inside the feet at the double-support poses by less than 5 mm
(:func:`semiquad.engine.ideal_study.support_margin`), the COM under 30 mm off the stance foot at a
rest point (a guide: the plants' x_c is ~10 mm off there, :func:`sensitivity`); a structure
penalty (3 and more, above any design meeting it) when the nominal gait fails its feasibility report
(compute_gait(...).report.ok), a segment spans < 10 mrad of theta, a step is < 0.04 m, a knee or hip
comes under 20 mm, the swing foot never rises 15 mm, the design robot fails its own gait by the
criterion above (compute_gait's report does not check that a 'touchdown' segment lands), (zone)
the front step turns before 70 % of its designed span, or (--xc-min) |x_c| < xc_min at a rest
point. Differential evolution (scipy, workers=1, seeded; the family's start design in the
population), then the best design on --confirm robots. ``--decompose``: the pass rate with only the
masses, inertias, COM distances or lengths perturbed. ``--x``: evaluate a design only; ``--walk``:
does `design_walk` accept it (nominal robot).
"""

from __future__ import annotations

import argparse
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial
from scipy.optimize import differential_evolution

from semiquad.engine.ideal_study import double_support_margins
from semiquad.engine.robustness import draw_samples, perturbed_params
from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.model.symmetry import hind_step_robot
from semiquad.vhc.constraints import ConstraintSet, linear_constraints, polynomial_constraints
from semiquad.vhc.gait import C1_DEFINITION, C2_DEFINITION, Gait, GaitResult, Segment, compute_gait
from semiquad.vhc.ideal_tracking import GAP_ABSORBED, ideal_tracking
from semiquad.vhc.reduced.coefficients import coefficients

GAP_TOL = GAP_ABSORBED  # [m] landing gap the controller absorbed (MuJoCo, +-0.5 %: <= 3.1 mm walked)
SHORT_TOL = 2.5e-3  # [rad] switch shortfall it absorbed (up to 2.4 mrad)
JUMP_TOL = 5e-3  # [rad] pose jump of a switch at an early turn
TAU_SOFT = 17.0  # [N m] nominal torque above which +10 % masses break 20 N m
BIG = 10.0
NAN_SPEED: list[np.ndarray] = []  # designs whose compute_gait met a NaN speed (a bare ValueError)


# --- the pass criterion -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Verdict:
    ok: bool
    kind: str  # 'ok', 'switch', 'landing', 'limits', 'dynamics'
    badness: float  # 0 when ok, up to 1
    gap: float  # largest landing gap [m] of the steps that got to land
    shortfall: float  # largest switch shortfall [rad] (early turns)
    reason: str = ""


def verdict(plant: Robot, nominal: GaitResult) -> Verdict:
    """Whether ``plant`` passes ``nominal`` under ideal tracking with the controller's tolerances (docstring)."""
    res = ideal_tracking(plant, nominal, jump_tol=math.inf, landing_tol=GAP_TOL)
    gaps = res.landing_gaps
    gap = max(gaps) if gaps else math.nan
    worst_short = 0.0
    for step, group in zip(res.steps, nominal.step_segments):
        for j, seg in enumerate(step.segments):
            last = j + 1 == len(group)
            if not last and seg.end == "switch" and seg.shortfall > 0:
                nxt = group[j + 1].constraints
                jump = float(np.max(np.abs(nxt.q(seg.theta_end) - group[j].constraints.q(seg.theta_end))))
                worst_short = max(worst_short, seg.shortfall)
                if seg.shortfall > SHORT_TOL and jump > JUMP_TOL:
                    why = f"{seg.label}: turns {1e3 * seg.shortfall:.2f} mrad early, pose jump {1e3 * jump:.1f} mrad"
                    return Verdict(False, "switch", 0.2 + 0.8 * min(1.0, seg.shortfall / 0.03), gap, worst_short, why)
        if not step.ok:
            if step.kind == "landing":
                g = step.segments[-1].gap
                return Verdict(False, "landing", 0.2 + 0.8 * min(1.0, (g - GAP_TOL) / 0.03), gap, worst_short,
                               step.reason)
            if step.kind == "switch":
                s = step.segments[-1].shortfall
                return Verdict(False, "switch", 0.2 + 0.8 * min(1.0, s / 0.03), gap, worst_short, step.reason)
            return Verdict(False, step.kind, 0.5 if step.kind == "limits" else 0.9, gap, worst_short,
                           step.reason)
    return Verdict(True, "ok", 0.0, gap, worst_short)


def plants(robot: Robot, n: int, size: float = 0.1, only: str | None = None) -> list[Robot]:
    """The study's first n robots; ``only`` ('m', 'Iy', 'com' or 'l'): that group of factors alone."""
    ones = (1.0,) * 5
    out = []
    for s in draw_samples(n, size=size):
        if only is not None:
            s = s._replace(**{k: getattr(s, k) if k == only else ones for k in ("m", "Iy", "com", "l")})
        out.append(Robot(perturbed_params(robot.params, s)))
    return out


# --- families ----------------------------------------------------------------------------------------

def _linear(x: Sequence[float], name: str) -> ConstraintSet:
    return linear_constraints(x[0], x[1:5], x[5], x[6:10], name=name)


def _thesis_x() -> list[float]:
    return [v for d in (C1_DEFINITION, C2_DEFINITION) for v in [d["theta0"], *d["phi0"], d["thetap"], *d["phip"]]]


def thesis_gait(x: Sequence[float]) -> Gait:
    sets = {"C1": _linear(x[:10], "C1"), "C2": _linear(x[10:20], "C2")}
    return Gait(sets, (Segment("C1", start_theta=x[0]), Segment("C2"), Segment("C2", mirrored=True),
                       Segment("C1", mirrored=True)), name="robust search: thesis family")


def through_gait(x: Sequence[float]) -> Gait:
    sets = {"C1": _linear(x[:10], "C1"), "C2": _linear(x[10:20], "C2")}
    ths = x[0] + x[20]
    return Gait(sets, (Segment("C1", start_theta=x[0], until="theta", theta_switch=ths),
                       Segment("C2", until="touchdown"),
                       Segment("C2", mirrored=True, until="theta", theta_switch=math.pi - ths),
                       Segment("C1", mirrored=True, until="touchdown")), name="robust search: through family")


def _ik(robot: Robot, q: np.ndarray, foot: np.ndarray, prev: float | None, clamp: bool = False
        ) -> tuple[float, float] | None:
    """q4, q5 [rad] putting the swing foot at ``foot`` (2,) [m] from the front hip of pose q (theta, q2,
    q3 set); the knee branch with q5 nearest ``prev`` (0.4 rad at the first point). None: out of reach
    (``clamp``: the leg stretched toward the point instead)."""
    l4, l5 = robot.params.l[3], robot.params.l[4]
    P3 = robot.joint_positions(q)[3]
    v = foot - P3
    d = float(np.hypot(*v))
    c = (l4**2 + d**2 - l5**2) / (2 * l4 * d)
    if not -1.0 <= c <= 1.0:
        if not clamp:
            return None
        c = float(np.clip(c, -1.0, 1.0))
    a3 = q[0] - q[1] - q[2]
    best = None
    for sgn in (1.0, -1.0):
        a4 = math.atan2(v[1], v[0]) + sgn * math.acos(c)
        P4 = P3 + l4 * np.array([math.cos(a4), math.sin(a4)])
        a5 = math.atan2(foot[1] - P4[1], foot[0] - P4[0])
        cand = (_wrap(a3 - a4), _wrap(a4 - a5))
        ref = 0.4 if prev is None else prev
        if best is None or abs(cand[1] - ref) < abs(best[1] - ref):
            best = cand
    return best


def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def _in_theta(p_u: Polynomial, theta0: float, dtheta: float) -> np.ndarray:
    """Coefficients in theta, highest first, of p((theta - theta0) / dtheta)."""
    return p_u(Polynomial([-theta0 / dtheta, 1.0 / dtheta])).coef[::-1]


def zone_set(robot: Robot, x: Sequence[float], degree: int = 8) -> ConstraintSet | None:
    """The zone family's set (module docstring), None when the foot path is out of the leg's reach."""
    th0, q20, q30, D, dth, q2e, q3e, step, b2, b3, c, H, p = x
    u = np.linspace(-0.2, 1.2, 85)
    th = th0 + dth * u
    q2 = q20 + (q2e - q20) * u + 4 * b2 * u * (1 - u)
    q3 = q30 + (q3e - q30) * u + 4 * b3 * u * (1 - u)
    uc = np.clip(u, 0.0, 1.0)
    fx = D + step * (3 * uc**2 - 2 * uc**3)
    fy = 4 * c * u * (1 - u) + H * 4**p * (uc * (1 - uc)) ** p
    q45 = np.zeros((u.size, 2))
    prev = None
    for k in range(u.size):
        r = _ik(robot, np.array([th[k], q2[k], q3[k], 0.0, 0.0]), np.array([fx[k], fy[k]]), prev,
                clamp=not 0.0 <= u[k] <= 1.0)
        if r is None:
            return None
        q45[k] = r
        prev = r[1]
    rows = []
    for vals, deg in ((q2, 2), (q3, 2), (q45[:, 0], degree), (q45[:, 1], degree)):
        pu = Polynomial.fit(u, vals, deg, domain=[-0.2, 1.2], window=[-0.2, 1.2]).convert()
        co = np.zeros(degree + 1)
        ct = _in_theta(pu, th0, dth)
        co[degree + 1 - ct.size:] = ct
        rows.append(co)
    return polynomial_constraints(np.array(rows), name="C")


def zone_gait(x: Sequence[float], robot: Robot) -> Gait | None:
    cs = zone_set(robot, x)
    if cs is None:
        return None
    return Gait({"C": cs}, (Segment("C", start_theta=x[0], until="touchdown"),
                            Segment("C", mirrored=True, until="touchdown")), name="robust search: zone family")


def _around(x0: Sequence[float], d_theta: float, d_joint: float) -> list[tuple[float, float]]:
    out = []
    for i, v in enumerate(x0):
        w = d_theta if i in (0, 5, 10, 15) else d_joint
        out.append((v - w, v + w))
    return out


ZONE_X0 = [2.90, 0.45, 2.30, 0.44, -0.25, 0.35, 2.50, 0.08, 0.0, 0.0, 0.004, 0.04, 4.0]
ZONE_BOUNDS = [(2.70, 3.05), (-0.1, 1.0), (1.6, 2.9), (0.36, 0.52), (-0.45, -0.10), (-0.2, 1.0), (1.6, 2.9),
               (0.04, 0.12), (-0.3, 0.3), (-0.3, 0.3), (0.0, 0.01), (0.015, 0.08), (3.0, 8.0)]


@dataclass(frozen=True)
class Family:
    bounds: list[tuple[float, float]]
    x0: list[float]
    build: Callable[[Sequence[float], Robot], Gait | None]


FAMILIES = {
    "thesis": Family(_around(_thesis_x(), 0.04, 0.12), _thesis_x(), lambda x, r: thesis_gait(x)),
    "through": Family(_around(_thesis_x(), 0.04, 0.12) + [(0.003, 0.012)], _thesis_x() + [0.008],
                      lambda x, r: through_gait(x)),
    "zone": Family(ZONE_BOUNDS, ZONE_X0, zone_gait),
}


# --- the score -----------------------------------------------------------------------------------------

@dataclass
class Evaluation:
    score: float
    rate: float
    kinds: Counter
    terms: dict[str, float]
    nominal: GaitResult | None = None
    verdicts: list[Verdict] | None = None


def _alpha_guide(robot: Robot, gait: Gait, dth: float) -> float:
    """A guide for a design whose nominal step does not solve, in [0, 7]: how near alpha of eq. (12) comes
    to zero over the first set's designed span (relative to its largest |alpha|), plus how much of
    W = -int alpha gamma dtheta (~ L^2 / 2, L = alpha dtheta/dt: zero again at a turning point, when
    beta = alpha' / 2) is left at the span's end, relative to its largest value; and a little for the
    span (so that the failures' scores do not tie); plus the fraction of the span's first 70 % where W <= 0
    (from rest the motion would not go the designed way)."""
    seg = gait.segments[0]
    th0 = float(seg.start_theta)  # type: ignore[arg-type]
    th = th0 + dth * np.linspace(0.0, 1.0, 61)
    a, _, g = coefficients(robot, gait.constraint_set(seg), th).unactuated
    r = float(np.min(a * np.sign(a[0])) / max(float(np.max(np.abs(a))), 1e-12))
    W = -np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] * g[1:] + a[:-1] * g[:-1]) * np.diff(th))])
    left = float(W[-1] / max(float(np.max(np.abs(W))), 1e-12))
    backward = float(np.mean(W[1:43] <= 0))  # from rest it does not move the designed way (u <= 0.7)
    return float(min(5.0, max(0.0, 0.2 - r) / 0.1) + min(1.0, abs(left)) + backward + 0.01 * abs(dth))


def _rest_xc(nominal: GaitResult) -> list[float]:
    """x_c [m] from the stance foot where a segment starts or ends at rest."""
    out = []
    for s in nominal.segments:
        q = s.profile.q
        xc = s.robot.com(q[[0, -1]])[:, 0] - s.robot.joint_positions(q[[0, -1]])[:, 0, 0]
        if abs(s.swing.dtheta0) < 1e-9:
            out.append(float(xc[0]))
        if abs(s.swing.dtheta[-1]) < 1e-6:
            out.append(float(xc[1]))
    return out


def lowest_joint(nominal: GaitResult) -> float:
    """The lowest knee or hip (points P1..P4) over the nominal gait [m]."""
    return min(float(np.min(s.robot.joint_positions(s.profile.q)[:, 1:-1, 1])) for s in nominal.segments)


def evaluate(robot: Robot, family: Family, x: Sequence[float], robots: list[Robot], xc_min: float = 0.0
             ) -> Evaluation:
    """The score of design x (module docstring); never raises."""
    with np.errstate(all="ignore"):
        gait = family.build(x, robot)
    if gait is None:
        return Evaluation(BIG + 2, 0.0, Counter(), {"build": 1.0})
    try:
        with np.errstate(all="ignore"):
            nominal = compute_gait(robot, gait, samples=101)
    except (SemiQuadError, ValueError) as e:  # a bare ValueError: a NaN speed
        if not isinstance(e, SemiQuadError):
            NAN_SPEED.append(np.asarray(x, dtype=float).copy())
        well = _alpha_guide(robot, gait, x[4]) if family is FAMILIES["zone"] else 5.0
        return Evaluation(BIG / 2 + well, 0.0, Counter(), {"compute_gait": 1.0, str(e)[:60]: 0.0})
    tau = max(float(np.max(np.abs(s.profile.tau))) for s in nominal.segments)
    lift = max(float(np.max(s.profile.swing_foot[:, 1])) for s in nominal.segments)
    margin = min(double_support_margins(robot, nominal))
    steps = min(float(s) for s in nominal.step_lengths)
    reach = 1.0
    if family is FAMILIES["zone"]:  # the front step must run its designed span: end at u >= 0.7
        reach = (nominal.segments[0].swing.theta_end - x[0]) / x[4]
    span = min(abs(s.swing.theta_end - s.swing.theta0) for s in nominal.segments)
    rests = _rest_xc(nominal)
    hard = 10.0 * (max(0.0, 0.7 - reach) + sum(max(0.0, xc_min - abs(v)) for v in rests) + max(0.0, 0.01 - span)
                   + max(0.0, 0.04 - steps) + max(0.0, 0.015 - lift) + max(0.0, 0.02 - lowest_joint(nominal)))
    hard += 0.1 * len(nominal.report.failures)
    own = verdict(robot, nominal)  # also a step's last segment must land, within the walk's tolerance
    hard += 0.0 if own.ok else 1.0 + own.badness
    terms = {
        # the nominal report ok, every segment >= 10 mrad, step >= 0.04 m, lift >= 15 mm, knees/hips >= 20 mm
        "structure": 0.0 if hard <= 0 else 3.0 + hard,
        "torque": 0.05 * max(0.0, tau - TAU_SOFT),
        "support margin": 5.0 * max(0.0, 0.005 - margin),
        # a guide: the COM at least 30 mm off the stance foot at every rest point (the plants' own x_c
        # there is ~10 mm (std) off the design's, `sensitivity`)
        "x_c at rests": 0.2 * float(np.mean([max(0.0, 0.03 - abs(v)) / 0.03 for v in rests])),
    }
    vs = []
    for p in robots:
        try:
            with np.errstate(all="ignore"):
                vs.append(verdict(p, nominal))
        except SemiQuadError:
            vs.append(Verdict(False, "dynamics", 0.9, math.nan, math.nan))
    rate = sum(v.ok for v in vs) / len(vs)
    score = float(np.mean([v.badness for v in vs])) + sum(terms.values())
    return Evaluation(score, rate, Counter(v.kind for v in vs), terms, nominal, vs)


def describe(robot: Robot, family: Family, x: Sequence[float], robots: list[Robot], label: str) -> Evaluation:
    ev = evaluate(robot, family, x, robots)
    print(f"{label}: pass rate {ev.rate:.2f} on {len(robots)} robots, kinds {dict(ev.kinds)}, score {ev.score:.4f}")
    print("  small terms: " + ", ".join(f"{k} {v:.3g}" for k, v in ev.terms.items()))
    if ev.nominal is not None and ev.verdicts is not None:
        n = ev.nominal
        tau = max(float(np.max(np.abs(s.profile.tau))) for s in n.segments)
        gaps = np.array([v.gap for v in ev.verdicts], dtype=float)
        shorts = np.array([v.shortfall for v in ev.verdicts], dtype=float)
        print(f"  nominal: report ok {n.report.ok} {[c.line() for c in n.report.failures][:3]}, period "
              f"{n.period:.3f} s, step lengths {np.round(n.step_lengths, 4).tolist()}, max |tau| {tau:.2f} N m, "
              f"support margins {np.round(1e3 * np.array(double_support_margins(robot, n)), 1).tolist()} mm, "
              f"lowest knee/hip {1e3 * lowest_joint(n):.1f} mm")
        for s in n.segments:
            xs, lever, spread = sensitivity(s, robots)
            print(f"    {s.label}: theta {s.swing.theta0:.4f} -> {s.swing.theta_end:.4f} rad ({s.swing.end}), "
                  f"dtheta_end {s.swing.dtheta[-1]:.4f}, foot max {1e3 * np.max(s.profile.swing_foot[:, 1]):.1f} mm; "
                  f"x_c {1e3 * xs[0]:.1f} -> {1e3 * xs[1]:.1f} mm, lever {lever:.1f} rad/m, plants' x_c at the "
                  f"end {1e3 * spread:.1f} mm (std) off")
        why = Counter(f"{v.kind}: {v.reason.split(':')[-1].strip()[:40]}" for v in ev.verdicts if not v.ok)
        for k, cnt in why.most_common(4):
            print(f"    {cnt} x {k}")
        print(f"  landing gaps [mm]: median {1e3 * np.nanmedian(gaps):.2f}, max {1e3 * np.nanmax(gaps):.2f}; "
              f"worst shortfall [mrad]: max {1e3 * np.nanmax(shorts):.2f}")
    print("  x = " + ",".join(f"{v:.6f}" for v in x))
    return ev


def sensitivity(seg, robots: list[Robot]) -> tuple[tuple[float, float], float, float]:
    """Why a turning point moves on another robot. Along a set, L = alpha dtheta/dt (angular momentum
    about the stance foot) and dL/dt = -M g x_c, so a rest-to-rest segment turns where
    int_theta0^theta_t alpha x_c dtheta = 0; a plant whose x_c is off by a constant d [m] turns
    d * lever [rad] away, lever = int alpha dtheta / (alpha x_c)(theta_t) [rad/m]. Returns x_c [m] at
    the segment's start and end (from the stance foot), the lever, and the std over ``robots`` of their
    x_c in the segment's end pose minus the design robot's [m]."""
    sw, prof = seg.swing, seg.profile
    xc = seg.robot.com(prof.q)[:, 0] - seg.robot.joint_positions(prof.q)[:, 0, 0]
    a = np.asarray(sw.coefficients.alpha, dtype=float).reshape(len(sw.theta), -1)[:, 0]
    lever = float(abs(np.trapezoid(a, sw.theta) / (a[-1] * xc[-1])))
    q_end = prof.q[-1]
    mirrored = seg.segment.mirrored
    offs = []
    for r in robots:
        model = hind_step_robot(r)[0] if mirrored else r
        offs.append(float(model.com(q_end)[0]) - float(seg.robot.com(q_end)[0]))
    return (float(xc[0]), float(xc[-1])), lever, float(np.std(offs))


def walk_check(robot: Robot, family: Family, x: Sequence[float]) -> str:
    """Does the walk's design accept the gait on the nominal robot (design_walk's verdict)."""
    from semiquad.walk import design_walk

    gait = family.build(x, robot)
    if gait is None:
        return "no gait"
    try:
        plan = design_walk(robot, compute_gait(robot, gait, samples=101))
    except SemiQuadError as e:
        return f"design_walk refused: {type(e).__name__}: {e}"
    return f"design_walk accepted: {len(plan.controllers)} controllers, {plan.riccati_methods}"


def search(robot: Robot, family: Family, robots: list[Robot], args: argparse.Namespace) -> np.ndarray:
    lo, hi = np.array(family.bounds).T
    t0 = time.perf_counter()
    best = [math.inf]

    def f(x: np.ndarray) -> float:
        v = evaluate(robot, family, np.clip(x, lo, hi), robots, args.xc_min).score
        best[0] = min(best[0], v)
        return v if math.isfinite(v) else BIG * 2

    gen = [0]

    def cb(intermediate_result) -> None:
        gen[0] += 1
        if gen[0] % 5 == 0:
            print(f"  gen {gen[0]}: best {intermediate_result.fun:.4f} ({time.perf_counter() - t0:.0f} s)", flush=True)

    rng = np.random.default_rng(args.seed)
    npop = args.popsize * len(lo)
    pop = lo + (hi - lo) * rng.random((npop, len(lo)))
    pop[0] = np.clip(family.x0, lo, hi)
    r = differential_evolution(f, family.bounds, seed=args.seed, maxiter=args.maxiter, init=pop, tol=0.0,
                               atol=0.0, polish=False, updating="immediate", workers=1, callback=cb)
    print(f"DE: best {r.fun:.4f} after {r.nfev} evaluations, {time.perf_counter() - t0:.0f} s", flush=True)
    return np.clip(r.x, lo, hi)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", choices=sorted(FAMILIES), default="zone")
    ap.add_argument("--robots", type=int, default=20, help="robots the search scores on")
    ap.add_argument("--confirm", type=int, default=50, help="robots the best design is confirmed on")
    ap.add_argument("--maxiter", type=int, default=40)
    ap.add_argument("--popsize", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--x", type=str, default=None, help="evaluate this comma-separated design only")
    ap.add_argument("--xc-min", type=float, default=0.0,
                    help="make |x_c| >= this [m] at every rest point part of the structure (the search only)")
    ap.add_argument("--decompose", action="store_true",
                    help="also the pass rate with one group of factors (m, Iy, com, l) perturbed alone")
    ap.add_argument("--walk", action="store_true", help="also ask design_walk whether it accepts the design")
    args = ap.parse_args()
    robot = Robot.load()
    family = FAMILIES[args.family]
    robots = plants(robot, args.robots)
    if args.x is not None:
        x = np.array([float(v) for v in args.x.split(",")])
    else:
        describe(robot, family, family.x0, robots, f"{args.family} start design")
        x = search(robot, family, robots, args)
    describe(robot, family, x, robots, f"{args.family} design, search robots")
    describe(robot, family, x, plants(robot, args.confirm), f"{args.family} design, confirmation")
    if args.decompose:
        for only in ("m", "Iy", "com", "l"):
            ev = evaluate(robot, family, x, plants(robot, args.confirm, only=only))
            sd = [sensitivity(g, plants(robot, args.confirm, only=only))[2] for g in ev.nominal.segments[:1]] \
                if ev.nominal is not None else [math.nan]
            print(f"  only {only} perturbed: pass rate {ev.rate:.2f}, kinds {dict(ev.kinds)}, plants' x_c at the "
                  f"first segment's end {1e3 * sd[0]:.1f} mm (std) off")
    if NAN_SPEED:
        print(f"  {len(NAN_SPEED)} designs met a NaN speed in compute_gait; the first: "
              + ",".join(f"{v:.6f}" for v in NAN_SPEED[0]))
    if args.walk:
        print("  " + walk_check(robot, family, x))


if __name__ == "__main__":
    main()
