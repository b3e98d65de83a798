"""Benchmarks of motion synthesis, both sides measured in the same run.

* Sweep throughput [designs/s] of a 48-design grid around C1 on a pool of 2 processes, against the
  same pool size 1 (ratio = speed-up, value / baseline). Pools are warmed up first (each worker
  loads the generated model once), so the rows measure steady throughput.
* Optimisation time to a score [s]: a feasible leap step scoring <= -0.12 on
  reach + 0.1 x impact speed (a reach of about 12 cm), by differential evolution against seeded
  random search on the same evaluation budget (ratio = baseline / value; if the random search does
  not get there its time is its whole budget).
"""

from __future__ import annotations

import concurrent.futures as cf
import time

import numpy as np

import semiquad as sq
from semiquad.synthesis.optimize import StepProblem, optimize_step
from semiquad.synthesis.sweep import grid, run_sweep

TARGET = -0.12  # score of -reach [m] + 0.1 x impact speed [m/s] of a feasible leap step
CRITERIA = {"reach": 1.0, "impact_speed": 0.1}


def _throughput(robot, names, D, workers: int) -> float:
    with cf.ProcessPoolExecutor(max_workers=workers) as ex:
        run_sweep(robot, names, D[: 2 * workers], executor=ex, chunk=1)  # warm up every worker
        t0 = time.perf_counter()
        run_sweep(robot, names, D, executor=ex, chunk=4)
        return len(D) / (time.perf_counter() - t0)


def run() -> list[dict]:
    robot = sq.Robot.load()
    names, D = grid({"thetap": np.linspace(2.83, 2.89, 8), "phip_q3": np.linspace(2.55, 2.85, 6)})
    one = _throughput(robot, names, D, 1)
    two = _throughput(robot, names, D, 2)
    rows = [dict(name="sweep throughput, 2 processes (48 designs)", value=two, unit="designs/s",
                 baseline="1 process", baseline_value=one, ratio=two / one)]
    kw = dict(seed=0, maxiter=10, popsize=4, target_score=TARGET)
    de = optimize_step(robot, StepProblem(criteria=CRITERIA), method="de", **kw)
    rs = optimize_step(robot, StepProblem(criteria=CRITERIA), method="random", **kw)
    reached = lambda r: r.feasible and r.score <= TARGET  # noqa: E731
    rows.append(dict(
        name=f"leap step to score {TARGET} (reach + 0.1 impact), differential evolution"
             + ("" if reached(de) else " (NOT reached)"),
        value=de.elapsed, unit="s",
        baseline="random search" + ("" if reached(rs) else " (not reached: whole budget)"),
        baseline_value=rs.elapsed, ratio=rs.elapsed / de.elapsed,
        evaluations=de.evaluations, baseline_evaluations=rs.evaluations, score=de.score, baseline_score=rs.score,
    ))
    return rows
