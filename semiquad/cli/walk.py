"""``semiquad walk``: walk the shipped gait on the 7-DOF model from a perturbed start and report.

Prints the controller (the hybrid cycle's multipliers), one row per step and, for a perturbed
start, each step's step-length and timing errors against the unperturbed walk of the same plan:
how a perturbation decays from step to step. ``--return-map`` adds the numerical return map's
multipliers (:func:`semiquad.walk.return_map_multipliers`, ~20 two-step walks: minutes);
``--scan`` the largest single-joint start offsets (positions and velocities) survived for 3 steps.
"""

from __future__ import annotations

import json
import sys

import numpy as np

from semiquad.atomic_write import atomic_write
from semiquad.cli.args import float_in, int_in, seed_int
from semiquad.cli.mujoco_options import add_controller_options, landing


def walk_report(
    *,
    steps: int = 10,
    offset: float = 0.0,
    seed: int = 0,
    controller: str = "hybrid",
    return_map: bool = False,
    scan: bool = False,
    saturate: bool = True,
    landing_depth: float = 0.0,
    landing_direction: str = "knee",
    log=None,
) -> dict:
    """The walk's numbers as a JSON-ready dict (see the module docstring); landing_depth [m] and
    landing_direction ('knee', 'vertical'): the plan's landing aim (:mod:`semiquad.walk.landing`).

    saturate: the motors are limited to the robot file's tau_max (default; ``simulate_walk(saturate=)``).

    offset: standard deviation of random offsets of q2..q5 at the start [rad] (``seed``), their
    sign chosen so that the swing foot starts above the ground (:func:`semiquad.walk.lifting_offset`).
    """
    from semiquad.walk import design_walk, lifting_offset, return_map_multipliers, simulate_walk

    say = log or (lambda m: None)
    say(f"designing the {controller} controller ...")
    plan = design_walk(controller=controller, landing_depth=landing_depth,  # type: ignore[arg-type]
                       landing_direction=landing_direction)  # type: ignore[arg-type]
    out: dict = {"controller": controller, "steps_asked": steps, "offset_std_rad": offset, "seed": seed,
                 "saturate": saturate, "landing_depth": landing_depth, "landing_direction": landing_direction}
    tau = plan.tau_max
    out["tau_max"] = None if tau is None else tau.tolist()
    if plan.hybrid is not None:
        sol = plan.hybrid.solution
        out["hybrid"] = {
            "multipliers_abs": [float(abs(z)) for z in sol.multipliers[:3]],
            "riccati_residuals": list(sol.residuals),
            "jump_residual": sol.jump_residual,
            "sweeps": sol.sweeps,
            "solve_time_s": sol.solve_time,
        }
    q_off = None
    if offset > 0:
        q_off = lifting_offset(plan, np.r_[0.0, np.random.default_rng(seed).normal(0.0, offset, 4)])
        out["q_offset_rad"] = q_off.tolist()

    def run(q0, label):
        return simulate_walk(
            plan, steps, q_offset=q0, sample_dt=0.05, saturate=saturate,
            progress=lambda f, msg: say(f"{label}: {msg}"),
        )

    res = run(q_off, "walk")
    d = res.to_dict()
    out["status"], out["reason"], out["where"] = res.status, res.reason, d["where"]
    out["steps"] = d["steps"]
    if q_off is not None:
        ref = run(None, "unperturbed walk")
        out["reference_status"] = ref.status
        out["errors"] = [
            {
                "step": a.index,
                "step_length_error_m": float(a.step_length - b.step_length),
                "single_support_time_error_s": float(a.single_support_time - b.single_support_time),
            }
            for a, b in zip(res.steps, ref.steps)
        ]
    if scan:
        for velocity, amps in ((False, (0.05, 0.1, 0.2, 0.3)), (True, (0.02, 0.05, 0.1, 0.2))):
            rows = perturbation_scan(plan, amps, velocity=velocity, log=say)
            key = "scan_dq" if velocity else "scan_q"
            out[key] = {"rows": rows, "largest_survived": largest_survived(rows, 3)}
    if return_map:
        say("return map: about 20 two-step walks ...")
        rm = return_map_multipliers(plan)
        out["return_map"] = {
            "multipliers_abs": [float(abs(z)) for z in rm.multipliers],
            "fixed_point_residual": rm.fixed_point_residual,
        }
    return out


