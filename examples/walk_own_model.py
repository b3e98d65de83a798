"""Walk the shipped gait on the 7-DOF model with one controller for the whole gait cycle.

    python examples/walk_own_model.py [--steps 2] [--offset 0.02] [--seed 1]

``design_walk`` builds the hybrid transverse controller (jump maps at the switching surfaces and
touchdowns); ``simulate_walk`` runs single supports, rigid impacts and closed-chain double supports
on the floating model (eqs. 23-24, 29), starting from random offsets of the actuated joints.
"""

from __future__ import annotations

import argparse

import numpy as np

import semiquad as sq
from semiquad.walk import lifting_offset


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--offset", type=float, default=0.02, help="std of the start offsets [rad]")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    plan = sq.design_walk()
    print(f"hybrid cycle multiplier {abs(plan.hybrid.multipliers[0]):.1e}, jumps {plan.hybrid.kinds}")
    rng = np.random.default_rng(args.seed)
    offset = lifting_offset(plan, np.r_[0.0, rng.normal(0.0, args.offset, plan.robot.n - 1)])
    walk = sq.simulate_walk(plan, args.steps, q_offset=offset)
    print(f"status {walk.status}, {len(walk.steps)} steps")
    for row in walk.table():
        print(f"  step {row['index']}: length {1e3 * row['step_length']:.2f} mm, "
              f"single support {row['single_support_time']:.3f} s, |x_perp| at touchdown {row['x_perp_touchdown']:.1e}")


if __name__ == "__main__":
    main()
