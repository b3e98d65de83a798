"""Find the equilibria of the reduced dynamics on a constraint set and classify them (eq. 35).

    python examples/equilibria.py [--set C1] [--lo 2.7] [--hi 3.1]

On a set, gamma(theta) = 0 is a rest point of eq. (12); it is a centre (stable, the set rocks
around it) where d/dtheta (gamma / alpha) > 0 and a saddle otherwise.
"""

from __future__ import annotations

import argparse

import semiquad as sq
from semiquad.vhc.reduced import coefficients, equilibria


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--set", default="C1", choices=sorted(sq.thesis_sets()))
    ap.add_argument("--lo", type=float, default=2.7)
    ap.add_argument("--hi", type=float, default=3.1)
    args = ap.parse_args(argv)
    robot = sq.Robot.load()
    cs = sq.thesis_sets()[args.set]
    found = equilibria(robot, cs, args.lo, args.hi)
    print(f"{args.set}: {len(found)} equilibria in [{args.lo}, {args.hi}] rad")
    for e in found:
        alpha, beta, gamma = coefficients(robot, cs, e.theta).unactuated
        print(f"  theta = {e.theta:.5f} rad: {'centre (stable)' if e.stable else 'saddle (unstable)'}, "
              f"alpha = {float(alpha):.4f}, gamma = {float(gamma):.1e}")


if __name__ == "__main__":
    main()
