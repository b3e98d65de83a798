"""Export a robot as MuJoCo MJCF (pinned chain and floating 7-DOF robot) and as URDF.

    python examples/export_models.py [ROBOT.toml] [-o OUTDIR]

The same as ``semiquad export mjcf|urdf``. The pinned MJCF is checked against the library's own
mass matrix at one pose: MuJoCo's M equals ``Robot.mass_matrix`` to rounding.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np

from semiquad.model import DEFAULT_ROBOT, Robot
from semiquad.model.export import to_floating_mjcf


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("robot", nargs="?", default=str(DEFAULT_ROBOT))
    ap.add_argument("-o", "--outdir", default=".")
    args = ap.parse_args(argv)
    robot = Robot.load(args.robot)
    out = Path(args.outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = {"pinned.xml": robot.to_mjcf(), "floating.xml": to_floating_mjcf(robot.params),
             "robot.urdf": robot.to_urdf()}
    for name, text in files.items():
        (out / name).write_text(text)
        print(f"wrote {out / name} ({len(text)} characters)")
    model = mujoco.MjModel.from_xml_string(files["pinned.xml"])
    data = mujoco.MjData(model)
    q = np.linspace(1.9, 0.3, robot.n)
    data.qpos[:] = q  # the MJCF's joint angles are the robot file's q
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    print(f"MuJoCo M against Robot.mass_matrix: max difference {np.abs(M - robot.mass_matrix(q)).max():.1e}")


if __name__ == "__main__":
    main()
