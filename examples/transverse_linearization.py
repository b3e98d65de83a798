"""The transverse linearization of C1's rocking orbit (eqs. 58-60): A(t), B(t) and its open loop.

    python examples/transverse_linearization.py [--samples 400]

x_perp = [I, y, dy] has 2n - 1 = 9 coordinates; the open-loop monodromy matrix of
dx_perp/dt = A(t) x_perp has one multiplier 1 per y (the double integrators) and a11's.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.integrate import solve_ivp

import semiquad as sq
from semiquad.control import transverse_linearization


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=400)
    args = ap.parse_args(argv)
    robot = sq.Robot.load()
    orbit = sq.periodic_orbit(robot, sq.thesis_sets()["C1"], 2.895)
    lin = transverse_linearization(orbit, samples=args.samples)
    T, n = lin.period, lin.n_states
    A0, B0 = lin.A(0.25 * T), lin.B(0.25 * T)
    print(f"period {T:.4f} s; x_perp has {n} states, v has {lin.n_inputs} inputs")
    print(f"at t = T/4: a11 = {A0[0, 0]:.4f}, |a12| = {np.linalg.norm(A0[0, 1:5]):.4f}, "
          f"|b1| = {np.linalg.norm(B0[0]):.4f}")
    rhs = lambda t, x: (lin.A(t) @ x.reshape(n, n)).ravel()  # noqa: E731
    Phi = solve_ivp(rhs, (0.0, T), np.eye(n).ravel(), rtol=1e-10, atol=1e-12).y[:, -1].reshape(n, n)
    print("open-loop |multipliers|: " + ", ".join(f"{m:.4g}" for m in np.sort(np.abs(np.linalg.eigvals(Phi)))))


if __name__ == "__main__":
    main()
