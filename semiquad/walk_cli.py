"""``semiquad walk``: walk the shipped gait on the 7-DOF model from a perturbed start and report.

Prints the controller (the hybrid cycle's multipliers), one row per step and, for a perturbed
start, each step's step-length and timing errors against the unperturbed walk of the same plan:
how a perturbation decays from step to step. ``--return-map`` adds the numerical return map's
multipliers (:func:`semiquad.walk.return_map_multipliers`, ~20 two-step walks: minutes).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def walk_report(
    *,
    steps: int = 10,
    offset: float = 0.0,
    seed: int = 0,
    controller: str = "hybrid",
    return_map: bool = False,
    log=None,
) -> dict:
    """The walk's numbers as a JSON-ready dict (see the module docstring).

    offset: standard deviation of random offsets of q2..q5 at the start [rad] (``seed``).
    """
    from semiquad.walk import design_walk, return_map_multipliers, simulate_walk

    say = log or (lambda m: None)
    say(f"designing the {controller} controller ...")
    plan = design_walk(controller=controller)  # type: ignore[arg-type]
    out: dict = {"controller": controller, "steps_asked": steps, "offset_std_rad": offset, "seed": seed}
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
        q_off = np.r_[0.0, np.random.default_rng(seed).normal(0.0, offset, 4)]
        out["q_offset_rad"] = q_off.tolist()

    def run(q0, label):
        return simulate_walk(
            plan, steps, q_offset=q0, sample_dt=0.05,
            progress=lambda i, n: say(f"{label}: step {i + 1}/{n}"),
        )

    res = run(q_off, "walk")
    out["status"] = res.status
    out["steps"] = [{k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in r.items()} for r in res.table()]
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
    if return_map:
        say("return map: about 20 two-step walks ...")
        rm = return_map_multipliers(plan)
        out["return_map"] = {
            "multipliers_abs": [float(abs(z)) for z in rm.multipliers],
            "fixed_point_residual": rm.fixed_point_residual,
        }
    return out


def _print(rep: dict) -> None:
    print(f"controller: {rep['controller']}")
    if "hybrid" in rep:
        h = rep["hybrid"]
        mu = ", ".join(f"{m:.3g}" for m in h["multipliers_abs"])
        print(f"  hybrid cycle multipliers |mu|: {mu}  (Riccati sweeps {h['sweeps']}, "
              f"residual {max(h['riccati_residuals']):.2g}, jump residual {h['jump_residual']:.2g})")
    print(f"status: {rep['status']}; {len(rep['steps'])} of {rep['steps_asked']} steps")
    print(" step stance  single support [s] (nominal)  step length [m] (nominal)  |x_perp| touchdown")
    for r in rep["steps"]:
        print(f" {r['index'] + 1:4d} {r['stance']:6s}  {r['single_support_time']:8.4f} ({r['nominal_single_support_time']:.4f})"
              f"          {r['step_length']:.5f} ({r['nominal_step_length']:.5f})        {r['x_perp_touchdown']:.3g}")
    if "errors" in rep:
        print(" against the unperturbed walk:  step  step length error [m]  timing error [s]")
        for e in rep["errors"]:
            print(f"                               {e['step'] + 1:4d}  {e['step_length_error_m']:+.3e}"
                  f"           {e['single_support_time_error_s']:+.3e}")
    if "return_map" in rep:
        mu = ", ".join(f"{m:.3g}" for m in rep["return_map"]["multipliers_abs"][:4])
        print(f"return map multipliers |mu| (largest): {mu}")


def _cmd_walk(args) -> int:
    rep = walk_report(
        steps=args.steps, offset=args.offset, seed=args.seed, controller=args.controller,
        return_map=args.return_map, log=lambda m: print(m, file=sys.stderr),
    )
    _print(rep)
    if args.json:
        Path(args.json).write_text(json.dumps(rep, indent=1), encoding="utf-8")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0 if rep["status"] == "ok" else 1


def register_cli(sub) -> None:
    p = sub.add_parser("walk", help="walk the shipped gait on the 7-DOF model and report each step")
    p.add_argument("--steps", type=int, default=10, help="steps to walk (default 10)")
    p.add_argument("--offset", type=float, default=0.0,
                   help="standard deviation of random start offsets of q2..q5 [rad] (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random offsets")
    p.add_argument("--controller", choices=["hybrid", "segments"], default="hybrid",
                   help="one hybrid controller for the cycle (default) or one per segment")
    p.add_argument("--return-map", action="store_true", help="also the return map's multipliers (minutes)")
    p.add_argument("--json", help="write the report as JSON to this file")
    p.set_defaults(func=_cmd_walk)
