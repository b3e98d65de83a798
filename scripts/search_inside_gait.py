"""Research search (docs/mujoco.md, "Why the thesis gait is this sensitive"): a front step whose COM
lies well inside the feet at both double-support ends (start of C1, touchdown of C2), every knee and hip
above the ground.

    python scripts/search_inside_gait.py [--seeds 0 1] [--maxiter 150] [--popsize 8] [--polish 300] [--staged]
        [--x X1,X2,... | --x0 X1,X2,...] [--margin 0.03] [--joint 0.02] [--min-step 0.05] [--tau-max 20] [--mu 0.6]
        [--robust 50] [--walk 10]

The step: C1 from rest at the start pose (both feet down; q4, q5 by inverse kinematics with the front
foot D ahead of the hind foot) to its turning point; C2 from rest at that pose to its turning point,
which must be the touchdown (front foot on the ground, step ahead). Every joint q2..q5 of each set is
a cubic in theta through the segment's end poses and two interior values (the straight line's values
at 1/3 and 2/3 plus a free bend): C1 through the start pose and a designed switch pose at theta_s (the
dynamics decide where C1 really turns; C2 starts exactly there), C2 from that turning pose to the
designed touchdown pose at theta_e. Parameters (29): theta0, q2, q3, D | theta_s - theta0, q2..q5 at
the switch | step, theta_e - theta0, q2, q3 at touchdown | 8 bends of C1 | 8 bends of C2.

Penalised (each violation scaled, summed): a segment whose theta moves < 10 mrad or whose alpha
comes within 20 % of zero (the closed form is not resolved there: a time integration meets alpha = 0);
the swing foot never 10 mm up; COM margin < --margin at the start and touchdown; a knee or hip below
--joint over the step; the swing foot below the ground (1 mm tolerance) before touchdown, or more than
2 mm off the ground at C2's turning point; no rest-to-rest half orbit (a set that does not turn within
0.6 rad); Fy < 0.5 N or |Fx|/Fy > 0.6 at the stance foot; |tau| > 20 N m; |dq| > 6 rad/s; step <
--min-step; C1 turning far outside its designed theta range. A feasible design scores -min(COM
margins) [m] (below 0). Differential evolution (workers=1, seeded; --staged: C1 alone first, then C2
with C1 fixed) then a local DE on all 29 parameters (population within 2 % of the range).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.synthesis.optimize import com_margin
from semiquad.vhc.constraints import ConstraintSet, polynomial_constraints
from semiquad.vhc.gait import Gait, Segment, compute_gait
from semiquad.vhc.profile import MotionProfile, profile
from semiquad.vhc.reduced import half_swing, integrate

BOUNDS = (
    [(2.55, 3.10), (-0.2, 1.4), (1.4, 3.1), (0.36, 0.54)]  # start: theta0, q2, q3, D [m]
    + [(-0.25, 0.25), (-0.4, 1.6), (1.0, 3.2), (-0.6, 1.6), (-0.6, 2.2)]  # switch: dtheta_s, q2..q5
    + [(0.05, 0.13), (-0.3, 0.3), (-0.2, 1.4), (1.4, 3.1)]  # touchdown: step [m], dtheta_e, q2, q3
    + [(-0.6, 0.6)] * 16  # bends of C1 then C2: per joint q2..q5, at 1/3 and 2/3
)
NAMES = (["theta0", "q2_0", "q3_0", "D", "dth_s", "q2_s", "q3_s", "q4_s", "q5_s", "step", "dth_e", "q2_e",
          "q3_e"] + [f"b{c}_q{i}_{k}" for c in (1, 2) for i in range(2, 6) for k in (1, 2)])
BIG = 1e3


@dataclass(frozen=True)
class Requirements:
    """What a design must meet: COM margin, knee/hip height, step length [m], torque [N m], friction."""

    margin: float = 0.03
    joint: float = 0.02
    min_step: float = 0.05
    tau_max: float = 20.0
    mu: float = 0.6


@dataclass
class Design:
    """One evaluated design: the score, the penalty's parts (name -> scaled violation) and measures."""

    score: float
    parts: dict[str, float]
    measures: dict[str, float]
    sets: tuple[ConstraintSet, ConstraintSet] | None = None
    start: tuple[float, float] | None = None  # (theta0, C2's start theta)


