"""Where a MuJoCo walk's control sample goes: wall time per call of the loop's parts, per phase.

Wraps the plant's and the walk plant's per-sample methods (and ``mujoco.mj_step``) with a clock and
walks the shipped plan once warm (BLAS pinned); each time includes the wrapper's own ~0.3 us.
Run: ``python -m benchmarks.mujoco_parts`` (not part of ``python -m benchmarks``: no baseline).
"""

from __future__ import annotations

import collections
import time


def main() -> None:
    import mujoco

    import semiquad.engine.mujoco_walk as mw
    from semiquad.blas import single_threaded_blas
    from semiquad.control.gain_schedule import GainSchedule
    from semiquad.walk import design_walk

    acc: dict = collections.defaultdict(float)
    cnt: collections.Counter = collections.Counter()
    walker: list = []

    def wrap(obj, name: str, label: str) -> None:
        f = getattr(obj, name)

        def g(*a, **k):
            phase = getattr(walker[-1], "phase", "SS") if walker else "SS"
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                acc[phase, label] += time.perf_counter() - t0
                cnt[phase, label] += 1

        setattr(obj, name, g)

    with single_threaded_blas():
        plan = design_walk()
        warm: dict = {}
        mw.walk_mujoco(plan, 1, warm_starts=warm)
        init = mw.MujocoWalkPlant.__init__

        def remember(self, *a, **k):
            init(self, *a, **k)
            walker.append(self)

        mw.MujocoWalkPlant.__init__ = remember  # type: ignore[method-assign]
        for obj, name, label in [
            (mw.MujocoPlant, "measure", "measure"), (mw.MujocoPlant, "foot_forces_floats", "  contact forces"),
            (mw, "stance_floats", "stance coordinates"),
            (GainSchedule, "evaluate", "  gain schedule"), (mw.DoubleSupportController, "command", "  ds command"),
            (mw.MujocoPlant, "advance", "  plant.advance"), (mujoco, "mj_step", "    mj_step"),
            (mw.MujocoWalkPlant, "_advance", "advance, checks and statistics"),
        ]:
            wrap(obj, name, label)
        r = mw.walk_mujoco(plan, 1, warm_starts=dict(warm))
    print(f"{r.status}: {r.sim_time:.3f} s simulated in {r.wall_time:.3f} s; single support "
          f"{r.phase_real_time_factor('single'):.1f}x, double support {r.phase_real_time_factor('double'):.1f}x "
          f"real time, double-support plan {r.timing['double_support_planning_wall']:.3f} s")
    for phase in ("SS", "DS"):
        print(f"{phase}:")
        for (p, label), v in acc.items():
            if p == phase:
                print(f"  {label:24s} {1e6 * v / cnt[p, label]:6.1f} us per call ({cnt[p, label]} calls)")


if __name__ == "__main__":
    main()
