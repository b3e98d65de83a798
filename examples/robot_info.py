"""Load a robot file and evaluate its model at one pose: M, C dq + G, energies, the swing foot.

    python examples/robot_info.py [ROBOT.toml]

The pinned chain of single support (eq. 4) with the mass matrix of eq. (27), the Christoffel
Coriolis matrix of eq. (6) and the potential of eq. (28).
"""

from __future__ import annotations

import argparse

import numpy as np

from semiquad.model import DEFAULT_ROBOT, Robot


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("robot", nargs="?", default=str(DEFAULT_ROBOT))
    args = ap.parse_args(argv)
    robot = Robot.load(args.robot)
    p = robot.params
    print(f"{p.name}: {robot.n} links, total mass {sum(p.m):.3f} kg, lengths {np.round(p.l, 4).tolist()} m")
    q = np.full(robot.n, 0.3) + np.r_[np.pi / 2, np.zeros(robot.n - 1)]
    dq = np.linspace(0.1, 0.5, robot.n)
    M = robot.mass_matrix(q)
    print(f"M(q) symmetric: {np.allclose(M, M.T)}, smallest eigenvalue {np.linalg.eigvalsh(M)[0]:.4g}")
    print(f"C(q, dq) dq + G(q) = {np.round(robot.coriolis(q, dq) @ dq + robot.gravity(q), 4).tolist()}")
    print(f"K = {robot.kinetic_energy(q, dq):.5f} J, V = {robot.potential_energy(q):.5f} J")
    print(f"swing foot at {np.round(robot.joint_positions(q)[-1], 4).tolist()} m")


if __name__ == "__main__":
    main()
