"""Fit polynomial constraints to a recorded motion (thesis section 3, eqs. 30-34) and compare.

    python examples/reparameterize_recording.py [RECORDING.csv|.npz] [--order 9] [-o GAIT.json]

The recording is split where it comes to rest, each segment gets a monotone phase theta (eqs.
30-31) and a least-squares polynomial q = Phi(theta) (eqs. 32-34); the reduced dynamics of eq. (12)
on each fit are compared with the recorded joint angles, and the fit is saved as a gait file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import semiquad as sq
from semiquad.synthesis import load_recording, reparameterize
from semiquad.vhc.gaitfile import GaitDocument, file_sha256, save_gait

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("recording", nargs="?", default=str(ROOT / "assets" / "recordings" / "vhc_smooth.npz"))
    ap.add_argument("--order", type=int, default=9)
    ap.add_argument("-o", "--output", default="reparameterised_gait.json")
    args = ap.parse_args(argv)
    robot = sq.Robot.load()
    rec = load_recording(args.recording)
    fit = reparameterize(robot, rec, order=args.order)
    print(f"{rec.source}: {len(rec.t)} samples, {len(fit.segments)} segment(s), order {fit.order}")
    for s in fit.segments:
        line = f"  samples {s.start}-{s.stop - 1}: fit max |q error| {s.errors.q_max.max():.2e} rad"
        if s.comparison is not None:
            line += (f"; eq. (12) on the fit against the recording: max {s.comparison.q_max.max():.2e} rad "
                     f"over {100 * s.comparison.covered:.0f} % of it")
        print(line)
    save_gait(GaitDocument(fit.to_gait(), str(sq.DEFAULT_ROBOT), file_sha256(sq.DEFAULT_ROBOT)), args.output)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
