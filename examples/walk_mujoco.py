"""Walk the shipped gait in MuJoCo: the library's controllers in MuJoCo's loop, fed only measurements.

    python examples/walk_mujoco.py [--steps 2] [--noise 0] [--delay] [--seed 0]

The floating robot is exported as MJCF (spherical feet, friction cone mu); the controllers run at
1 kHz on measured joint angles and contact forces, with optional Gaussian sensor noise and a
one-sample delay. Prints each step's length against the gait's and the real-time factor.
"""

from __future__ import annotations

import argparse

import semiquad as sq
from semiquad.engine import walk_mujoco


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--noise", type=float, default=0.0, help="std of the angle noise [rad]")
    ap.add_argument("--delay", action="store_true", help="the controller sees the previous sample")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    plan = sq.design_walk()
    walk = walk_mujoco(plan, args.steps, noise=args.noise, delay=args.delay, seed=args.seed)
    factor = walk.sim_time / walk.wall_time
    print(f"status {walk.status}: {walk.reason}; "
          f"{walk.sim_time:.2f} s simulated in {walk.wall_time:.2f} s ({factor:.1f}x real time)")
    for s in walk.steps:
        print(f"  step {s.index}: length {1e3 * s.step_length:.2f} mm (gait {1e3 * s.nominal_step_length:.2f} mm), "
              f"largest torque {s.max_torque:.1f} N m")


if __name__ == "__main__":
    main()
