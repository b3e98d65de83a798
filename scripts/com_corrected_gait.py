"""Research (docs/mujoco.md, "Why the thesis gait is this sensitive"): would knowing each plant's centre of mass help?

The robustness study's robots fail the thesis gait under perfect tracking mostly because their centre
of mass lies 9-10 mm (std) off the design's in the same pose. At rest in a double support that offset
is measurable (the feet's normal forces give x_c). This script asks the upper bound of that idea:
each step's constraint sets are shifted by one constant delta on q2..q5, solved on the plant so that
in the step's start pose (``--poses start``; ``both``: also at its touchdown pose, least squares)
the plant's COM sits where the design had it relative to the stance foot with the swing foot
unmoved; then :func:`semiquad.vhc.ideal_tracking.ideal_tracking` of the shifted gait on the plant,
counting a landing within ``--landing-tol`` (default 3 mm, what the MuJoCo walk absorbed).
The plant's COM is taken from its model (an oracle for the measurement).

    python scripts/com_corrected_gait.py [--size 0.1] [--samples 50] [--poses start|both] [--landing-tol 0.003]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from scipy.optimize import least_squares

from semiquad.engine.robustness import draw_samples, perturbed_params
from semiquad.model.robot import Robot
from semiquad.model.symmetry import hind_step_robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.gait import GaitResult, compute_gait, thesis_balanced_gait
from semiquad.vhc.ideal_tracking import ideal_tracking


def shifted(cs: ConstraintSet, delta: np.ndarray) -> ConstraintSet:
    """The set with q2..q5 moved by the constant delta (4,) [rad]."""
    c = np.array(cs.coeffs, dtype=float)
    c[1:, -1] += delta
    return ConstraintSet(c, phase=cs.phase, name=cs.name)


def _pose_target(model: Robot, q: np.ndarray) -> np.ndarray:
    """(x_c - x_stance, swing foot - stance foot) (3,) [m] in the pinned pose q."""
    P = model.joint_positions(q)
    return np.r_[model.com(q)[0] - P[0, 0], P[-1] - P[0]]


def correction(plant: Robot, design: Robot, poses: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """delta (4,) [rad] by scipy's least_squares (trust region, from 0) and the largest residual [m]."""
    want = np.concatenate([_pose_target(design, q) for q in poses])

    def f(d: np.ndarray) -> np.ndarray:
        return np.concatenate([_pose_target(plant, q + np.r_[0.0, d]) for q in poses]) - want

    sol = least_squares(f, np.zeros(4), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return sol.x, float(np.abs(f(sol.x)).max())


def corrected(nominal: GaitResult, plant: Robot, design: Robot, both: bool) -> tuple[GaitResult, float]:
    """The thesis-shaped gait (two steps of two segments) with each step's sets shifted for ``plant``."""
    hind_p, _ = hind_step_robot(plant)
    hind_d, _ = hind_step_robot(design)
    segs = list(nominal.segments)
    worst = 0.0
    for (a, b), mp, md in (((0, 1), plant, design), ((2, 3), hind_p, hind_d)):
        poses = [segs[a].profile.q[0]] + ([segs[b].profile.q[-1]] if both else [])
        d, res = correction(mp, md, poses)
        worst = max(worst, res)
        for k in (a, b):
            segs[k] = dataclasses.replace(segs[k], constraints=shifted(segs[k].constraints, d))
    return dataclasses.replace(nominal, segments=tuple(segs)), worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=float, default=0.1)
    ap.add_argument("--samples", type=int, default=50)
    ap.add_argument("--poses", choices=("start", "both"), default="start")
    ap.add_argument("--landing-tol", type=float, default=3e-3)
    args = ap.parse_args()
    design = Robot.load()
    nominal = compute_gait(design, thesis_balanced_gait())
    for label, fix in (("as designed", False), ("COM-corrected", True)):
        kinds: dict[str, int] = {}
        for s in draw_samples(args.samples, size=args.size):
            plant = Robot(perturbed_params(design.params, s))
            gait = corrected(nominal, plant, design, args.poses == "both")[0] if fix else nominal
            kind = ideal_tracking(plant, gait, landing_tol=args.landing_tol).kind
            kinds[kind] = kinds.get(kind, 0) + 1
        print(f"{label}: {kinds.get('ok', 0)} of {args.samples} pass at +-{100 * args.size:g} % "
              f"(poses {args.poses}); ended by {dict(sorted(kinds.items()))}")


if __name__ == "__main__":
    main()
