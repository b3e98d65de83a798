"""The ``semiquad reparam``, ``semiquad optimize`` and ``semiquad sweep`` subcommands (thesis sections 3, 4.2.2)."""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path

import numpy as np

from semiquad.cli.args import finite_float, float_in, int_in, positive_int, seed_int
from semiquad.errors import InputError

#: A command-line value is malformed. (the InputError stage's class itself)
CliInputError = InputError


def _robot(path):
    from semiquad.model.robot import Robot

    return Robot.load(path)


def _floats(text: str, n: int | None, what: str) -> list[float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise CliInputError(f"{what}: expected comma-separated numbers, found {text!r}") from None
    if not all(np.isfinite(v)):
        raise CliInputError(f"{what}: expected finite numbers, found {text!r}")
    if n is not None and len(v) != n:
        raise CliInputError(f"{what}: expected {n} values, found {len(v)} in {text!r}")
    return v


def _fmt(a) -> str:
    return " ".join(f"{v:9.2e}" for v in a)


# --- reparam ---------------------------------------------------------------------------------------


def _cmd_reparam(args) -> int:
    from semiquad.synthesis.recording import load_recording
    from semiquad.synthesis.reparam import reparameterize
    from semiquad.vhc.gaitfile import GaitDocument, save_gait

    rec = load_recording(args.recording)
    robot = None if args.no_compare else _robot(args.robot)
    w = _floats(args.weights, 3, "--weights")
    runs = [("weights " + args.weights, w)]
    if args.compare_without_acc and w[2] != 0:
        runs.append(("without acceleration rows", [w[0], w[1], 0.0]))
    print(f"{rec.source}: {len(rec)} samples over {rec.duration:.3f} s ({rec.model} model"
          f"{', converted by eq. 29' if rec.model == 'floating' else ''})")
    first = None
    for label, weights in runs:
        R = reparameterize(robot, rec, order=args.order, weights=weights, method=args.phase, seed=args.seed,
                           rel_tol=args.rest_tol)
        first = first or R
        print(f"\n== {label}: order {args.order}, phase by {args.phase}")
        for s in R.segments:
            print(f"segment {s.constraints.name}: samples {s.start}-{s.stop - 1} "
                  f"(t = {rec.t[s.start]:.3f}-{rec.t[s.stop - 1]:.3f} s), min of eq. (31) {s.phase.min_rate:.3g}")
            e = s.errors
            print(f"  fit max |err| per joint  q [rad]     {_fmt(e.q_max)}")
            print(f"                           dq [rad/s]  {_fmt(e.dq_max)}")
            print(f"                           ddq [rad/s2]{_fmt(e.ddq_max)}")
            c = s.comparison
            if c is not None:
                extra = f" ({c.message})" if c.message else ""
                print(f"  reduced dynamics vs recording, max |q err| [rad] {_fmt(c.q_max)}; "
                      f"covered {100 * c.covered:.0f}%{extra}")
    if args.output:
        assert first is not None  # at least one recording was fitted above
        save_gait(GaitDocument(first.to_gait()), args.output)
        print(f"\nwrote {args.output} (constraint sets R1.. of phase 'general', fitted with {runs[0][0]})",
              file=sys.stderr)
    return 0


# --- optimize --------------------------------------------------------------------------------------


def _cmd_optimize(args) -> int:
    from semiquad.model.params import DEFAULT_ROBOT
    from semiquad.synthesis.optimize import StepProblem, optimize_step
    from semiquad.vhc.gaitfile import file_sha256, save_gait

    criteria = {}
    for item in args.criterion or ["max_speed_sum=1"]:
        name, _, weight = item.partition("=")
        criteria[name] = _floats(weight, 1, f"--criterion {name}")[0] if weight else 1.0
    prob = StepProblem(kind=args.kind, second=args.second, criteria=criteria,
                       target_step_length=args.target_step_length, step_length=args.step_length,
                       end_theta=args.end_theta)
    robot = _robot(args.robot)
    cancel = threading.Event()

    def progress(fraction: float, message: str) -> None:
        print(message, flush=True)

    try:
        res = optimize_step(robot, prob, method=args.method, seed=args.seed, maxiter=args.maxiter,
                            popsize=args.popsize, progress=progress, cancel=cancel)
    except KeyboardInterrupt:  # pragma: no cover - interactive
        cancel.set()
        raise
    e = res.best
    print(f"\n{'feasible' if e.feasible else 'INFEASIBLE'} {prob.kind} step, score {e.score:.6g} after "
          f"{res.iterations} iterations, {res.evaluations} evaluations, {res.elapsed:.1f} s")
    for k, v in e.criteria.items():
        print(f"  {k:14s} {v:.6g}")
    for nm, v in zip(res.names, res.x):
        print(f"  {nm:14s} {v:.6f}")
    for r in e.reasons:
        print(f"  violated: {r}")
    if args.output:
        rpath = Path(args.robot) if args.robot else DEFAULT_ROBOT
        out = Path(args.output)
        try:
            rel = str(Path(rpath).resolve().relative_to(out.resolve().parent))
        except ValueError:
            rel = str(Path(rpath).resolve())
        save_gait(res.document(rel, file_sha256(rpath)), out)
        print(f"wrote {out}", file=sys.stderr)
    return 0 if e.feasible else 1


# --- sweep -----------------------------------------------------------------------------------------


MAX_GRID_VALUES = 10_000  # values per swept parameter


def _axis(text: str):
    """NAME=LO:HI:N (N values), NAME=v1,v2,... or NAME=LO:HI (bounds for --sample)."""
    name, _, spec = text.partition("=")
    if not spec:
        raise CliInputError(f"--param: expected NAME=LO:HI:N or NAME=v1,v2,..., found {text!r}")
    if ":" in spec:
        parts = _floats(spec.replace(":", ","), None, f"--param {name}")
        if len(parts) == 3:
            if not (parts[2].is_integer() and 1 <= parts[2] <= MAX_GRID_VALUES):
                raise CliInputError(f"--param {name}: N expected an integer in 1..{MAX_GRID_VALUES}, found {spec!r}")
            return name, np.linspace(parts[0], parts[1], int(parts[2])), (parts[0], parts[1])
        if len(parts) == 2:
            return name, None, (parts[0], parts[1])
        raise CliInputError(f"--param {name}: expected LO:HI:N or LO:HI, found {spec!r}")
    vals = np.array(_floats(spec, None, f"--param {name}"))
    return name, vals, (float(vals.min()), float(vals.max()))


def _cmd_sweep(args) -> int:
    from semiquad.synthesis.sweep import COLUMNS, grid, run_sweep, sample

    axes = [_axis(p) for p in args.param]
    if args.sample:
        names, D = sample({nm: b for nm, _, b in axes}, args.sample, seed=args.seed)
    else:
        missing = [nm for nm, v, _ in axes if v is None]
        if missing:
            raise CliInputError(f"--param {missing[0]}: a grid needs LO:HI:N or a list of values (or use --sample)")
        names, D = grid({nm: v for nm, v, _ in axes})
    robot = _robot(args.robot)
    base = None
    if args.gait:
        from semiquad.vhc.gaitfile import load_gait

        cs = load_gait(args.gait).gait.sets.get(args.set)
        if cs is None or (cs.definition or {}).get("kind") != "linear":
            raise CliInputError(f"--set {args.set!r}: expected a linear set of {args.gait}")
        base = cs.definition
    executor = "serial" if args.workers == 1 and not args.scheduler else None
    client = None
    if args.scheduler:
        try:
            from distributed import Client

            client = executor = Client(args.scheduler, timeout=30)
        except ImportError:
            raise CliInputError("--scheduler: needs the dask.distributed package (pip install distributed)") from None
        except Exception as e:  # noqa: BLE001 - an address distributed cannot parse or reach: several types
            raise CliInputError(f"--scheduler: expected the address of a running dask.distributed scheduler "
                                f"(tcp://host:port), found {args.scheduler!r} ({type(e).__name__}: {e})") from None

    def progress(fraction: float, message: str) -> None:
        print(f"\r{message}", end="", file=sys.stderr, flush=True)

    try:
        table = run_sweep(robot, names, D, base=base, executor=executor, workers=args.workers, chunk=args.chunk,
                          progress=progress)
    finally:
        print(file=sys.stderr)
        if client is not None:
            client.close()
    text = table.to_csv()
    if args.output:
        from semiquad.atomic_write import atomic_write

        atomic_write(args.output, text)
        osc = int(np.nansum(table.column("oscillates")))
        print(f"wrote {args.output}: {len(D)} designs, {osc} oscillate, {int(table.feasible.sum())} feasible "
              f"(columns {', '.join(COLUMNS)})", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


# --- registration ----------------------------------------------------------------------------------


def register_cli(sub) -> None:
    raw = argparse.RawDescriptionHelpFormatter
    p = sub.add_parser(
        "reparam", help="reparameterise a recorded motion by polynomial constraints (thesis section 3)",
        formatter_class=raw,
        description="""Fit virtual holonomic constraints to a recorded single-support motion.

Input: a .csv with a header line naming the columns, for the 5-DOF pinned model
  t, q1..q5, dq1..dq5, ddq1..ddq5                         [s, rad, rad/s, rad/s^2]
or for the 7-DOF model (converted with eq. 29)
  t, x, y, alpha, qh1..qh4, dx, ..., dqh4, ddx, ..., ddqh4
(dq* or ddq* columns may be left out: they are then differentiated numerically), or a .npz with
arrays t, q, dq, ddq (m x 5) or t, X, dX, ddX (m x 7).

Steps: split where all joint velocities nearly vanish (--rest-tol); per interval a monotone phase
theta = F(q) of eq. (30) maximising the min of eq. (31) (--phase lp: exact linear program;
--phase differential_evolution: the thesis's evolutionary search); polynomial constraints of
order --order by eq. (34) with the q, dq, ddq rows weighted by --weights; then the reduced
dynamics of the fit integrated from the recording's start and compared with it, also without the acceleration rows.
Shipped examples: assets/recordings/pd_step_7dof.csv, vhc_smooth.npz (made with
--robot assets/recordings/robot.toml).""")
    p.add_argument("recording", help="recording file (.csv or .npz)")
    p.add_argument("--robot", help="robot TOML file (default: the shipped SemiQuad)")
    p.add_argument("--order", type=int_in(1, 24), default=9,
                   help="polynomial order of the constraints, 1..24 (default 9)")
    p.add_argument("--weights", default="1,1,1", help="weights of the q,dq,ddq rows of eq. (34) (default 1,1,1)")
    p.add_argument("--phase", choices=["lp", "differential_evolution"], default="lp", help="how to find alpha")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the evolutionary phase search")
    p.add_argument("--rest-tol", type=float_in(0.0, 1.0, hi_open=True), default=0.03,
                   help="rest = max |dq| below this fraction of the recording's maximum (default 0.03)")
    p.add_argument("--no-compare", action="store_true", help="skip the reduced-dynamics comparison")
    p.add_argument("--compare-without-acc", action=argparse.BooleanOptionalAction, default=True,
                   help="also fit without the acceleration rows (default: yes)")
    p.add_argument("-o", "--output", help="write the fitted constraints as a gait file (.json)")
    p.set_defaults(func=_cmd_reparam)

    p = sub.add_parser(
        "optimize", help="optimise a front step: C1 fixed, switch and second set free (section 4.2.2)",
        formatter_class=raw,
        description="""Optimise a leap or balanced front step.

The step starts from rest with the thesis's C1 (eq. 37) and switches at a fraction s of C1's swing
(s = 1: at its turning point) to a second set running to touchdown: --second linear (slopes free,
through the switch configuration) or --second cubic (ends in an explicit configuration with the
swing foot on the ground --step-length metres ahead; --end-theta fixes its theta, else free).
Criteria, weighted (--criterion NAME=WEIGHT, repeatable): max_speed_sum [rad/s],
impact_speed [m/s], reach [m], step_length [m] (needs --target-step-length).
Constraints: contact, friction, clearance, joint range and speed, torque, continuity; balanced
steps must also land softly and be abortable. Progress is printed per iteration; the result is a
gait file (-o) the studio can open. Exit status 1 if no feasible design was found.""")
    p.add_argument("--kind", choices=["leap", "balanced"], default="leap")
    p.add_argument("--second", choices=["linear", "cubic"], default="linear")
    p.add_argument("--criterion", action="append", metavar="NAME=WEIGHT",
                   help="a criterion and its weight (default max_speed_sum=1)")
    p.add_argument("--target-step-length", type=finite_float, help="target of the step_length criterion [m]")
    p.add_argument("--step-length", type=finite_float, help="explicit step length of the cubic set [m]")
    p.add_argument("--end-theta", type=finite_float, help="fix the cubic's end theta [rad]")
    p.add_argument("--method", choices=["de", "random"], default="de", help="differential evolution or random search")
    p.add_argument("--maxiter", type=int_in(1, 100_000), default=30, help="iterations (generations) (default 30)")
    p.add_argument("--popsize", type=int_in(1, 1000), default=10, help="population per parameter (default 10)")
    p.add_argument("--seed", type=seed_int, default=0)
    p.add_argument("--robot", help="robot TOML file (default: the shipped SemiQuad)")
    p.add_argument("-o", "--output", help="write the best step as a gait file (.json)")
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser(
        "sweep", help="tabulate oscillation, period, turning point and margins over linear constraints",
        formatter_class=raw,
        description="""Sweep parameters of linear constraints (eq. 36) around C1 (eq. 37) or a linear
set of a gait file (--gait, --set), and write a CSV table: for each design, whether the motion
from rest at theta0 oscillates, its period [s], turning point [rad], and the feasibility margins
(contact [N], friction, clearance [m], joint range [rad], joint speed [rad/s], torque [N m]).

Parameters: theta0, thetap, phi0_q2..phi0_q5, phip_q2..phip_q5, as
  --param NAME=LO:HI:N   N values from LO to HI (grid), or NAME=v1,v2,...
  --param NAME=LO:HI     bounds, with --sample N (seeded Latin hypercube)
Runs on --workers local processes, or on a dask.distributed scheduler (--scheduler tcp://host:port).""")
    p.add_argument("--param", action="append", required=True, metavar="NAME=SPEC", help="a swept parameter")
    p.add_argument("--sample", type=int_in(1, 1_000_000), help="draw this many designs instead of a grid")
    p.add_argument("--seed", type=seed_int, default=0)
    p.add_argument("--gait", help="gait file whose linear set is the base (default: C1 of the thesis)")
    p.add_argument("--set", default="C1", help="name of the base set in --gait (default C1)")
    p.add_argument("--workers", type=int_in(1, 256), default=2, help="local processes (1 = in this process)")
    p.add_argument("--scheduler", help="address of a dask.distributed scheduler")
    p.add_argument("--chunk", type=positive_int, default=8, help="designs per task (default 8)")
    p.add_argument("--robot", help="robot TOML file (default: the shipped SemiQuad)")
    p.add_argument("-o", "--output", help="CSV output (default: standard output)")
    p.set_defaults(func=_cmd_sweep)
