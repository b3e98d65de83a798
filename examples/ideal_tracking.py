"""Run the thesis gait on robots other than the design's, with its constraints held exactly.

    python examples/ideal_tracking.py [--samples 10] [--size 0.005]

``ideal_tracking`` leaves each plant only its own eq. (12) on every designed constraint set: does
each step still switch and land? The robots are the robustness study's (masses, inertias and
centres of mass +-size, lengths +-size/5, seeds 0..), about 4 ms each.
"""

from __future__ import annotations

import argparse

from semiquad.engine.ideal_study import ideal_tracking_study


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=10)
    ap.add_argument("--size", type=float, default=0.005, help="relative spread of the parameters")
    args = ap.parse_args(argv)
    study = ideal_tracking_study(args.samples, size=args.size)
    ok = sum(row["ok"] for row in study["rows"])
    print(f"+-{100 * args.size:g} %: {ok} of {args.samples} robots switch and land every step; "
          f"ended by {study['kinds']}")
    for row in study["rows"]:
        gaps = ", ".join(f"{1e3 * g:.1f}" for g in row["landing_gaps_m"])
        print(f"  robot {row['seed']}: {row['kind']:>8}, landing gaps [mm] {gaps or '-'}, "
              f"can stand in the double-support poses: {row['can_stand']}")


if __name__ == "__main__":
    main()
