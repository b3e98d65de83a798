"""One studio edit of a constraint set against straightforward baselines measured in the same run.

An edit: rebuild the linear constraints (eq. 36), alpha/beta/gamma on a grid, the reduced orbit
(closed form, eqs. 21-22), torques, stance forces and the feasibility report.
Baselines: (a) the same pipeline with alpha, beta, gamma evaluated point by point in a Python loop;
(b) time integration of eq. (12) with solve_ivp (what a MATLAB ode45 script does) plus the same
torques/forces/feasibility.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import semiquad as sq
from semiquad.vhc import reduced as rd
from semiquad.vhc.constraints import linear_constraints
from semiquad.vhc.feasibility import check_profile
from semiquad.vhc.gait import C1_DEFINITION
from semiquad.vhc.profile import profile


def _edit(robot, theta0):
    cs = linear_constraints(theta0, C1_DEFINITION["phi0"], C1_DEFINITION["thetap"], C1_DEFINITION["phip"])
    sw = rd.half_swing(robot, cs, theta0)
    return check_profile(profile(robot, cs, sw), robot.params.limits)


class _PointLoopRobot:
    """Delegates to a Robot but evaluates M, C, G one state at a time (the per-point baseline)."""

    def __init__(self, robot):
        self._r = robot
        self.n = robot.n
        self.params = robot.params

    def __getattr__(self, name):
        return getattr(self._r, name)

    def _loop(self, f, *args):
        a0 = np.asarray(args[0])
        if a0.ndim == 1:
            return f(*args)
        return np.stack([f(*(np.asarray(a)[i] for a in args)) for i in range(a0.shape[0])])

    def mass_matrix(self, q):
        return self._loop(self._r.mass_matrix, q)

    def coriolis(self, q, dq):
        return self._loop(self._r.coriolis, q, dq)

    def gravity(self, q):
        return self._loop(self._r.gravity, q)

    def _stacked(self, f, q, d1, d2):
        q, d1, d2 = (np.asarray(a, dtype=float) for a in (q, d1, d2))
        if q.ndim == 1:
            return f(q, d1, d2)
        parts = [f(q[i], d1[i], d2[i]) for i in range(q.shape[0])]
        cols = [np.stack(col) for col in zip(*parts)]
        kind = type(parts[0])
        return kind(*cols) if kind is not tuple else tuple(cols)  # a NamedTuple or a plain tuple

    def reduced_terms(self, q, d1, d2):  # the fused batch kernels, one point per call
        return self._stacked(self._r.reduced_terms, q, d1, d2)

    def curve_terms(self, q, d1, d2):
        return self._stacked(self._r.curve_terms, q, d1, d2)


def _edit_ivp(robot, theta0):
    cs = linear_constraints(theta0, C1_DEFINITION["phi0"], C1_DEFINITION["thetap"], C1_DEFINITION["phip"])
    m = rd.integrate(robot, cs, theta0, stop_at=("turning",), rtol=1e-8, atol=1e-10)
    dd = rd.acceleration(robot, cs, m.theta, m.dtheta)
    sw = rd.HalfSwing(theta0, 0.0, 1, float(m.theta[-1]), float(m.t[-1]), "turning", m.t, m.theta, m.dtheta, dd)
    return check_profile(profile(robot, cs, sw), robot.params.limits)


def _times(f, k):
    out = []
    for i in range(k):
        t = time.perf_counter()
        f(i)
        out.append(time.perf_counter() - t)
    return out


def run() -> list[dict]:
    robot = sq.Robot.load()
    slow = _PointLoopRobot(robot)
    thetas = 2.895 + 1e-3 * np.sin(np.arange(60))  # a slider being dragged
    _edit(robot, thetas[0])
    ours = _times(lambda i: _edit(robot, thetas[i]), 60)
    loop = _times(lambda i: _edit(slow, thetas[i]), 5)
    ivp = _times(lambda i: _edit_ivp(robot, thetas[i]), 5)
    med = statistics.median(ours)
    p95 = float(np.percentile(ours, 95))
    return [
        dict(name="studio edit of one set (median)", value=1e3 * med, unit="ms",
             baseline="per-point alpha/beta/gamma loop", baseline_value=1e3 * statistics.median(loop),
             ratio=statistics.median(loop) / med),
        dict(name="studio edit of one set (p95)", value=1e3 * p95, unit="ms",
             baseline="solve_ivp time integration (rtol 1e-8)", baseline_value=1e3 * statistics.median(ivp),
             ratio=statistics.median(ivp) / med),
    ]
