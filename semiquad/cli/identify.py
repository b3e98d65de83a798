"""``semiquad identify TARGETS.toml -o ROBOT.toml``: fit robot parameters to what a gait does."""

from __future__ import annotations

import argparse

from semiquad.cli.args import int_in, seed_int
from semiquad.model.params import load_params
from semiquad.synthesis.identify import fit, values_from_params, write_robot_file
from semiquad.synthesis.identify_problem import FIT_BOUNDS
from semiquad.synthesis.identify_targets import load_problem


def _cmd_identify(args: argparse.Namespace) -> int:
    import sys

    problem = load_problem(args.targets)
    x0 = None
    if args.start_from:
        x0 = values_from_params(problem, load_params(args.start_from))
    n = args.starts or problem.fit.starts
    print(f"identifying {problem.name}: {len(problem.free)} free parameters, {len(problem.targets)} targets, "
          f"{n} starts", file=sys.stderr)

    def report(fraction: float, message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    res = fit(problem, starts=args.starts, seed=args.seed, max_nfev=args.max_nfev, polish_nfev=args.polish_nfev,
              x0=x0, progress=report)
    print(res.identifiability.text())
    if args.output:
        ev = write_robot_file(res, args.output, target_path=args.targets, keep_limits=not args.fresh_limits,
                              command="semiquad " + " ".join(sys.argv[1:]) if sys.argv[1:2] == ["identify"] else "")
        print(ev.text())
        print(f"wrote {args.output} ({res.seconds:.1f} s)", file=sys.stderr)
    else:
        print(res.evaluation.text())
    return 0 if res.evaluation.ok else 1


def register_cli(subparsers) -> None:
    """The ``semiquad identify`` subcommand (hooked in by :mod:`semiquad.cli`)."""
    p = subparsers.add_parser("identify", help="fit robot parameters to gait targets (a target file)")
    p.add_argument("targets", help="target file, e.g. assets/identify/thesis.toml")
    p.add_argument("-o", "--output", help="robot file to write (with provenance)")
    p.add_argument("--starts", type=int_in(1, 1000), help="number of starts (default: the target file's [fit] starts)")
    p.add_argument("--seed", type=seed_int, help="seed of the random starts (default: the target file's)")
    p.add_argument("--max-nfev", type=int_in(*FIT_BOUNDS["max_nfev"]),  # type: ignore[arg-type]
                   help="evaluations per start (default: the target file's)")
    p.add_argument("--polish-nfev", type=int_in(*FIT_BOUNDS["polish_nfev"]),  # type: ignore[arg-type]
                   help="iterations polishing the best start (0: none)")
    p.add_argument("--start-from", help="robot file whose values are the first start")
    p.add_argument("--fresh-limits", action="store_true", help="take [limits] from the target file, not the output")
    p.set_defaults(func=_cmd_identify)