def leg_ik(robot: Robot, theta: float, q2: float, q3: float, foot_x: float) -> np.ndarray | None:
    """The pose (n,) with the swing foot at (foot_x, 0): q4, q5 from the front hip by two-link inverse
    kinematics (the branch of the thesis's knee, q5 nearest 0.3 rad), None when out of reach."""
    l4, l5 = robot.params.l[3], robot.params.l[4]
    q = np.array([theta, q2, q3, 0.0, 0.0])
    P3 = robot.joint_positions(q)[3]
    v = np.array([foot_x, 0.0]) - P3
    d = float(np.hypot(*v))
    c = (l4**2 + d**2 - l5**2) / (2 * l4 * d)
    if not -1.0 <= c <= 1.0:
        return None
    a3 = theta - q2 - q3
    best = None
    for sgn in (1.0, -1.0):
        a4 = math.atan2(v[1], v[0]) + sgn * math.acos(c)
        P4 = P3 + l4 * np.array([math.cos(a4), math.sin(a4)])
        a5 = math.atan2(-P4[1], foot_x - P4[0])
        cand = (_wrap(a3 - a4), _wrap(a4 - a5))
        if best is None or abs(cand[1] - 0.3) < abs(best[1] - 0.3):
            best = cand
    q[3], q[4] = best
    return q


def cubic_set(th_a: float, q_a: np.ndarray, th_b: float, q_b: np.ndarray, bends: np.ndarray, name: str
              ) -> ConstraintSet:
    """q2..q5 each a cubic in theta through (th_a, q_a), (th_b, q_b) and the line's values at 1/3, 2/3
    of the way plus bends (4, 2) [rad]; fitted in u = (theta - th_a) / (th_b - th_a), then expanded."""
    u = np.array([0.0, 1 / 3, 2 / 3, 1.0])
    h = th_b - th_a
    rows = []
    for i in range(1, 5):
        vals = q_a[i] + (q_b[i] - q_a[i]) * u
        vals[1:3] += bends[i - 1]
        cu = np.polyfit(u, vals, 3)  # in u, highest first
        rows.append(_in_theta(cu, th_a, h))
    return polynomial_constraints(np.array(rows), name=name)


def _in_theta(cu: np.ndarray, a: float, h: float) -> np.ndarray:
    """Coefficients in theta of p((theta - a) / h), p cubic in u (highest first)."""
    out = np.zeros(4)
    for k, c in enumerate(cu[::-1]):  # c u^k
        term = np.array([1.0])
        for _ in range(k):
            term = np.convolve(term, [1.0 / h, -a / h])
        out[4 - len(term):] += c * term
    return out


def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def lowest_joint(robot: Robot, profiles: list[MotionProfile]) -> float:
    """The lowest knee or hip (points P1..P4) over the profiles [m]."""
    return min(float(np.min(robot.joint_positions(p.q)[:, 1:-1, 1])) for p in profiles)


