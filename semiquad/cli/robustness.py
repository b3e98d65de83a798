"""``semiquad robustness``: the walk in MuJoCo on mismatched robots, pushes and rough ground.

Prints the success rate, step-length errors, torques and the worst samples
(:func:`semiquad.engine.robustness.robustness`); ``--json`` writes the whole table. ``--ideal`` runs
the same robots under perfect tracking of the gait's constraints instead, no MuJoCo and no controller
(:func:`semiquad.engine.ideal_study.ideal_tracking_study`; ``--gait``/``--robot`` choose the design).
"""

from __future__ import annotations

import json
import sys

from semiquad.atomic_write import atomic_write
from semiquad.cli.args import float_in, int_in, seed_int
from semiquad.cli.mujoco_options import add_controller_options, landing
from semiquad.parallel import MAX_WORKERS

# the bounds of semiquad.engine.robustness.check_settings, without importing MuJoCo for --help
MAX_STUDY_SAMPLES, MAX_SIZE, MAX_PUSH, MAX_TERRAIN, MAX_RATE, MAX_NOISE = 10_000, 0.5, 100.0, 0.1, 100_000.0, 1.0


def _ideal(args) -> int:
    from semiquad.engine.ideal_study import ideal_tracking_study
    from semiquad.vhc.gait import compute_gait
    from semiquad.vhc.gaitfile import load_gait_and_robot

    doc, robot = load_gait_and_robot(args.gait, args.robot)
    rep = ideal_tracking_study(args.samples, size=args.size, seed=args.seed, robot=robot,
                               nominal=compute_gait(robot, doc.gait))
    mm = lambda d: f"min {1e3 * d['min']:.2f}, median {1e3 * d['median']:.2f}, max {1e3 * d['max']:.2f}"  # noqa: E731
    print(f"{rep['samples']} robots, size +-{100 * args.size:g} % (lengths +-{20 * args.size:g} %), "
          f"gait {doc.gait.name!r} under perfect tracking of its constraints")
    print(f"every step switched and landed: {100 * rep['success_rate']:.0f} %; ended by {rep['kinds']}")
    print(f"worst shortfall of a switch or landing [mrad]: {mm(rep['worst_shortfall_rad'])}")
    print(f"swing foot above the ground where a step's last segment turned [mm]: {mm(rep['landing_gap_m'])}")
    print(f"could stand in every double-support pose: {100 * rep['standing_rate']:.0f} %; least COM margin "
          f"[mm]: {mm(rep['least_support_margin_m'])}")
    for r in sorted(rep["rows"], key=lambda r: -r["worst_shortfall_rad"])[:5]:
        print(f"  seed {r['seed']}: {r['kind']}: {r['reason'] or 'ok'}")
    if args.json:
        atomic_write(args.json, json.dumps(rep, indent=1))
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


def _cmd(args) -> int:
    from semiquad.engine.robustness import robustness

    if args.ideal:
        return _ideal(args)
    if args.gait or args.robot:
        from semiquad.errors import SemiQuadError

        raise SemiQuadError("--gait and --robot choose the design of --ideal only: the MuJoCo study walks the "
                            "shipped SemiQuad's walk (semiquad walk)")
    args.landing_depth, args.landing_aim = landing(args)
    rep = robustness(
        args.samples, steps=args.steps, size=args.size, push=args.push, terrain=args.terrain, seed=args.seed,
        rate=args.rate, noise=args.noise, delay=args.delay, landing_depth=args.landing_depth,
        landing_direction=args.landing_aim, observer=args.observer, estimate=args.estimate, workers=args.workers,
        executor="serial" if args.workers == 0 else None,
        progress=lambda f, m: print(m, file=sys.stderr),
    )
    e, tq = rep["step_length_error_m"], rep["max_torque_Nm"]
    print(f"{rep['samples']} samples of {args.steps} steps, size +-{100 * args.size:g} % (lengths +-"
          f"{20 * args.size:g} %), push +-{args.push} N s, terrain std {1e3 * args.terrain:.1f} mm, "
          f"landing aim {1e3 * args.landing_depth:g} mm, observer {args.observer:g} /s")
    print(f"success rate {100 * rep['success_rate']:.0f} %; statuses {rep['statuses']}; "
          f"mean steps {rep['mean_steps']:.2f}; "
          f"reached the first touchdown: {100 * rep['first_touchdown_rate']:.0f} %")
    print(f"|step length error| [mm]: median {1e3 * e['median']:.3f}, p95 {1e3 * e['p95']:.3f}, "
          f"max {1e3 * e['max']:.3f}")
    print(f"max |u| per step [N m]: median {tq['median']:.2f}, p95 {tq['p95']:.2f}, max {tq['max']:.2f}")
    w = rep["ideal_first_landing_within"]
    print(f"under perfect tracking {w['robots']} robots' first landing turns within {1e3 * w['gap_m']:g} mm of "
          f"the ground; {w['of_them_walked']} of them walked, {w['others_walked']} other robots walked")
    print("worst samples:")
    for r in rep["worst"]:
        s = r["sample"]
        print(f"  seed {s['seed']}: {r['status']} after {r['steps']} steps ({r['reason']}); push {s['push']}; "
              f"perfect tracking: {r['ideal']['kind']}")
    if args.json:
        atomic_write(args.json, json.dumps(rep, indent=1))
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


def register_cli(sub) -> None:
    p = sub.add_parser("robustness", help="walk mismatched robots in MuJoCo (pushes, rough ground) and report")
    # bounds: semiquad.engine.robustness.check_settings (the library refuses the same values)
    p.add_argument("--samples", type=int_in(1, MAX_STUDY_SAMPLES), default=50,
                   help=f"robots drawn, 1..{MAX_STUDY_SAMPLES} (default 50)")
    p.add_argument("--steps", type=int_in(1, 1000), default=10, help="steps each, 1..1000 (default 10)")
    p.add_argument("--size", type=float_in(0.0, MAX_SIZE), default=0.1,
                   help=f"relative spread of masses, inertias, COMs, 0..{MAX_SIZE:g} (lengths: a fifth of it; "
                        "default 0.1)")
    p.add_argument("--push", type=float_in(0.0, MAX_PUSH), default=0.0,
                   help=f"largest push impulse, 0..{MAX_PUSH:g} [N s] (default 0)")
    p.add_argument("--terrain", type=float_in(0.0, MAX_TERRAIN), default=0.0,
                   help=f"std of the ground tiles' heights, 0..{MAX_TERRAIN:g} [m] (default 0)")
    p.add_argument("--seed", type=seed_int, default=0)
    p.add_argument("--rate", type=float_in(0.0, MAX_RATE, lo_open=True), default=1000.0, help="control rate [Hz]")
    p.add_argument("--noise", type=float_in(0.0, MAX_NOISE), default=0.0, help="measurement noise std [rad, m]")
    p.add_argument("--delay", action="store_true", help="one-sample measurement delay")
    add_controller_options(p)
    p.add_argument("--workers", type=int_in(0, MAX_WORKERS), default=2,
                   help=f"processes, 0..{MAX_WORKERS} (0: in this process; default 2)")
    p.add_argument("--json", help="write the report as JSON to this file")
    p.add_argument("--ideal", action="store_true",
                   help="the robots under perfect tracking of the gait's constraints (no MuJoCo; milliseconds each)")
    p.add_argument("--gait", help="with --ideal: gait JSON (default: the shipped thesis gait)")
    p.add_argument("--robot", help="with --ideal: robot TOML (default: the one the gait file names)")
    p.set_defaults(func=_cmd)
