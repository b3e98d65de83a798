"""``semiquad compare OUTDIR``: the controllers side by side on C1 and C2 (:mod:`semiquad.compare`).

Writes ``results.json``, ``table.md`` (the table of docs/compare.md) and the figures; ``--quick`` runs
every measurement on C1 with few samples (a smoke run, under a minute)."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time


def register_cli(sub: argparse._SubParsersAction) -> None:
    """Add ``semiquad compare`` to the subcommands."""
    p = sub.add_parser("compare", help="compare transverse LQR, IO linearization, PD and TV-LQR on C1 and C2")
    p.add_argument("outdir", help="output folder (created if needed)")
    p.add_argument("--quick", action="store_true", help="C1 only, no bisection, few robots and seeds")
    p.add_argument("--sets", nargs="+", choices=["C1", "C2"], help="constraint sets (default: C1 C2)")

    def cmd(args) -> int:
        from semiquad.compare.report import write
        from semiquad.compare.study import Settings, study

        tic = time.perf_counter()
        st = Settings.quick() if args.quick else Settings.full()
        if args.sets:
            st = dataclasses.replace(st, sets=tuple(args.sets))
        result = study(st, progress=lambda f, m: print(f"[{time.perf_counter() - tic:6.0f} s] {m}", file=sys.stderr))
        command = "semiquad compare " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == [
            "compare"] else f"semiquad compare {args.outdir}"
        for path in write(result, args.outdir, command):
            print(path)
        return 0

    p.set_defaults(func=cmd)