def evaluate(robot: Robot, x: np.ndarray, req: Requirements, samples: int = 101, c1_only: bool = False
             ) -> Design:
    """Score design x (see the module docstring); never raises. ``c1_only``: score the start pose and
    C1 alone (the C2 parameters unused; the staged search's first stage)."""
    x = np.asarray(x, dtype=float)
    margin = req.margin
    th0, q20, q30, D = x[0:4]
    dth_s, qs = x[4], x[5:9]
    step, dth_e, q2e, q3e = x[9:13]
    b1, b2 = x[13:21].reshape(4, 2), x[21:29].reshape(4, 2)
    q0 = leg_ik(robot, th0, q20, q30, D)
    if q0 is None or abs(dth_s) < 2e-3:
        return Design(BIG * 3, {"start pose": 1.0}, {})
    m0 = com_margin(robot, q0)
    th_s = th0 + dth_s
    c1 = cubic_set(th0, q0, th_s, np.r_[th_s, qs], b1, "C1")
    sw1 = _turning_swing(robot, c1, th0, samples)
    if sw1 is None:
        return Design(BIG * 2 + 10 * max(0.0, margin - m0), {"C1 no turn": 1.0}, {"m0": m0})
    e = (sw1.theta_end - th0) / dth_s
    p1 = profile(robot, c1, sw1)
    parts = {"COM margin start": max(0.0, margin - m0) / 0.01}
    meas = {"m0": m0, "T1": sw1.duration, "th_t": sw1.theta_end, "C1 turn / design": e}
    if c1_only:
        parts.update(_profile_parts(robot, [p1], [sw1], req))
        parts["clearance"] = max(0.0, -1e-3 - float(np.min(p1.swing_foot[1:, 1]))) / 0.005
        parts["lift"] = max(0.0, 0.01 - float(np.max(p1.swing_foot[:, 1]))) / 0.005
        viol = sum(parts.values())
        return Design(10.0 * viol - m0 if viol > 0 else -m0, parts, meas, (c1, c1), (th0, th0))
    th_t, q_t = sw1.theta_end, c1.q(sw1.theta_end)
    foot0 = float(robot.swing_foot(q0)[0])
    qe = leg_ik(robot, th0 + dth_e, q2e, q3e, foot0 + step)
    if qe is None or abs(qe[0] - th_t) < 2e-3:
        return Design(BIG * 1.5, {"end pose": 1.0}, {"m0": m0})
    c2 = cubic_set(th_t, q_t, qe[0], qe, b2, "C2")
    sw2 = _turning_swing(robot, c2, th_t, samples)
    if sw2 is None:
        return Design(BIG + 10 * max(0.0, margin - m0), {"C2 no turn": 1.0}, {"m0": m0})
    p2 = profile(robot, c2, sw2)
    profs = [p1, p2]
    foot_td = p2.swing_foot[-1]
    m_td = com_margin(robot, p2.q[-1])
    clear = float(min(np.min(p1.swing_foot[1:, 1]), np.min(p2.swing_foot[:, 1])))
    step_len = float(foot_td[0] - foot0)
    parts.update(_profile_parts(robot, profs, [sw1, sw2], req))
    parts.update({
        "lift": max(0.0, 0.01 - float(max(np.max(p.swing_foot[:, 1]) for p in profs))) / 0.005,
        "COM margin touchdown": max(0.0, margin - m_td) / 0.01,
        "clearance": max(0.0, -1e-3 - clear) / 0.005,
        "touchdown height": max(0.0, abs(float(foot_td[1])) - 2e-3) / 0.002,
        "step length": max(0.0, req.min_step - step_len) / 0.01,
    })
    viol = sum(parts.values())
    F = np.vstack([p.F for p in profs])
    meas.update({"m_td": m_td, "low": lowest_joint(robot, profs),
                 "ratio": float(np.max(np.abs(F[:, 0]) / np.maximum(F[:, 1], 1e-3))),
                 "tau": float(max(np.max(np.abs(p.tau)) for p in profs)),
                 "dq": float(max(np.max(np.abs(p.dq)) for p in profs)), "clear": clear,
                 "foot_td_y": float(foot_td[1]), "step": step_len, "T2": sw2.duration,
                 "minFy": float(np.min(F[:, 1])), "th_td": sw2.theta_end})
    score = 10.0 * viol - min(m0, m_td) if viol > 0 else -min(m0, m_td)
    return Design(score, parts, meas, (c1, c2), (th0, th_t))


def _turning_swing(robot: Robot, cs: ConstraintSet, theta0: float, samples: int):
    """The half swing from rest at theta0 if it turns (a rest-to-rest half orbit), else None."""
    try:
        sw = half_swing(robot, cs, theta0, samples=samples)
    except SemiQuadError:
        return None
    return sw if sw.end == "turning" else None


