"""Step optimisation (thesis section 4.2.2): C1 fixed, the switch and the second set free.

A front step starts from rest with the elevating set C1 (eq. 37 by default). It switches at
theta_s = theta0 + s (theta_t - theta0) along C1's swing (theta_t its turning point; s = 1 switches
at dtheta = 0, as the thesis's gait does) to a second set that runs to the swing foot's touchdown:

* ``second="linear"``: phi(theta) = C1(theta_s) + K (theta - theta_s), eq. (36) through the switch
  configuration (continuous there by construction); free: s and the slopes K (n-1 values).
* ``second="cubic"``: a cubic per joint from C1(theta_s) to an explicit end configuration q_e with
  the swing foot on the ground at the given step length (the swing leg's q4, q5 solved by inverse
  kinematics from theta_e = q_e1, q_e2, q_e3); free: s, whichever of theta_e, q_e2, q_e3 are not
  fixed, and the cubic's deviation from the straight line at 1/3 and 2/3 of the way (2 per joint).

Criteria (minimised; weighted sum): ``max_speed_sum`` max_t sum_i |dq_i| [rad/s];
``impact_speed`` |vertical swing-foot speed| at touchdown [m/s]; ``reach`` minus the swing foot's
greatest forward position [m]; ``step_length`` |step length - target| [m]; ``com_margin`` minus the
least horizontal distance of the centre of mass inside the feet at the step's start and touchdown [m]
(:func:`com_margin`: a double support can only carry a pose whose COM lies between the feet, and
only with a margin when the feet's contact is compliant, docs/mujoco.md).

Constraints (a design that violates one scores PENALTY and more, so any feasible design beats any
infeasible one): the feasibility report of :func:`~semiquad.vhc.gait.compute_gait` (contact, friction,
clearance = robot above the ground, joint ranges and speed limits = the thesis's sanity checks,
torques, continuity at the switch; touchdown velocity by the gait's step kind, ``Gait.step``), and the step kind:
a ``leap`` must reach touchdown (or turn with the foot within LAND_TOL = 2 mm of the ground); a
``balanced`` step must too, and must be abortable there (from
rest at touchdown the second set rocks back: its reduced dynamics accelerate away from the ground).
Optional: ``min_com_margin`` (:func:`com_margin` >= it) and ``min_joint_height`` (the knees and hips
at least that high along the step; the report checks only the swing foot).

:func:`optimize_step` runs scipy's differential evolution (seeded) or a seeded random search (the
benchmark's peer) with ``progress(fraction, message)`` after each generation and a ``cancel``
:class:`threading.Event` looked at between generations (:mod:`semiquad.progress`); a cancelled run
returns the best design found so far (``interrupted``). The result converts to a gait file
(:meth:`StepResult.document`).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Literal, cast

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.optimize import differential_evolution

from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.progress import Progress, cancelled, report
from semiquad.synthesis.step_problem import CRITERIA, OptimizeError, StepProblem
from semiquad.vhc.constraints import ConstraintSet, linear_constraints, polynomial_constraints
from semiquad.vhc.feasibility import LAND_TOL  # a second set that turns with the foot this close has landed
from semiquad.vhc.gait import (
    C2_DEFINITION,
    Gait,
    GaitError,
    GaitResult,
    Segment,
    compute_gait,
)
from semiquad.vhc.gaitfile import GaitDocument
from semiquad.vhc.reduced import ReducedDynamicsError, acceleration, half_swing

__all__ = ["CRITERIA", "OptimizeError", "StepEvaluation", "StepEvaluator", "StepProblem", "StepResult", "com_margin",
           "optimize_step"]

PENALTY = 1e3


@dataclass(frozen=True)
class StepEvaluation:
    """One design: its score, criteria values, feasibility and (if it ran) the gait result."""

    x: NDArray[np.float64] = field(repr=False)
    score: float
    feasible: bool
    criteria: dict[str, float]
    reasons: tuple[str, ...]
    gait: Gait | None = field(default=None, repr=False)
    result: GaitResult | None = field(default=None, repr=False)


class StepEvaluator:
    """Builds and scores designs of a :class:`StepProblem` for one robot (C1's swing computed once)."""

    def __init__(self, robot: Robot, problem: StepProblem):
        if problem.c1.n != robot.n:
            raise OptimizeError(f"C1 has {problem.c1.n} coordinates, the robot {robot.n}")
        self.robot = robot
        self.problem = problem
        sw = half_swing(robot, problem.c1, problem.c1_theta0)
        if sw.end != "turning":
            raise OptimizeError(f"C1 does not turn from theta0 = {problem.c1_theta0} (ended by {sw.end!r})")
        self.theta_t = sw.theta_end
        self.foot0 = robot.swing_foot(problem.c1.q(problem.c1_theta0))

    # --- designs ------------------------------------------------------------------------------------

    def theta_switch(self, s: float) -> float:
        return self.problem.c1_theta0 + float(s) * (self.theta_t - self.problem.c1_theta0)

    def second_set(self, x: npt.ArrayLike) -> ConstraintSet:
        """The second constraint set of design x (raises OptimizeError when the end is unreachable)."""
        p = self.problem
        x = np.asarray(x, dtype=float)
        th_s = self.theta_switch(x[0])
        q_s = p.c1.q(th_s)
        if p.second == "linear":
            d = -0.1
            return linear_constraints(th_s, q_s[1:], th_s + d, q_s[1:] + x[1:] * d, name="C2")
        k = 1
        ends = []
        for v in (p.end_theta, p.end_q2, p.end_q3):
            if v is None:
                ends.append(float(x[k]))
                k += 1
            else:
                ends.append(float(v))
        q_e = self.end_configuration(*ends)
        bends = x[k:].reshape(-1, 2)
        th_e = q_e[0]
        nodes = th_s + (th_e - th_s) * np.array([0.0, 1 / 3, 2 / 3, 1.0])
        rows = []
        for i in range(1, p.c1.n):
            line = q_s[i] + (q_e[i] - q_s[i]) * np.array([0.0, 1 / 3, 2 / 3, 1.0])
            line[1:3] += bends[i - 1]
            rows.append(np.polyfit(nodes, line, 3))
        return polynomial_constraints(np.array(rows), name="C2")

    def end_configuration(self, theta_e: float, q2: float, q3: float) -> NDArray[np.float64]:
        """q_e with the swing foot at (foot0_x + step_length, 0): q4, q5 by two-link inverse kinematics."""
        r = self.robot
        l4, l5 = r.params.l[3], r.params.l[4]
        q = np.array([theta_e, q2, q3, 0.0, 0.0])
        P3 = r.joint_positions(q)[3]
        T = np.array([self.foot0[0] + self.problem.cubic_step_length, 0.0])
        v = T - P3
        d = float(np.hypot(*v))
        c = (l4**2 + d**2 - l5**2) / (2 * l4 * d)
        if not (-1.0 <= c <= 1.0):
            raise OptimizeError(f"end configuration unreachable: hip to foot {d:.4f} m, leg {l4 + l5:.4f} m")
        a3 = theta_e - q2 - q3
        ref = cast(list[float], C2_DEFINITION["phi0"])[3]  # the thesis's touchdown knee angle picks the branch
        branches = []
        for sgn in (1.0, -1.0):
            a4 = math.atan2(v[1], v[0]) + sgn * math.acos(c)
            P4 = P3 + l4 * np.array([math.cos(a4), math.sin(a4)])
            a5 = math.atan2(*(T - P4)[::-1])
            q4 = _wrap(a3 - a4)
            q5 = _wrap(a4 - a5)
            branches.append((q4, q5))
        q[3], q[4] = min(branches, key=lambda b: abs(b[1] - ref))  # the first of equals, as before
        return q

    def gait(self, x: npt.ArrayLike) -> Gait:
        p = self.problem
        x = np.asarray(x, dtype=float)
        c2 = self.second_set(x)
        if x[0] >= 1.0 - 1e-9:
            s0 = Segment("C1", until="turning", start_theta=p.c1_theta0)
        else:
            s0 = Segment("C1", until="theta", theta_switch=self.theta_switch(x[0]), start_theta=p.c1_theta0)
        crit = ", ".join(f"{k} x {w:g}" for k, w in p.criteria.items())
        notes = (f"semiquad optimize: {p.kind} step, {p.second} second set; criteria {crit}; "
                 f"parameters {dict(zip(p.names(), np.round(x, 6).tolist()))}")
        return Gait({"C1": p.c1.with_name("C1"), "C2": c2}, (s0, Segment("C2", until="touchdown")),
                    mu=p.mu, name=f"optimised {p.kind} step", notes=notes, step=p.kind)

    # --- scoring ------------------------------------------------------------------------------------

    def evaluate(self, x: npt.ArrayLike) -> StepEvaluation:
        """Score design x (never raises for a bad design: it scores >= PENALTY instead)."""
        p = self.problem
        x = np.asarray(x, dtype=float)
        try:
            g = self.gait(x)
            res = compute_gait(self.robot, g)
        except (OptimizeError, ReducedDynamicsError, GaitError, SemiQuadError) as e:
            return StepEvaluation(x, PENALTY * 10, False, {}, (str(e),))
        seg1 = res.segments[1]
        prof = [s.profile for s in res.segments]
        fails = list(res.report.failures)  # the one verdict: the gait's report (its step kind decides touchdown)
        reasons = [c.line() for c in fails]
        sw = seg1.swing
        foot_end = prof[1].swing_foot[-1]
        landed = sw.end == "touchdown" or (sw.end == "turning" and abs(foot_end[1]) <= LAND_TOL)
        viol = 0.0
        if not landed:
            viol += 100.0 * abs(float(foot_end[1]))
            reasons.append(f"no touchdown: the second set ended by {sw.end!r} with the foot "
                           f"{1e3 * foot_end[1]:.1f} mm up")
        if p.second == "cubic" and landed:
            q_end = seg1.constraints.q(sw.theta_end)
            want = self.foot0[0] + p.cubic_step_length
            if abs(self.robot.swing_foot(q_end)[0] - want) > 2e-3:
                reasons.append(f"touchdown {self.robot.swing_foot(q_end)[0] - self.foot0[0]:.4f} m out, "
                               f"not at the explicit step length {p.step_length:.4f} m")
        if p.kind == "balanced" and landed:
            back = float(acceleration(self.robot, seg1.constraints, sw.theta_end, 0.0))
            if back * sw.direction >= 0:
                reasons.append("not abortable: from rest at touchdown the second set does not rock back")
        margin = com_margin(self.robot, prof[0].q[0], prof[1].q[-1])
        if p.min_com_margin is not None and margin < p.min_com_margin:
            viol += 100.0 * (p.min_com_margin - margin)
            reasons.append(f"centre of mass {1e3 * margin:.1f} mm inside the feet at the start or touchdown, "
                           f"expected >= {1e3 * p.min_com_margin:.1f} mm")
        if p.min_joint_height is not None:
            low = min(float(np.min(self.robot.joint_positions(q)[1:-1, 1])) for pr in prof for q in pr.q)
            if low < p.min_joint_height:
                viol += 100.0 * (p.min_joint_height - low)
                reasons.append(f"a knee or hip {1e3 * low:.1f} mm above the ground, expected >= "
                               f"{1e3 * p.min_joint_height:.1f} mm")
        values = {
            "com_margin": -margin,
            "max_speed_sum": float(max(np.max(np.sum(np.abs(pr.dq), axis=1)) for pr in prof)),
            "impact_speed": float(abs(prof[1].swing_foot_velocity[-1, 1])),
            "reach": -float(max(np.max(pr.swing_foot[:, 0]) for pr in prof) - self.foot0[0]),
            "step_length": abs(res.step_lengths[0] - p.target_step_length) if p.target_step_length is not None else 0.0,
        }
        score = float(sum(w * values[k] for k, w in p.criteria.items()))
        feasible = not reasons
        if not feasible:
            viol += sum(min(abs(c.margin), 10.0) for c in fails)
            score = PENALTY * (1 + len(reasons)) + viol + min(abs(score), PENALTY - 1)
        return StepEvaluation(x, score, feasible, values, tuple(reasons), g, res)

    def thesis_x0(self) -> NDArray[np.float64]:
        """A start like the thesis's gait: switch at C1's turning point into C2 (eq. 38)."""
        p = self.problem
        c2_definition = C2_DEFINITION
        c2 = linear_constraints(**c2_definition)
        if p.second == "linear":
            return np.clip(np.r_[1.0, c2.coeffs[1:, 0]], *np.array(p.bounds()).T)
        x = [1.0]
        for v, e in zip((p.end_theta, p.end_q2, p.end_q3), (c2_definition["theta0"], *c2_definition["phi0"][:2])):
            if v is None:
                x.append(e)
        x += [0.0] * (2 * (p.c1.n - 1))
        return np.clip(np.array(x), *np.array(p.bounds()).T)


def com_margin(robot: Robot, *poses: npt.ArrayLike) -> float:
    """The least horizontal distance of the centre of mass inside the two feet over the given pinned
    poses q (n,) [rad] (both feet on the ground there): min over poses of min(x_c - x_rear, x_fore - x_c)
    [m], the feet P_0 (stance) and P_n (swing) in x order, so that a hind step's mirrored chain counts
    the same way. Negative: the COM is outside the feet (the thesis gait's start and touchdown: -4.9
    and -8.9 mm, behind the stance foot). At rest the swing foot then carries W margin / l of the
    weight W (feet l apart)."""
    out = math.inf
    for q in poses:
        P = robot.joint_positions(q)
        x = float(robot.com(q)[0])
        rear, fore = sorted((float(P[0, 0]), float(P[-1, 0])))
        out = min(out, x - rear, fore - x)
    return out


def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


@dataclass(frozen=True)
class StepResult:
    """The best design found, how the run went, and the gait it makes."""

    best: StepEvaluation
    iterations: int
    evaluations: int
    interrupted: bool
    history: tuple[tuple[int, float], ...]  # (iteration, best score so far)
    elapsed: float  # [s]
    method: str
    seed: int
    names: tuple[str, ...]

    @property
    def score(self) -> float:
        return self.best.score

    @property
    def feasible(self) -> bool:
        return self.best.feasible

    @property
    def x(self) -> NDArray[np.float64]:
        return self.best.x

    def document(self, robot_file: str | None = None, robot_sha256: str | None = None) -> GaitDocument:
        """The best design as a gait file document (raises OptimizeError if none could be built)."""
        if self.best.gait is None:
            raise OptimizeError(f"no design could be built: {'; '.join(self.best.reasons)}")
        return GaitDocument(self.best.gait, robot_file, robot_sha256)


def optimize_step(
    robot: Robot,
    problem: StepProblem,
    *,
    method: Literal["de", "random"] = "de",
    seed: int = 0,
    maxiter: int = 30,
    popsize: int = 10,
    x0: npt.ArrayLike | None | Literal["thesis"] = "thesis",
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    target_score: float | None = None,
) -> StepResult:
    """Optimise a step (see the module docstring).

    Args:
        method: 'de' (scipy differential evolution) or 'random' (uniform samples in the bounds).
        seed: seeds either method (the same seed gives the same run).
        maxiter: generations; one generation evaluates popsize x len(x) designs (random search
            evaluates as many per "iteration").
        x0: a design put into the initial population ('thesis': :meth:`StepEvaluator.thesis_x0`).
        progress: ``progress(fraction, message)`` after every iteration (generation).
        cancel: a threading.Event; once set the run stops after the current iteration.
        target_score: stop as soon as a feasible design scores at most this.
    Returns:
        The best design seen over all evaluations (also when stopped early: ``interrupted``).
    """
    ev = StepEvaluator(robot, problem)
    bounds = problem.bounds()
    lo, hi = np.array(bounds).T
    state = _SearchState()
    history: list[tuple[int, float]] = []
    t0 = time.perf_counter()

    def f(x: NDArray[np.float64]) -> float:
        e = ev.evaluate(x)
        state.n += 1
        if state.best is None or e.score < state.best.score:
            state.best = e
        return e.score

    def after_iteration() -> bool:
        state.it += 1
        assert state.best is not None  # an iteration ends after at least one evaluation
        best = state.best.score
        history.append((state.it, best))
        feasible = "feasible" if state.best.feasible else "infeasible"
        report(progress, state.it / maxiter, f"iteration {state.it} of {maxiter}: best score {best:.6g} ({feasible})")
        stop = cancelled(cancel)
        if target_score is not None and state.best.feasible and best <= target_score:
            return True
        state.stopped |= stop
        return stop

    start = None
    if isinstance(x0, str) and x0 == "thesis":
        start = ev.thesis_x0()
    elif x0 is not None:
        start = np.clip(np.asarray(x0, dtype=float), lo, hi)
    if method not in ("de", "random"):
        raise OptimizeError(f"method: expected 'de' or 'random', found {method!r}")
    if not cancelled(cancel):
        if method == "de":
            differential_evolution(
                f, bounds, seed=seed, maxiter=maxiter, popsize=popsize, polish=False, tol=0.0, atol=0.0,
                init="latinhypercube", x0=start, updating="immediate",
                callback=lambda intermediate_result: after_iteration(),
            )
        elif method == "random":
            rng = np.random.default_rng(seed)
            per = popsize * len(bounds)
            if start is not None:
                f(start)
            for _ in range(maxiter):
                for x in lo + (hi - lo) * rng.random((per, len(bounds))):
                    f(x)
                if after_iteration():
                    break
    else:
        state.stopped = True
    if state.best is None:
        state.best = ev.evaluate(start if start is not None else (lo + hi) / 2)
    return StepResult(state.best, state.it, state.n, state.stopped, tuple(history),
                      time.perf_counter() - t0, method, seed, tuple(problem.names()))


@dataclass
class _SearchState:
    """What optimize_step's objective and iteration callback share: the best design, the counts."""

    best: StepEvaluation | None = None
    n: int = 0  # evaluations
    it: int = 0  # iterations
    stopped: bool = False