def perturbation_scan(
    plan, amplitudes=(0.05, 0.1, 0.2, 0.3), *, steps: int = 3, velocity: bool = False, log=None
) -> list[dict]:
    """Which single-joint start offsets the walk survives for ``steps`` steps.

    For each joint q1..q5 (q2..q5 for positions: q1 sets the phase) and each amplitude of either sign:
    the start state of :func:`semiquad.walk.simulate_walk` offset in that one coordinate (positions
    [rad], or velocities [rad/s] with ``velocity``). Rows: joint, offset, status, steps walked,
    refused (a start below the ground or moving into it, :func:`semiquad.walk.check_start`).
    """
    from semiquad.walk import WalkError, simulate_walk

    say = log or (lambda m: None)
    rows = []
    joints = range(5) if velocity else range(1, 5)
    for j in joints:
        for a in amplitudes:
            for sign in (1.0, -1.0):
                off = np.zeros(5)
                off[j] = sign * a
                row = {"joint": f"q{j + 1}", "offset": sign * a}
                try:
                    res = simulate_walk(plan, steps, sample_dt=0.1, q_offset=None if velocity else off,
                                        dq_offset=off if velocity else None)
                    row.update(status=res.summary, steps=len(res.steps), refused=False)
                except WalkError as e:  # a start below the ground: not a perturbation to survive
                    row.update(status=f"refused: {e}", steps=0, refused=True)
                rows.append(row)
                say(f"{'dq' if velocity else 'q'}{j + 1} {sign * a:+.3g}: {row['status']}")
    return rows


def largest_survived(rows: list[dict], steps: int) -> dict[str, tuple[float | None, float | None]]:
    """Per joint: the largest negative and positive offsets below which every scanned one survived
    (starts refused as below the ground are skipped; a side with none allowed gives None)."""
    out = {}
    for joint in dict.fromkeys(r["joint"] for r in rows):
        own = [r for r in rows if r["joint"] == joint]
        lim = []
        for sign in (-1.0, 1.0):
            side = sorted((r for r in own if np.sign(r["offset"]) == sign and not r.get("refused")),
                          key=lambda r: abs(r["offset"]))
            best = 0.0 if side else None
            for r in side:
                if r["steps"] < steps:
                    break
                best = r["offset"]
            lim.append(best)
        out[joint] = (lim[0], lim[1])
    return out


def _print(rep: dict) -> None:
    print(f"controller: {rep['controller']}")
    if "hybrid" in rep:
        h = rep["hybrid"]
        mu = ", ".join(f"{m:.3g}" for m in h["multipliers_abs"])
        print(f"  hybrid cycle multipliers |mu|: {mu}  (Riccati sweeps {h['sweeps']}, "
              f"residual {max(h['riccati_residuals']):.2g}, jump residual {h['jump_residual']:.2g})")
    print(f"status: {rep['status']}{'' if rep['status'] == 'ok' else ' (' + rep['reason'] + ')'}; "
          f"{len(rep['steps'])} of {rep['steps_asked']} steps")
    print(" step stance  single support [s] (nominal)  step length [m] (nominal)  |x_perp| touchdown  max |u| [N m]")
    for r in rep["steps"]:
        print(f" {r['index'] + 1:4d} {r['stance']:6s}  {r['single_support_time']:8.4f} ({r['nominal_single_support_time']:.4f})"
              f"          {r['step_length']:.5f} ({r['nominal_step_length']:.5f})        {r['x_perp_touchdown']:.3g}"
              f"            {r['max_torque']:.3g}")
    tau = rep.get("tau_max")
    limit = max(tau) if tau else float("inf")
    over = [r["index"] + 1 for r in rep["steps"] if r["max_torque"] > limit]
    if over and not rep.get("saturate"):
        print(f"note: steps {over} ask more than the robot file's tau_max ({limit:g} N m): the motors were "
              "unlimited (--unlimited-torque)")
    if "errors" in rep:
        print(" against the unperturbed walk:  step  step length error [m]  timing error [s]")
        for e in rep["errors"]:
            print(f"                               {e['step'] + 1:4d}  {e['step_length_error_m']:+.3e}"
                  f"           {e['single_support_time_error_s']:+.3e}")
    for key, unit in (("scan_q", "rad"), ("scan_dq", "rad/s")):
        if key in rep:
            print(f"largest single-joint start offsets survived for 3 steps [{unit}] (of those scanned; "
                  "refused: the start would be below the ground or moving into it):")
            for joint, (lo, hi) in rep[key]["largest_survived"].items():
                fmt = lambda v: "refused" if v is None else ("none" if v == 0 else f"{v:+.3g}")
                print(f"  {'d' if key == 'scan_dq' else ''}{joint}: {fmt(lo)} .. {fmt(hi)}")
    if "return_map" in rep:
        mu = ", ".join(f"{m:.3g}" for m in rep["return_map"]["multipliers_abs"][:4])
        print(f"return map multipliers |mu| (largest): {mu}")


