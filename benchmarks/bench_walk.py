"""Benchmark of the walk (issues 8 and 14): one gait step on the 7-DOF model, the controller's design.

Caches are warmed before anything is timed: both controllers are designed and one step is walked
untimed (the gait, the orbits, the compiled plant, the gain schedules); its double-support plans
warm-start the timed steps' (``simulate_walk(warm_starts=)``, a copy per timed step). Every timing is the median of
several runs, and each row's ratio is value / baseline, both measured in this run (``target``: the
ratio issue 14 asks for). The walk's entry points pin BLAS to one thread themselves
(:func:`semiquad.blas.single_threaded_blas`); the "default BLAS" rows call them without that pin
(their undecorated ``__wrapped__`` functions) under the default thread count, to show what it buys.

* One step (single supports C1, C2 under the transverse controllers, the impact, the double support
  to lift-off; ~7.3 s simulated) against a MuJoCo loop over the same simulated time on the same
  chain: the pinned 5-link MJCF of :meth:`semiquad.model.robot.Robot.to_mjcf` (RK4, 1 ms), one
  ``mj_step`` per millisecond, its torques written every step (issue 14: <= 2x, and <= 0.4 s).
  Wall time on this shared 2-core machine swings with the other jobs; the CPU-time rows
  (``time.process_time``) of the same runs show the work itself.
* The transverse controller's torque for one state: the walk's
  :class:`semiquad.control.gain_schedule.GainSchedule` against ``TransverseController.torque``.
* The hybrid controller's design (per-segment orbits and linearizations, step jumps, the Riccati
  sweeps with jump conditions) against the per-segment design, both warm.

Run: ``python -m benchmarks walk``.
"""

from __future__ import annotations

import contextlib
import statistics
import time

import numpy as np

from semiquad.blas import blas_limit, blas_threads, single_threaded_blas
from semiquad.walk import design_walk, simulate_walk

RUNS = 5


def _timed(f, runs: int = RUNS) -> tuple[float, float]:
    """Median wall and CPU time [s] of ``runs`` calls."""
    wall, cpu = [], []
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        f()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def _timed_pair(f, g, runs: int = RUNS) -> tuple[tuple[float, float], tuple[float, float]]:
    """Median wall and CPU time [s] of f and of g, their calls alternated so that both see the same
    load on the shared machine."""
    out: list[list[float]] = [[], [], [], []]
    for _ in range(runs):
        for k, h in enumerate((f, g)):
            t, c = time.perf_counter(), time.process_time()
            h()
            out[2 * k].append(time.perf_counter() - t)
            out[2 * k + 1].append(time.process_time() - c)
    m = [statistics.median(v) for v in out]
    return (m[0], m[1]), (m[2], m[3])


def _mujoco_loop(robot, q0, dq0, steps: int):
    """A MuJoCo RK4 loop at 1 ms on the pinned chain: ``steps`` calls of mj_step, torques set each step."""
    import mujoco

    mj = mujoco.MjModel.from_xml_string(robot.to_mjcf())
    if mj.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4 or abs(mj.opt.timestep - 1e-3) > 1e-15:
        raise RuntimeError("the exported MJCF is expected to run RK4 at 1 ms")
    data = mujoco.MjData(mj)
    u = np.zeros(mj.nu)

    def loop():
        mujoco.mj_resetData(mj, data)
        data.qpos[:], data.qvel[:] = q0, dq0
        for _ in range(steps):
            data.ctrl[:] = u
            mujoco.mj_step(mj, data)

    return loop


@contextlib.contextmanager
def _unpinned():
    """(simulate_walk, design_walk) without their own BLAS pin (walk_from's too) inside the block."""
    import semiquad.walk.simulate as sim

    pinned = sim.walk_from
    sim.walk_from = pinned.__wrapped__
    try:
        yield simulate_walk.__wrapped__, design_walk.__wrapped__
    finally:
        sim.walk_from = pinned


def _modes(default: int):
    """(label, context giving (simulate_walk, design_walk)) for BLAS pinned and default."""

    @contextlib.contextmanager
    def pinned():
        yield simulate_walk, design_walk

    @contextlib.contextmanager
    def unpinned():
        with blas_limit(default), _unpinned() as fs:
            yield fs

    return (("BLAS pinned to 1 thread", pinned), (f"default BLAS ({default} threads), unpinned", unpinned))


def _rows_step(walk, plan, warm, label: str, mj_loop, sim_time: float) -> list[dict]:
    (t_walk, c_walk), (t_mj, c_mj) = _timed_pair(lambda: walk(plan, 1, warm_starts=dict(warm)), mj_loop)
    what = f"MuJoCo RK4 loop at 1 ms over the same {sim_time:.2f} s simulated, pinned 5-link chain"
    return [
        {
            "name": f"walk: one step on the 7-DOF model, wall time [{label}]",
            "value": t_walk, "unit": "s", "baseline": what, "baseline_value": t_mj,
            "ratio": t_walk / t_mj, "target": 2.0, "target_value": 0.4,
        },
        {
            "name": f"walk: one step on the 7-DOF model, CPU time [{label}]",
            "value": c_walk, "unit": "s", "baseline": what + " (CPU time)", "baseline_value": c_mj,
            "ratio": c_walk / c_mj, "target": 2.0,
        },
    ]


def run() -> list[dict]:
    with single_threaded_blas():  # warm every cache, untimed
        design_walk(controller="segments")
        plan = design_walk()
        warm: dict = {}  # the double-support plans of the untimed step warm-start the timed ones
        res = simulate_walk(plan, 1, warm_starts=warm)
    if res.status != "ok":
        raise RuntimeError(f"the benchmark's step failed: {res.summary}")
    sim_time = float(res.t[-1] - res.t[0])
    seg = plan.gait.segments[0]
    mj_loop = _mujoco_loop(plan.robot, seg.profile.q[0], seg.profile.dq[0], round(sim_time / 1e-3))
    mj_loop()
    default = blas_threads()
    rows: list[dict] = []
    for label, mode in _modes(default):
        with mode() as (walk, _):
            rows += _rows_step(walk, plan, warm, label, mj_loop, sim_time)

    # the controller's torque for one state near the orbit
    ctrl = plan.controllers[0]
    fast = plan.schedule(0)
    assert fast is not None
    rng = np.random.default_rng(0)
    q, dq = ctrl.orbit.state(0.3 * ctrl.orbit.period)
    q, dq = q + rng.normal(0, 0.02, q.shape), dq + rng.normal(0, 0.05, dq.shape)
    k = 2000
    with single_threaded_blas():
        t_fast = _timed(lambda: [fast.torque(0.0, q, dq) for _ in range(k)])[0] / k
        t_ref = _timed(lambda: [ctrl.torque(0.0, q, dq) for _ in range(k // 10)])[0] / (k // 10)
    rows.append({
        "name": "walk: transverse controller torque, one state (gain_schedule)", "value": 1e6 * t_fast,
        "unit": "us", "baseline": "TransverseController.torque", "baseline_value": 1e6 * t_ref,
        "ratio": t_fast / t_ref,
    })

    for label, mode in _modes(default):
        with mode() as (_, design):
            t_seg = _timed(lambda: design(controller="segments"), 3)[0]
            t_hyb = _timed(design, 3)[0]
        rows.append({
            "name": "walk: design of the hybrid controller (switch and step jumps, Riccati with jump "
            f"conditions) [{label}]",
            "value": t_hyb, "unit": "s", "baseline": "one periodic Riccati controller per segment",
            "baseline_value": t_seg, "ratio": t_hyb / t_seg, "target": 4.0,
        })
    return rows
