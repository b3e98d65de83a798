"""``semiquad figures OUTDIR``: the thesis's Figures 7-9 and 13-15 as PNG and SVG; with
``--robustness REPORT.json ...`` also the MuJoCo robustness study's success against the mismatch's
size (``robustness.png``/``.svg``, from ``semiquad robustness --json`` reports, one per size); with
``--ideal`` the gait on mismatched robots under perfect tracking against the mismatch's size
(``ideal_tracking.png``/``.svg``, :mod:`semiquad.figures.ideal_figure`, a few seconds)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from semiquad.figures.robustness_figure import FigureError, check_reports, load_report, robustness_figure
from semiquad.figures.thesis_figures import render_figures


def register_cli(sub: argparse._SubParsersAction) -> None:
    """Add ``semiquad figures`` to the subcommands."""
    p = sub.add_parser("figures", help="render the thesis figures (7, 8, 9, 13-15) as PNG and SVG")
    p.add_argument("outdir", help="output folder (created if needed)")
    p.add_argument("--gait", help="gait JSON (default: the shipped thesis gait)")
    p.add_argument("--robot", help="robot TOML (default: the one the gait file names)")
    p.add_argument("--robustness", nargs="+", metavar="REPORT",
                   help="also plot these `semiquad robustness --json` reports (one per size): success vs size")
    p.add_argument("--ideal", action="store_true",
                   help="also plot the gait on mismatched robots under perfect tracking against the mismatch's size")

    def cmd(args) -> int:
        out = Path(args.outdir)
        if out.exists() and not out.is_dir():
            raise FigureError(f"{out}: expected a folder for the figures (or a new name), found a file")
        # read first: a bad report is refused before minutes of rendering
        reports = [load_report(f) for f in args.robustness or ()]
        if reports:
            check_reports(reports)
        notes: list[str] = []
        for path in render_figures(args.outdir, args.gait, args.robot, notes=notes):
            print(path)
        for note in notes:
            print(f"semiquad figures: note: {note}", file=sys.stderr)
        if reports:
            for suffix in ("png", "svg"):
                print(robustness_figure(reports, Path(args.outdir) / f"robustness.{suffix}"))
        if args.ideal:
            from semiquad.figures.ideal_figure import ideal_tracking_figure
            from semiquad.vhc.gait import compute_gait
            from semiquad.vhc.gaitfile import load_gait_and_robot

            doc, robot = load_gait_and_robot(args.gait, args.robot)
            nominal = compute_gait(robot, doc.gait)
            for suffix in ("png", "svg"):
                print(ideal_tracking_figure(robot, nominal, Path(args.outdir) / f"ideal_tracking.{suffix}"))
        return 0

    p.set_defaults(func=cmd)
