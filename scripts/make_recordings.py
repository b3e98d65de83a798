"""Write the shipped test recordings in assets/recordings/ (thesis section 3.1).

* ``pd_step_7dof.csv``: a PD-tracked lift-then-extend front step with jumps in acceleration
  (:func:`semiquad.synthesis.synthetic_recordings.default_pd_recording`), written in the 7-DOF model's columns
  like the original Nantes recording: X = [x, y, alpha, qh1..qh4] from the inverse of eq. (29), and
  ddX from the 7-DOF model with the hind foot in contact (eq. 24), cross-checked against the pinned
  model's ddq through eq. (29).
* ``vhc_smooth.npz``: a smooth motion exactly on known constraints
  (:func:`semiquad.synthesis.synthetic_recordings.default_vhc_recording`), 5-DOF.

Both are made with the robot ``assets/recordings/robot.toml`` (a snapshot, so that the recordings stay
motions of their robot when the default robot file is re-identified); tests check them against it.

Run: ``.venv/bin/python scripts/make_recordings.py [OUTDIR]``. Deterministic (no random numbers).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import semiquad as sq
from semiquad.model.floating import floating_from_pinned
from semiquad.synthesis.recording import dumps_csv, pinned_from_floating_samples
from semiquad.synthesis.synthetic_recordings import default_pd_recording, default_vhc_recording, default_vhc_set

ROOT = Path(__file__).resolve().parent.parent
ROBOT = ROOT / "assets" / "recordings" / "robot.toml"


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else ROOT / "assets" / "recordings"
    out.mkdir(parents=True, exist_ok=True)
    robot = sq.Robot.load(ROBOT)

    pd = default_pd_recording(robot)
    rec = pd.recording
    fm = sq.FloatingModel(robot.params)
    X, dX = floating_from_pinned(robot, rec.q, rec.dq)
    ddX = fm.solve(X, dX, pd.u, contact="hind").ddX
    _, _, ddq = pinned_from_floating_samples(X, dX, ddX)
    err = float(np.max(np.abs(ddq - rec.ddq)))
    if err > 1e-6:
        raise SystemExit(f"7-DOF and pinned accelerations disagree by {err:.3g} rad/s^2")
    comment = (
        "SemiQuad 7-DOF recording (semiquad.synthesis.recording columns), made by scripts/make_recordings.py:\n"
        "PD-tracked lift (C1, eq. 37) then extend (bent C2) front step, hind foot in contact.\n"
        f"Reference switch at t = {', '.join(f'{v:.4f}' for v in pd.switch_times)} s; "
        f"knots at t = {', '.join(f'{v:.4f}' for v in pd.knot_times)} s (accelerations jump there).\n"
        f"Robot: assets/recordings/robot.toml (sha256 {robot.params.content_hash()[:16]}).\n"
        "Units: s, m, rad, m/s, rad/s, m/s^2, rad/s^2."
    )
    p = out / "pd_step_7dof.csv"
    p.write_text(dumps_csv(rec.t, X, dX, ddX, model="floating", comment=comment, digits=12), encoding="utf-8")
    print(f"wrote {p} ({p.stat().st_size / 1024:.0f} KB, {len(rec)} samples; 7-DOF vs pinned ddq {err:.2g})")

    smooth = default_vhc_recording(robot)
    cs = default_vhc_set()
    p = out / "vhc_smooth.npz"
    np.savez_compressed(p, t=smooth.t, q=smooth.q, dq=smooth.dq, ddq=smooth.ddq, true_coeffs=cs.coeffs)
    print(f"wrote {p} ({p.stat().st_size / 1024:.0f} KB, {len(smooth)} samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