def _profile_parts(robot: Robot, profs: list[MotionProfile], swings: list, req: Requirements) -> dict[str, float]:
    """The scaled violations every stage shares: phase span, alpha, joint height, contact, friction,
    torque, joint speed and range."""
    F = np.vstack([p.F for p in profs])
    ratio = float(np.max(np.abs(F[:, 0]) / np.maximum(F[:, 1], 1e-3)))
    tau = float(max(np.max(np.abs(p.tau)) for p in profs))
    dq = float(max(np.max(np.abs(p.dq)) for p in profs))
    lim = robot.params.limits
    qrange = float(min(np.min(np.minimum(p.q - lim.q_min, lim.q_max - p.q)) for p in profs))
    return {
        "phase span": sum(max(0.0, 0.01 - abs(sw.theta_end - sw.theta0)) / 0.005 for sw in swings),
        "alpha near 0": sum(_alpha_penalty(sw) for sw in swings),
        "joint height": max(0.0, req.joint - lowest_joint(robot, profs)) / 0.01,
        "contact Fy": max(0.0, 0.5 - float(np.min(F[:, 1]))) / 1.0,
        "friction": min(max(0.0, ratio - req.mu) / 0.1, 50.0),
        "torque": max(0.0, tau - req.tau_max) / 2.0,
        "joint speed": max(0.0, dq - 6.0) / 1.0,
        "joint range": max(0.0, -qrange) / 0.1,
    }


def _alpha_penalty(sw) -> float:
    """alpha must keep its sign and stay >= 20 % of its largest |value| along a segment (near alpha = 0
    the closed form's turning point is not resolved: a time integration meets the singularity)."""
    a = sw.coefficients.alpha[:, 0]
    r = float(np.min(a * np.sign(a[0])) / np.max(np.abs(a)))
    return max(0.0, 0.2 - r) / 0.1


def verify(robot: Robot, d: Design) -> str:
    """The 4-segment walk gait (front step, then its mirror reversed) through compute_gait's report."""
    if d.sets is None or d.start is None:
        return "no gait"
    c1, c2 = d.sets
    g = Gait({"C1": c1, "C2": c2}, (Segment("C1", start_theta=d.start[0]), Segment("C2"),
                                    Segment("C2", mirrored=True), Segment("C1", mirrored=True)))
    try:
        res = compute_gait(robot, g)
    except SemiQuadError as e:
        return f"compute_gait refused: {e}"
    bad = [c.line() for c in res.report.failures]
    return (f"compute_gait: period {res.period:.3f} s, step lengths {np.round(res.step_lengths, 4).tolist()}, "
            f"failures: {bad if bad else 'none'}")


def describe(robot: Robot, d: Design, x: np.ndarray) -> None:
    m = d.measures
    print(f"  score {d.score:.5g}")
    if m:
        print("  " + ", ".join(f"{k} {v:.4g}" for k, v in m.items()))
    viol = {k: round(v, 4) for k, v in d.parts.items() if v > 0}
    print(f"  violations (scaled): {viol if viol else 'none'}")
    print("  x = " + ",".join(f"{v:.6f}" for v in x))
    print("  " + verify(robot, d))
    print("  " + cross_check(robot, d))


def cross_check(robot: Robot, d: Design) -> str:
    """Each set's turning point and half period by time integration of eq. (12) (solve_ivp) against
    the closed form, and the balance of the angular momentum about the stance foot over each segment:
    int L dt = int alpha dtheta [kg m^2 rad], split into M (x_c dy_c - y_c dx_c) and the centroidal rest."""
    if d.sets is None or d.start is None:
        return "no sets"
    out = []
    for cs, th0 in zip(d.sets, d.start):
        try:
            sw = half_swing(robot, cs, th0, samples=401)
            m = integrate(robot, cs, th0, t_max=20.0, stop_at=("turning",))
        except SemiQuadError as e:
            out.append(f"{cs.name}: {e}")
            continue
        th = sw.theta
        a = sw.coefficients.alpha[:, 0] if sw.coefficients is not None else np.zeros_like(th)
        c = robot.com(cs.q(th))
        total = float(np.trapezoid(a, th))
        point = float(robot.params.m.sum() * (np.trapezoid(c[:, 0], c[:, 1]) - np.trapezoid(c[:, 1], c[:, 0])))
        out.append(f"{cs.name}: turns at {m.theta[-1]:.5f} rad after {m.t[-1]:.4f} s by integration ({m.end}), "
                   f"closed form {sw.theta_end:.5f} rad, {sw.duration:.4f} s; int L dt = {total:.4f} = "
                   f"COM {point:.4f} + centroidal {total - point:.4f} kg m^2 rad; "
                   f"x_c {1e3 * c[0, 0]:.1f} -> {1e3 * c[-1, 0]:.1f} mm, "
                   f"y_c {1e3 * c[0, 1]:.0f} -> {1e3 * c[-1, 1]:.0f} mm")
    return "\n  ".join(out)


