"""Compute the thesis's balanced gait (sections 2.1, 4.2.3) and print its feasibility report.

    python examples/gait.py [GAIT.json]

A gait is constraint sets joined by switching surfaces; ``compute_gait`` runs each segment's half
swing (eqs. 21-22), its torques (eq. 13) and stance force (eq. 8), and checks contact, friction,
torque limits, joint ranges, switch continuity and the landing, one line per check.
"""

from __future__ import annotations

import argparse

import numpy as np

import semiquad as sq
from semiquad.vhc.gaitfile import load_gait_and_robot


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("gait", nargs="?", default=None, help="a gait file (default: the shipped thesis gait)")
    args = ap.parse_args(argv)
    doc, robot = load_gait_and_robot(args.gait)
    result = sq.compute_gait(robot, doc.gait)
    print(f"{doc.gait.name}: {len(result.segments)} segments, period {result.period:.4f} s, "
          f"step lengths {np.round(1e3 * np.asarray(result.step_lengths), 2).tolist()} mm")
    for seg in result.segments:
        print(f"  {seg.label}: {seg.swing.theta0:.4f} -> {seg.swing.theta_end:.4f} rad in {seg.swing.duration:.4f} s"
              f" ({seg.swing.end})")
    report = result.report
    print(f"{len(report.checks)} checks, {len(report.failures)} failed: {'feasible' if report.ok else 'infeasible'}")
    for check in report.failures or report.checks[:3]:  # the failures, or the first few lines
        print("  " + check.line())


if __name__ == "__main__":
    main()
