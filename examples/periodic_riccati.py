"""Solve the periodic Riccati equation (eq. 64) for C1's transverse linearization.

    python examples/periodic_riccati.py [--steps 100]

The stabilising T-periodic P(t) with the shipped weights (``transverse_weights``), the gain
K(t) = R^-1 B' P (eqs. 61, 73), the closed-loop Floquet multipliers and the residual of eq. (64).
"""

from __future__ import annotations

import argparse

import numpy as np

import semiquad as sq
from semiquad.control import solve_periodic_riccati, transverse_linearization, transverse_weights


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=100)
    args = ap.parse_args(argv)
    robot = sq.Robot.load()
    orbit = sq.periodic_orbit(robot, sq.thesis_sets()["C1"], 2.895)
    lin = transverse_linearization(orbit)
    Q, R = transverse_weights(robot.n)
    sol = solve_periodic_riccati(lin, Q, R, steps=args.steps)
    print(f"method {sol.method}, {args.steps} steps over T = {lin.period:.4f} s, "
          f"solved in {sol.solve_time * 1e3:.1f} ms")
    print("closed-loop |multipliers|: " + ", ".join(f"{m:.3g}" for m in np.sort(np.abs(sol.multipliers))[::-1]))
    P0 = sol.P[0]
    print(f"P(0) symmetric positive definite: {np.allclose(P0, P0.T) and np.linalg.eigvalsh(P0)[0] > 0}")
    print(f"max relative residual of eq. (64) over the period: {sol.residual:.2e}, periodicity {sol.periodicity:.1e}")


if __name__ == "__main__":
    main()
