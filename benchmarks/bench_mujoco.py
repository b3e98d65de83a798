"""The walk in MuJoCo against real time and the own-model walk, same run.

All walk one step of the shipped plan (its first single support and double support), with the double-support plan
warm-started from an untimed walk (``warm_starts=``). Rows: simulated seconds per wall-clock second
of the whole walk, of its single-support control samples and of its double-support ones (the
double-support plan, SLSQP at the touchdown, left out: ``WalkResult.timing``), each against
the own-model walk's; the cold walk (its plan not warm-started); the single supports of a walk with
noise 1e-3 and the delay reading the state estimate against the same walk on the raw sensors (both
on the plan with the 1 mm vertical aim; the raw one may fall in its first double support, after
the single support that is timed). Each walk is run three times,
alternating, and the fastest run kept. BLAS pinned to one thread.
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
        warm_own: dict = {}
        simulate_walk(plan, 1, warm_starts=warm_own)
        noisy = design_walk(landing_depth=0.001, landing_direction="vertical")  # the CLI's noisy default
        warm_noisy: dict = {}
        walk_mujoco(noisy, 1, noise=1e-3, delay=True, warm_starts=warm_noisy)
        new, own, est, raw = [], [], [], []
        for _ in range(3):
            new.append(walk_mujoco(plan, 1, warm_starts=dict(warm_mj)))
            t0 = time.perf_counter()
            r = simulate_walk(plan, 1, warm_starts=dict(warm_own))
            own.append(float(r.t[-1]) / (time.perf_counter() - t0))
            est.append(walk_mujoco(noisy, 1, noise=1e-3, delay=True, warm_starts=dict(warm_noisy)))
            raw.append(walk_mujoco(noisy, 1, noise=1e-3, delay=True, estimate=False, warm_starts=dict(warm_noisy)))
    r = max(new, key=lambda x: x.real_time_factor)
    rtf_own = max(own)

    def best(runs, phase):
        return max(x.phase_real_time_factor(phase) for x in runs)

    ss, ds = best(new, "single"), best(new, "double")
    ss_est, ss_raw = best(est, "single"), best(raw, "single")
    own_row = {"baseline": "own-model walk (1 step, warm-started)", "baseline_value": rtf_own}
    return [
        {"name": "MuJoCo walk, 1 kHz, simulated s per wall s (double-support plan warm-started)",
         "value": r.real_time_factor, "unit": "x real time", **own_row, "ratio": r.real_time_factor / rtf_own},
        {"name": "  its single-support samples", "value": ss, "unit": "x real time", **own_row, "ratio": ss / rtf_own},
        {"name": "  its double-support samples (plan excluded)", "value": ds, "unit": "x real time", **own_row,
         "ratio": ds / rtf_own},
        {"name": "  double-support plan at the touchdown (SLSQP, warm-started)",
         "value": r.timing["double_support_planning_wall"], "unit": "s", "baseline": "the cold plan",
         "baseline_value": cold.timing["double_support_planning_wall"],
         "ratio": cold.timing["double_support_planning_wall"] / r.timing["double_support_planning_wall"]},
        {"name": "MuJoCo walk, 1 kHz, simulated s per wall s (double-support plan cold)",
         "value": cold.real_time_factor, "unit": "x real time", "baseline": "the same walk warm-started",
         "baseline_value": r.real_time_factor, "ratio": cold.real_time_factor / r.real_time_factor},
        {"name": "MuJoCo walk, single support, wall time per simulated second", "value": 1.0 / ss, "unit": "s/s",
         "baseline": "target (20x real time)", "baseline_value": 0.05, "ratio": 0.05 * ss},
        {"name": "noise 1e-3 + delay, single-support samples with the state estimate", "value": ss_est,
         "unit": "x real time", "baseline": "the same walk on the raw sensors", "baseline_value": ss_raw,
         "ratio": ss_est / ss_raw},
    ]