class _Progress:
    """DE's callback: a line every 25 generations."""

    def __init__(self, seed: int):
        self.seed, self.gen, self.t0 = seed, 0, time.perf_counter()

    def __call__(self, intermediate_result) -> None:
        self.gen += 1
        if self.gen % 25 == 0:
            print(f"  seed {self.seed} gen {self.gen}: best {intermediate_result.fun:.5g} "
                  f"({time.perf_counter() - self.t0:.0f} s)", flush=True)


C1_IDX = list(range(0, 9)) + list(range(13, 21))  # start, switch, C1's bends
C2_IDX = list(range(9, 13)) + list(range(21, 29))  # touchdown, C2's bends


def search(robot: Robot, args: argparse.Namespace, req: Requirements, seed: int) -> np.ndarray:
    """One seeded run: DE on the free indices (all, or C1 then C2 with --staged), then Powell."""
    lo, hi = np.array(BOUNDS).T
    x = (lo + hi) / 2

    def score(xf: np.ndarray, c1_only: bool = False) -> float:
        with np.errstate(all="ignore"):
            v = evaluate(robot, np.clip(xf, lo, hi), req, c1_only=c1_only).score
        return v if math.isfinite(v) else BIG * 4

    stages = [(C1_IDX, True), (C2_IDX, False)] if args.staged else [(list(range(len(BOUNDS))), False)]
    if args.x0 is not None:  # continue from a design: the local DE only
        x, stages = np.clip(np.array([float(v) for v in args.x0.split(",")]), lo, hi), []
    cb = _Progress(seed)
    for idx, c1_only in stages:
        def f(xi: np.ndarray, idx=idx, c1_only=c1_only) -> float:
            xf = x.copy()
            xf[idx] = xi
            return score(xf, c1_only)

        r = differential_evolution(f, [BOUNDS[i] for i in idx], seed=seed, maxiter=args.maxiter,
                                   popsize=args.popsize, tol=0.0, atol=0.0, polish=False, init="latinhypercube",
                                   updating="immediate", workers=1, callback=cb)
        x[idx] = r.x
        stage = "C1 alone" if c1_only else ("C2, C1 fixed" if args.staged else "all")
        print(f"seed {seed} ({stage}): DE best {r.fun:.5g} after {r.nfev} evaluations, "
              f"{time.perf_counter() - cb.t0:.0f} s", flush=True)
    if args.polish > 0:  # a local DE on all parameters: a population within 2 % of the range around x
        f0 = score(x)
        rng = np.random.default_rng(seed)
        pop = np.clip(x + 0.02 * (hi - lo) * rng.standard_normal((40, len(x))), lo, hi)
        pop[0] = x
        p = differential_evolution(score, BOUNDS, seed=seed, maxiter=args.polish, init=pop, tol=0.0, atol=0.0,
                                   polish=False, updating="immediate", workers=1, mutation=(0.3, 0.7))
        if p.fun < f0:
            x = p.x
        print(f"seed {seed}: local DE {f0:.5g} -> {min(p.fun, f0):.5g} ({p.nfev} evaluations), "
              f"{time.perf_counter() - cb.t0:.0f} s", flush=True)
    return x


