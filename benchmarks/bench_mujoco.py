"""The walk in MuJoCo (issue 15) against real time and against the own-model walk, same run.

Both walk the first single support of the shipped plan and its double support until the MuJoCo
walk ends (it slips in the first double support, docs/mujoco.md): rows are simulated seconds per
wall-clock second of each, and their ratio, with the double-support plan warm-started from an
untimed walk (``warm_starts=``) and, for MuJoCo, also cold. BLAS pinned to one thread.
Run: ``python -m benchmarks mujoco``.
"""

from __future__ import annotations

import time


def run() -> list[dict]:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return []
    from semiquad.blas import single_threaded_blas
    from semiquad.engine import walk_mujoco
    from semiquad.walk import design_walk, simulate_walk

    with single_threaded_blas():
        plan = design_walk()
        cold = walk_mujoco(plan, 1)  # its double-support plan cold, as a walk's first step of each kind
        warm_mj: dict = {}
        walk_mujoco(plan, 1, warm_starts=warm_mj)
        r = walk_mujoco(plan, 1, warm_starts=dict(warm_mj))
        rtf_mj = r.real_time_factor
        warm_own: dict = {}
        simulate_walk(plan, 1, warm_starts=warm_own)
        t0 = time.perf_counter()
        own = simulate_walk(plan, 1, warm_starts=dict(warm_own))
        wall_own = time.perf_counter() - t0
        rtf_own = float(own.t[-1]) / wall_own
    return [
        {"name": "MuJoCo walk, 1 kHz, simulated s per wall s (double-support plan warm-started)", "value": rtf_mj,
         "unit": "x real time", "baseline": "own-model walk (1 step, warm-started)", "baseline_value": rtf_own,
         "ratio": rtf_mj / rtf_own},
        {"name": "MuJoCo walk, 1 kHz, simulated s per wall s (double-support plan cold)",
         "value": cold.real_time_factor, "unit": "x real time", "baseline": "the same walk warm-started",
         "baseline_value": rtf_mj, "ratio": cold.real_time_factor / rtf_mj},
        {"name": "MuJoCo walk, wall time per simulated second", "value": r.wall_time / r.sim_time, "unit": "s/s",
         "baseline": "issue target (20x real time)", "baseline_value": 0.05,
         "ratio": 0.05 / (r.wall_time / r.sim_time)},
    ]
