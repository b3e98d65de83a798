"""Sweep two parameters of C1 (eq. 36) on a grid and tabulate period, turning point and feasibility.

    python examples/sweep.py [--points 4] [--workers 1]

The same as ``semiquad sweep`` and the studio's Sweep tab: each design is one linear constraint
set whose half swing from rest, torques, forces and checks are computed (a process pool when
``--workers`` > 1).
"""

from __future__ import annotations

import argparse

import numpy as np

import semiquad as sq
from semiquad.synthesis import grid, run_sweep


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--points", type=int, default=4, help="grid points per parameter")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    robot = sq.Robot.load()
    names, designs = grid({"theta0": np.linspace(2.885, 2.905, args.points),
                           "phi0_q2": np.linspace(0.52, 0.54, args.points)})
    table = run_sweep(robot, names, designs, executor="serial" if args.workers == 1 else None, workers=args.workers)
    period, turn = table.column("period"), table.column("turning")
    print(f"{len(designs)} designs of {', '.join(names)}: {int(table.feasible.sum())} feasible")
    print(f"{'theta0':>8} {'phi0_q2':>8} {'period [s]':>11} {'turn [rad]':>11} feasible")
    for d, p, t, ok in zip(designs, period, turn, table.feasible):
        print(f"{d[0]:8.4f} {d[1]:8.4f} {p:11.4f} {t:11.4f} {'yes' if ok else 'no'}")


if __name__ == "__main__":
    main()
