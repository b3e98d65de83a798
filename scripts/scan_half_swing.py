"""Cross-check of the closed form (half_swing) against time integration (integrate) on random C1 sets
of scripts/search_inside_gait.py (docs/mujoco.md, "Why the thesis gait is this sensitive").

    python scripts/scan_half_swing.py [--seed 0] [--n 300]

Draws x uniformly in that script's BOUNDS, builds C1 and, where half_swing turns after < 20 mrad or
with alpha within 20 % of zero, integrates eq. (12) from the same rest (t_max 5 s); prints each such
set and 'BAD' where the two disagree (different end, or turning points > 1e-5 rad apart).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import search_inside_gait as S  # noqa: E402

from semiquad.errors import SemiQuadError  # noqa: E402
from semiquad.model.robot import Robot  # noqa: E402
from semiquad.vhc.reduced import half_swing, integrate  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n", type=int, default=300)
    args = ap.parse_args()
    robot = Robot.load()
    rng = np.random.default_rng(args.seed)
    lo, hi = np.array(S.BOUNDS).T
    checked = bad = 0
    for n in range(args.n):
        x = lo + (hi - lo) * rng.random(len(lo))
        th0, q20, q30, D = x[0:4]
        q0 = S.leg_ik(robot, th0, q20, q30, D)
        if q0 is None or abs(x[4]) < 2e-3:
            continue
        c1 = S.cubic_set(th0, q0, th0 + x[4], np.r_[th0 + x[4], x[5:9]], x[13:21].reshape(4, 2), "C1")
        try:
            sw = half_swing(robot, c1, th0)
        except SemiQuadError:
            continue
        if sw.end != "turning":
            continue
        a = sw.coefficients.alpha[:, 0] if sw.coefficients is not None else np.ones(1)
        r = float(np.min(a * np.sign(a[0])) / np.max(np.abs(a)))
        span = abs(sw.theta_end - th0)
        if span > 0.02 and r > 0.2:
            continue
        checked += 1
        try:
            m = integrate(robot, c1, th0, t_max=5.0, stop_at=("turning",))
            res = f"integrate: {m.end} at {m.theta[-1]:.6f} rad, {m.t[-1]:.5f} s"
            wrong = m.end != "turning" or abs(m.theta[-1] - sw.theta_end) > 1e-5
        except SemiQuadError as e:
            res, wrong = f"integrate: {e}", True
        bad += wrong
        print(f"{n}: span {span:.5f} rad, min alpha / max {r:.3f}; half_swing turns at {sw.theta_end:.6f} rad "
              f"after {sw.duration:.5g} s; {res}{' BAD' if wrong else ''}", flush=True)
    print(f"{checked} checked, {bad} disagree")


if __name__ == "__main__":
    main()
