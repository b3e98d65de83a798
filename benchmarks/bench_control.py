"""Benchmarks of the periodic Riccati solvers and the closed loop.

* Every solver (one-shot, orthogonal iteration, backward integration) on C1's transverse
  linearization at several resolutions: the error of P(t) over the WHOLE period (max over the grid of
  ||P - P_ref||_F / ||P_ref||_F against a one-shot reference on a 3200-step grid, checked against
  backward integration at rtol 1e-12) against the solve time; and the same on an exact problem of
  tests/_riccati_exact.py (m = 9) against its exact P(t). Each row's ratio is its time over the
  backward integration's time at the tightest tolerance, measured in the same run.
* Both with BLAS pinned to one thread (threadpoolctl) and with the default thread count.
* Closed-loop simulation of 4 periods from a small offset vs the PD controller (the overhead).
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from semiquad.control.closed_loop import simulate, start_state
from semiquad.control.controller import TransverseController
from semiquad.control.pd import ConstraintPD
from semiquad.control.riccati import solve_backward, solve_one_shot, solve_orthogonal
from semiquad.control.transverse import transverse_linearization
from semiquad.model.robot import Robot
from semiquad.vhc.gait import thesis_sets
from semiquad.vhc.orbit import periodic_orbit
from tests._riccati_exact import exact_family, relative_error

REF_STEPS = 3200


def _timed(f, repeats: int = 1):
    """(f's result, the median wall time of ``repeats`` calls after one untimed warm-up call) [s]."""
    out = f()
    if repeats == 1:
        t0 = time.perf_counter()
        out = f()
        return out, time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def _solvers():
    for n in (100, 200, 400):
        yield f"one-shot {n} steps", lambda s, n=n: solve_one_shot(s, s.Q_, s.R_, steps=n)
        yield f"orthogonal {n} steps", lambda s, n=n: solve_orthogonal(s, s.Q_, s.R_, steps=n)
    for rtol in (1e-6, 1e-8, 1e-10):
        yield f"backward rtol {rtol:g}", lambda s, r=rtol: solve_backward(s, s.Q_, s.R_, steps=400, rtol=r, tol=10 * r)


class _WithWeights:
    def __init__(self, system, Q, R):
        self._s, self.Q_, self.R_ = system, Q, R
        self.period = system.period

    def A(self, t):
        return self._s.A(t)

    def B(self, t):
        return self._s.B(t)


def _rows(problem: str, system, exact_P, threads: str) -> list[dict]:
    results = []
    for name, f in _solvers():
        sol, dt = _timed(lambda f=f: f(system), 5 if "backward" not in name else 3)
        results.append((name, sol, dt))
    base = results[-1][2]
    rows = []
    for name, sol, dt in results:
        err = float(relative_error(sol.P, exact_P(sol.t)).max())
        rows.append(dict(name=f"{problem}: {name} [{threads}]", value=dt, unit="s", baseline="backward rtol 1e-10",
                         baseline_value=base, ratio=dt / base, error_over_period=err, periods=sol.periods))
    return rows


def run() -> list[dict]:
    robot = Robot.load()
    orbit = periodic_orbit(robot, thesis_sets()["C1"], 2.895)
    lin = transverse_linearization(orbit)
    ref = solve_one_shot(lin, steps=REF_STEPS)
    check = solve_backward(lin, Q=ref.Q, R=ref.R, steps=REF_STEPS, rtol=1e-12, tol=1e-11)
    ref_vs_backward = float(relative_error(check.P, ref.P).max())

    def ref_P(t):
        return ref.cost_matrix(t)  # exact at the reference grid, which contains every grid below

    c1 = _WithWeights(lin, ref.Q, ref.R)
    pb = exact_family()[4]
    ex = _WithWeights(pb, pb.Q, pb.R)
    rows = [dict(name="C1 reference: one-shot 3200 steps vs backward rtol 1e-12, over the period",
                 value=ref_vs_backward, unit="rel. error")]
    for threads, limit in (("BLAS 1 thread", 1), ("BLAS default", None)):
        with threadpool_limits(limits=limit):
            rows += _rows("C1", c1, ref_P, threads)
            rows += _rows(f"exact {pb.name}", ex, pb.exact_P, threads)
    one = solve_one_shot(lin, steps=400)
    ctl = TransverseController(orbit, lin, one, "projection")
    off = np.zeros(robot.n)
    off[1] = 0.05
    q0, dq0 = start_state(orbit, q_offset=off)
    _, t_sim = _timed(lambda: simulate(orbit, ctl, q0, dq0, periods=4.0))
    _, t_pd = _timed(lambda: simulate(orbit, ConstraintPD(robot, orbit.cs), q0, dq0, periods=4.0))
    rows.append(dict(name="closed loop 4 periods C1", value=t_sim, unit="s", baseline="PD on the constraints, same run",
                     baseline_value=t_pd, ratio=t_sim / t_pd, target=2.0))
    return rows


if __name__ == "__main__":  # pragma: no cover
    for row in run():
        print(row)