def mujoco_report(*, steps: int = 10, rate: float = 1000.0, noise: float = 0.0, delay: bool = False,
                  seed: int = 0, controller: str = "hybrid", lead_in: float | None = None,
                  landing_depth: float = 0.0, landing_direction: str = "knee", observer: float = 0.0,
                  estimate: bool | None = None, log=None) -> dict:
    """The MuJoCo walk's numbers as a JSON-ready dict (:func:`semiquad.engine.walk_mujoco`); lead_in
    None: the engine's default (:data:`semiquad.engine.mujoco_walk.LEAD_IN`); landing_depth [m]: the
    plan's landing aim (:mod:`semiquad.walk.landing`) and its direction ('knee', 'vertical'); observer [1/s]: the single supports' disturbance
    observer's bandwidth (:mod:`semiquad.estimation.disturbance_observer`; 0: none); estimate: the controller
    is fed :class:`~semiquad.estimation.state_estimator.StateEstimator`'s estimate (None: with noise)."""
    from semiquad.engine import walk_mujoco
    from semiquad.engine.mujoco_walk import LEAD_IN
    from semiquad.walk import design_walk

    say = log or (lambda m: None)
    say(f"designing the {controller} controller ...")
    plan = design_walk(controller=controller, landing_depth=landing_depth,  # type: ignore[arg-type]
                       landing_direction=landing_direction)  # type: ignore[arg-type]
    res = walk_mujoco(plan, steps, rate=rate, noise=noise, delay=delay, seed=seed,
                      lead_in=LEAD_IN if lead_in is None else lead_in, observer=observer, estimate=estimate,
                      progress=lambda f, msg: say(f"mujoco: {msg}"))
    out = {"engine": "mujoco", "controller": controller, "steps_asked": steps, "landing_depth": landing_depth,
           "landing_direction": landing_direction, "observer": observer, "estimate": res.settings["estimate"],
           **res.to_dict()}
    return out


def _print_mujoco(rep: dict) -> None:
    where = ", ".join(f"{k} {v + 1 if k == 'step' else v}" for k, v in rep["where"].items() if v is not None and k != "t")
    print(f"engine: mujoco, controller: {rep['controller']}; status: {rep['status']} ({rep['reason']}"
          f"{'; ' + where if where and rep['status'] != 'ok' else ''}); "
          f"{len(rep['steps'])} of {rep['steps_asked']} steps")
    print(f"simulated {rep['sim_time_s']:.2f} s in {rep['wall_time_s']:.2f} s ({rep['real_time_factor']:.2f}x real time)")
    print(" step stance  t_start  t_touchdown  t_end   step length [m] (nominal)  slip [mm]  |Fx|/Fy  max|u| [N m]"
          "  impact [m/s]  |x_perp|  lead-in [s]  missed  segments [s] (design)")
    for r in rep["steps"]:
        print(f" {r['index'] + 1:4d} {r['stance']:6s} {r['t_start']:8.3f} {r['t_touchdown']:8.3f} {r['t_end']:8.3f}"
              f"   {r['step_length']:.5f} ({r['nominal_step_length']:.5f})     {1e3 * r['stance_slip']:6.3f}"
              f"  {r['max_friction_ratio']:.3f}  {r['max_torque']:8.3f}     {r['touchdown_speed']:.4f}   {r['x_perp_touchdown']:.3g}"
              f"  {r['lead_in']:9.3f}  {r['missed_landings']}{' (reached)' if r['reached'] else ''}"
              f"  {' '.join(f'{a:.3f}' for a in r['segment_times'])} ({' '.join(f'{a:.3f}' for a in r['nominal_segment_times'])})")


