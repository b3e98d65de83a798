"""Reproducible control measurements as text: ``python -m semiquad.control.report {convergence,roa}``.

* ``convergence``: per-period max|y| from 1 rad on q2 of C1 with the shipped defaults, projection and
  time schedules (Figures 14-15).
* ``roa``: the per-joint region-of-attraction table (:func:`semiquad.control.region.joint_offset_limits`)
  for C1 and C2, the transverse controller and PD.
"""

from __future__ import annotations

import sys

import numpy as np

from semiquad.control.closed_loop import simulate, start_state
from semiquad.control.controller import design_controller
from semiquad.control.pd import ConstraintPD
from semiquad.control.region import OffsetLimits, joint_offset_limits
from semiquad.model.robot import Robot
from semiquad.vhc.gait import compute_gait, thesis_balanced_gait


def convergence_text(robot: Robot | None = None, *, periods: float = 5.0) -> str:
    """Markdown table: per-period max|y| [rad] and max|u| [N m] from 1 rad on q2 (C1, shipped weights)."""
    robot = robot or Robot.load()
    gait = compute_gait(robot, thesis_balanced_gait(), samples=101)
    s = gait.segments[0]
    ctl = design_controller(robot, s.constraints, float(s.swing.theta0))
    off = np.zeros(robot.n)
    off[1] = 1.0
    rows = ["| schedule | max abs y per period [rad] | max abs u [N m] | status |", "|---|---|---|---|"]
    for sch in ("projection", "time"):
        run = simulate(ctl.orbit, ctl.with_schedule(sch), *start_state(ctl.orbit, q_offset=off), periods=periods)
        ys = ", ".join(f"{p.max_abs_y:.2g}" for p in run.periods)
        us = max((p.max_abs_u for p in run.periods), default=float("nan"))
        rows.append(f"| {sch} | {ys} | {us:.3g} | {run.summary} |")
    return "\n".join(rows)


def roa_text(robot: Robot | None = None, *, sets: tuple[str, ...] = ("C1", "C2"), bisections: int = 4,
             periods: float = 4.0) -> str:
    """Markdown table: per coordinate, the largest converging +offset / -offset, per set and controller."""
    robot = robot or Robot.load()
    gait = compute_gait(robot, thesis_balanced_gait(), samples=101)
    segs = {s.label: s for s in gait.segments}
    cols, tables = [], []
    for name in sets:
        s = segs[name]
        ctl = design_controller(s.robot, s.constraints, float(s.swing.theta0))
        for c in (ctl, ConstraintPD(s.robot, s.constraints)):
            lim = joint_offset_limits(ctl.orbit, c, bisections=bisections, periods=periods)
            cols.append(f"{name} {'transverse' if c is ctl else 'PD'}")
            tables.append(lim)
    return limits_markdown(cols, tables, periods=periods)


def limits_markdown(columns: list[str], tables: list[OffsetLimits], *, periods: float = 4.0) -> str:
    """Markdown table of :func:`~semiquad.control.region.joint_offset_limits` results: a row per coordinate,
    a column per result (+largest converging positive offset / -largest negative one), and a note on
    the resolution and the convergence test."""
    head = "| offset | " + " | ".join(columns) + " |"
    rows = [head, "|---" * (len(columns) + 1) + "|"]
    for i, lab in enumerate(tables[0].labels):
        cells = [f"+{t.positive[i]:.2g} / -{t.negative[i]:.2g}" for t in tables]
        rows.append(f"| {lab} | " + " | ".join(cells) + " |")
    t = tables[0]
    rows.append(f"\n(+a / -b: largest converging offset of each sign, resolution {t.resolution[0]:.2g}; "
                f"tried up to {t.max_offset[0]:g} rad on q and {t.max_offset[-1]:g} rad/s on dq; converged: "
                f"'ok' and distance to the orbit < 1e-2 after {periods:g} periods)")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    what = argv[0] if argv else "convergence"
    if what not in ("convergence", "roa"):
        sys.stderr.write(f"expected 'convergence' or 'roa', found {what!r}\n")
        return 2
    sys.stdout.write((convergence_text() if what == "convergence" else roa_text()) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
