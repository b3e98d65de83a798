"""Missed landings and reaches per seed (docs/mujoco.md, "Sensor noise"): 20 MuJoCo steps with
noise and a delay per seed.

    python scripts/missed_landings.py [--noise 1e-4] [--steps 20] [--landing-depth D] [--unbias on|off]
        [--estimate] SEED...

The default here is the raw sensors; the library's default with noise is the state estimate
(``--estimate``).

Prints per seed: the status, the misses and the steps that reached for the ground, the largest step
error of the other steps (its step, counted from 1) and of the steps right after a reach [mm].
"""

from __future__ import annotations

import argparse

from semiquad.engine import walk_mujoco
from semiquad.walk import design_walk


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seeds", type=int, nargs="+")
    ap.add_argument("--noise", type=float, default=1e-4)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--landing-depth", type=float, default=0.0, help="the plan's landing aim [m]")
    ap.add_argument("--unbias", choices=("on", "off", "default"), default="default",
                    help="walk_mujoco(unbias_speed=): default = on unless the plan aims its landings")
    ap.add_argument("--estimate", action="store_true", help="the controller reads the state estimate")
    ap.add_argument("--landing-aim", choices=("knee", "vertical"), default="knee")
    args = ap.parse_args()
    plan = design_walk(landing_depth=args.landing_depth, landing_direction=args.landing_aim)
    unbias = {"on": True, "off": False, "default": None}[args.unbias]
    print("seed  status  misses  reached  max error other [mm] (step)  after a reach [mm]")
    for seed in args.seeds:
        r = walk_mujoco(plan, args.steps, noise=args.noise, delay=True, seed=seed, unbias_speed=unbias,
                        estimate=args.estimate)
        err = [1e3 * abs(s.step_length - s.nominal_step_length) for s in r.steps]
        after = {i for i in range(1, len(r.steps)) if r.steps[i - 1].reached}
        other = max(((e, i) for i, e in enumerate(err) if i not in after), default=(0.0, -1))
        late = max((err[i] for i in after), default=float("nan"))
        misses = sum(s.missed_landings for s in r.steps)
        reached = sum(s.reached for s in r.steps)
        print(f"{seed:4d}  {r.status:6s}  {misses:6d}  {reached:7d}  {other[0]:20.2f} ({other[1] + 1:2d})"
              f"  {late:18.2f}   {r.reason}")


if __name__ == "__main__":
    main()