def standing_margins(robot: Robot, d: Design, n: int) -> str:
    """The COM margins of the start and touchdown poses (the same joint angles) on the n robots of the
    robustness study (`semiquad robustness`: masses, inertias, COMs +-10 %, lengths +-2 %, seed 0),
    against the thesis gait's: a static measure of which robots could stand in the two poses."""
    from semiquad.engine.robustness import draw_samples, perturbed_params
    from semiquad.vhc.gait import thesis_balanced_gait

    if d.sets is None or d.start is None:
        return "no sets"
    c1, c2 = d.sets
    mine = (c1.q(d.start[0]), c2.q(half_swing(robot, c2, d.start[1]).theta_end))
    th = compute_gait(robot, thesis_balanced_gait()).segments
    out = []
    for name, poses in (("thesis gait", (th[0].profile.q[0], th[1].profile.q[-1])), ("this design", mine)):
        robots = [Robot(perturbed_params(robot.params, s), compiled=False) for s in draw_samples(n, size=0.1)]
        ms = 1e3 * np.array([[com_margin(r, q) for q in poses] for r in robots])
        least = ms.min(axis=1)
        out.append(f"{name}: COM margin on {n} perturbed robots, least of start/touchdown: min {least.min():.1f}, "
                   f"median {np.median(least):.1f} mm; > 0 on {int(np.sum(least > 0))}, >= 5 mm on "
                   f"{int(np.sum(least >= 5))}")
    return "\n  ".join(out)


def walk(robot: Robot, d: Design, steps: int) -> str:
    """The design as the walk's gait (front step, its mirror reversed): `design_walk` with the library's
    defaults, `simulate_walk` on the own model for ``steps`` steps and `walk_mujoco` for one step."""
    from semiquad.engine import walk_mujoco
    from semiquad.walk import design_walk
    from semiquad.walk.simulate import simulate_walk

    if d.sets is None or d.start is None:
        return "no sets"
    c1, c2 = d.sets
    g = Gait({"C1": c1, "C2": c2}, (Segment("C1", start_theta=d.start[0]), Segment("C2"),
                                    Segment("C2", mirrored=True), Segment("C1", mirrored=True)))
    plan = design_walk(robot, compute_gait(robot, g))
    own = simulate_walk(plan, steps)
    mj = walk_mujoco(plan, 1)
    return f"own model, {steps} steps: {own.status}; MuJoCo, 1 step: {mj.status} ({mj.reason})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--maxiter", type=int, default=150, help="DE generations (per stage)")
    ap.add_argument("--popsize", type=int, default=8, help="DE population per parameter")
    ap.add_argument("--polish", type=int, default=300, help="generations of the local DE after (0: none)")
    ap.add_argument("--tau-max", type=float, default=20.0, help="torque limit [N m]")
    ap.add_argument("--mu", type=float, default=0.6, help="friction coefficient")
    ap.add_argument("--staged", action="store_true", help="DE on C1 alone first, then on C2 with C1 fixed")
    ap.add_argument("--margin", type=float, default=0.03, help="least COM margin at both ends [m]")
    ap.add_argument("--joint", type=float, default=0.02, help="least knee/hip height [m]")
    ap.add_argument("--min-step", type=float, default=0.05, help="least step length [m]")
    ap.add_argument("--x", type=str, default=None, help="evaluate this comma-separated design only")
    ap.add_argument("--robust", type=int, default=0, help="with --x: margins on this many perturbed robots")
    ap.add_argument("--walk", type=int, default=0, help="with --x: walk this many steps on the own model")
    ap.add_argument("--x0", type=str, default=None, help="skip the global stages: local DE from this design")
    args = ap.parse_args()
    robot = Robot.load()
    req = Requirements(args.margin, args.joint, args.min_step, args.tau_max, args.mu)
    print(f"requirements: {req}")
    if args.x is not None:
        x = np.array([float(v) for v in args.x.split(",")])
        d = evaluate(robot, x, req)
        describe(robot, d, x)
        if args.robust > 0:
            print("  " + standing_margins(robot, d, args.robust))
        if args.walk > 0:
            print("  " + walk(robot, d, args.walk))
        return
    for seed in args.seeds:
        x = search(robot, args, req, seed)
        print(f"seed {seed}: best design")
        describe(robot, evaluate(robot, x, req), x)


if __name__ == "__main__":
    main()