def _cmd_walk(args) -> int:
    if args.engine == "mujoco":
        depth, aim = landing(args)
        rep = mujoco_report(steps=args.steps, rate=args.rate, noise=args.noise, delay=args.delay, seed=args.seed,
                            controller=args.controller, lead_in=args.lead_in, landing_depth=depth,
                            landing_direction=aim, observer=args.observer, estimate=args.estimate,
                            log=lambda m: print(m, file=sys.stderr))
        _print_mujoco(rep)
        if args.json:
            atomic_write(args.json, json.dumps(rep, indent=1))
            print(f"wrote {args.json}", file=sys.stderr)
        return 0 if rep["status"] == "ok" else 1
    rep = walk_report(
        steps=args.steps, offset=args.offset, seed=args.seed, controller=args.controller,
        return_map=args.return_map, scan=args.scan, saturate=args.saturate,
        landing_depth=args.landing_depth or 0.0, landing_direction=args.landing_aim or "knee",
        log=lambda m: print(m, file=sys.stderr),
    )
    _print(rep)
    if args.json:
        atomic_write(args.json, json.dumps(rep, indent=1))
        print(f"wrote {args.json}", file=sys.stderr)
    return 0 if rep["status"] == "ok" else 1


def register_cli(sub) -> None:
    p = sub.add_parser("walk", help="walk the shipped gait on the 7-DOF model and report each step")
    p.add_argument("--steps", type=int_in(1, 1000), default=10, help="steps to walk, 1..1000 (default 10)")
    p.add_argument("--offset", type=float_in(0.0, 1.0), default=0.0,
                   help="standard deviation of random start offsets of q2..q5, 0..1 [rad] (default 0)")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the random offsets")
    p.add_argument("--controller", choices=["hybrid", "segments"], default="hybrid",
                   help="one hybrid controller for the cycle (default) or one per segment")
    p.add_argument("--return-map", action="store_true", help="also the return map's multipliers (minutes)")
    p.add_argument("--scan", action="store_true",
                   help="also scan single-joint start offsets for the largest ones survived (minutes)")
    p.add_argument("--json", help="write the report as JSON to this file")
    p.add_argument("--engine", choices=["model", "mujoco"], default="model",
                   help="the plant: the project's 7-DOF model (default) or MuJoCo with contacts")
    p.add_argument("--rate", type=float_in(0.0, 100_000.0, lo_open=True), default=1000.0,
                   help="MuJoCo: control rate [Hz] (default 1000)")
    p.add_argument("--noise", type=float_in(0.0, 1.0), default=0.0,
                   help="MuJoCo: std of the measurement noise on X [rad, m] (default 0; dX gets 10x it per s)")
    p.add_argument("--delay", action="store_true", help="MuJoCo: one-sample measurement delay")
    p.add_argument("--lead-in", type=float_in(0.0, 4.5), default=None,
                   help="MuJoCo: seconds of each double support run by the lead-in tracker (default 0.1; 0: none)")
    add_controller_options(p, prefix="MuJoCo: ")
    p.add_argument("--unlimited-torque", dest="saturate", action="store_false",
                   help="own model: motors without the robot file's torque limits (by default they have them, "
                        "as MuJoCo's do)")
    p.set_defaults(func=_cmd_walk)
