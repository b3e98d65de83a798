"""Research (docs/mujoco.md, "Why the thesis gait is this sensitive"): walk the COM-inside design of
scripts/search_inside_gait.py with the walk's knobs, and log why it fails.

    python scripts/walk_inside_gait.py --x X1,X2,... [--steps 10] [--controller hybrid|segments]
        [--w-I 1e5] [--w-y 1e3] [--w-dy 10] [--ds-duration 4.5] [--ds-clearance 0.008] [--samples 101]
        [--no-held] [--ds-settle 0.4] [--ds-margin 0.05] [--no-saturate] [--landing-depth 0] [--mujoco 0]
        [--lead-in 0.1] [--foot-radius R]
        [--log] [--every 1] [--robust 0]

Per single-support sample (``--log``, own model): segment, t, phase tau / (T/2), x_perp = (I, |y|_inf,
|dy|_inf), the applied torques |u|_inf against the 20 N m limit (and the unsaturated demand), the
stance foot's force (Fy, |Fx|/Fy), the lowest knee/hip height [mm] and the swing foot's height [mm].
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from search_inside_gait import Requirements, evaluate  # type: ignore[import-not-found]

from semiquad.model.robot import Robot
from semiquad.vhc.gait import Gait, Segment, compute_gait
from semiquad.walk import design_walk
from semiquad.walk.plan import WalkPlan
from semiquad.walk.records import WalkResult
from semiquad.walk.simulate import simulate_walk
from semiquad.walk.single_support import SingleSupport
from semiquad.walk.stance import joint_torques


def inside_gait(robot: Robot, x: np.ndarray, samples: int):
    d = evaluate(robot, x, Requirements())
    assert d.sets is not None and d.start is not None
    c1, c2 = d.sets
    g = Gait({"C1": c1, "C2": c2}, (Segment("C1", start_theta=d.start[0]), Segment("C2"),
                                    Segment("C2", mirrored=True), Segment("C1", mirrored=True)))
    return compute_gait(robot, g, samples=samples)


def log_walk(plan: WalkPlan, w: WalkResult, every: int = 1) -> None:
    """Per-sample table of the single supports (module docstring)."""
    m = plan.model
    labels = [s.label for s in plan.gait.segments]
    seg_of_step = {k: gs for gs, ks in enumerate(plan.steps) for k in ks}
    prev = None
    for i in range(0, len(w.t), every):
        lab = str(w.phase[i])
        if lab == "DS":
            if prev != "DS":
                print(f"  DS from t = {w.t[i]:.3f} s")
            prev = lab
            continue
        k = labels.index(lab)
        gs = seg_of_step[k]
        ss = SingleSupport(m, plan.controllers[k], plan.stances[gs], plan.mu, plan.schedule(k),
                           tau_max=plan.tau_max)
        X, dX = w.X[i], w.dX[i]
        q, dq = ss.coords(X, dX)
        u_dem, _, xp, tau = plan.schedule(k).evaluate(0.0, q, dq)
        u_dem = joint_torques(u_dem, plan.stances[gs])
        u = ss.torque(X, dX)
        F = m.solve(X, dX, u, contact=plan.stances[gs])
        Fs = F.F_hind if plan.stances[gs] == "hind" else F.F_front
        P = m.joint_positions(X)
        half = 0.5 * plan.controllers[k].orbit.period
        n = m.n
        print(f"  {lab:4s} t {w.t[i]:6.3f} tau/half {plan.controllers[k].orbit.signed_phase_one(tau) / half:6.3f} "
              f"th {q[0]:.4f} I {xp[0]:+.4f} |y| {np.max(np.abs(xp[1:n])):.4f} "
              f"|dy| {np.max(np.abs(xp[n:])):.3f} u {np.round(u, 1).tolist()} (demand max {np.max(np.abs(u_dem)):.1f}) "
              f"Fy {Fs[1]:6.2f} Fx/Fy {Fs[0] / max(Fs[1], 1e-6):+.3f} low {1e3 * P[1:n, 1].min():5.1f} "
              f"swing {1e3 * P[-1 if plan.stances[gs] == 'hind' else 0, 1]:5.1f}")
        prev = lab


def log_mujoco(plan: WalkPlan, r, every: int = 1) -> None:
    """Per-sample table of a MuJoCo walk's single supports: x_perp of the true state on the phase's
    segment, applied torques, both feet's measured reactions, the lowest joint."""
    m = plan.model
    labels = [s.label for s in plan.gait.segments]
    seg_of_step = {k: gs for gs, ks in enumerate(plan.steps) for k in ks}
    for i in range(0, len(r.t), every):
        ph = str(r.phase[i])
        P = m.joint_positions(r.X[i])
        head = (f"  {ph:7s} t {r.t[i]:6.3f} u {np.round(r.u[i], 1).tolist()} "
                f"F_hind {np.round(r.F_hind[i], 1).tolist()} F_front {np.round(r.F_front[i], 1).tolist()} "
                f"low {1e3 * P[1:m.n, 1].min():5.1f} "
                f"feet y {1e3 * P[0, 1]:.1f}/{1e3 * P[-1, 1]:.1f} mm")
        lab = ph.split()[-1]
        if ph.startswith("SS") and lab in labels:
            k = labels.index(lab)
            ss = SingleSupport(m, plan.controllers[k], plan.stances[seg_of_step[k]], plan.mu, plan.schedule(k))
            # the recorder keeps X only: the speeds by differences of the samples
            j = min(i + 1, len(r.t) - 1)
            dX = (r.X[j] - r.X[i - 1]) / (r.t[j] - r.t[i - 1]) if 0 < i < len(r.t) - 1 else np.zeros(m.ndof)
            q, dq = ss.coords(r.X[i], dX)
            _, _, xp, tau = plan.schedule(k).evaluate(0.0, q, dq)
            half = 0.5 * plan.controllers[k].orbit.period
            head += (f" tau/half {plan.controllers[k].orbit.signed_phase_one(tau) / half:6.3f} I {xp[0]:+.4f} "
                     f"|y| {np.max(np.abs(xp[1:m.n])):.4f} |dy| {np.max(np.abs(xp[m.n:])):.3f}")
        print(head)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--x", required=True)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--controller", default="hybrid")
    ap.add_argument("--w-I", type=float, default=1e5)
    ap.add_argument("--w-y", type=float, default=1e3)
    ap.add_argument("--w-dy", type=float, default=10.0)
    ap.add_argument("--ds-duration", type=float, default=4.5)
    ap.add_argument("--ds-clearance", type=float, default=None)
    ap.add_argument("--samples", type=int, default=101)
    ap.add_argument("--mujoco", type=int, default=0, help="steps in MuJoCo (0: none)")
    ap.add_argument("--lead-in", type=float, default=0.1)
    ap.add_argument("--no-held", action="store_true", help="plan.held_liftoff = False")
    ap.add_argument("--ds-settle", type=float, default=None, help="plan.ds_settle [s] (default 0.4)")
    ap.add_argument("--ds-margin", type=float, default=None, help="plan.ds_margin [N] (default 0.05)")
    ap.add_argument("--no-saturate", action="store_true", help="own model: unlimited motors (diagnosis)")
    ap.add_argument("--landing-depth", type=float, default=0.0)
    ap.add_argument("--foot-radius", type=float, default=None, help="MuJoCo's foot sphere [m] (default 2 mm)")
    ap.add_argument("--log", action="store_true")
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--robust", type=int, default=0, help="MuJoCo on this many +-10 %% robots")
    a = ap.parse_args()
    robot = Robot.load()
    x = np.array([float(v) for v in a.x.split(",")])
    t0 = time.perf_counter()
    gait = inside_gait(robot, x, a.samples)
    plan = design_walk(robot, gait, w_I=a.w_I, w_y=a.w_y, w_dy=a.w_dy, ds_duration=a.ds_duration,
                       controller=a.controller, landing_depth=a.landing_depth)
    if a.ds_clearance is not None:
        plan = replace(plan, ds_clearance=a.ds_clearance)
    if a.no_held:
        plan = replace(plan, held_liftoff=False)
    if a.ds_settle is not None:
        plan = replace(plan, ds_settle=a.ds_settle)
    if a.ds_margin is not None:
        plan = replace(plan, ds_margin=a.ds_margin)
    print(f"plan: {a.controller}, w = {a.w_I:g}/{a.w_y:g}/{a.w_dy:g}, ds {plan.ds_duration} s, "
          f"clearance {plan.ds_clearance}, samples {a.samples}, methods {plan.riccati_methods} "
          f"({time.perf_counter() - t0:.1f} s)")
    if a.steps > 0:
        w = simulate_walk(plan, a.steps, saturate=not a.no_saturate)
        print(f"own model, {a.steps} steps: {w.status}; {len(w.steps)} steps done")
        for s in w.steps:
            print(f"  step {s.index} {s.stance}: ss {s.single_support_time:.3f} (nom "
                  f"{s.nominal_single_support_time:.3f}) s, length {s.step_length:.4f} (nom "
                  f"{s.nominal_step_length:.4f}), {s.touchdown} h {1e3 * s.touchdown_height:.2f} mm, "
                  f"x_perp td {s.x_perp_touchdown:.3g}, ds margins {s.ds_margin_hind:.2f}/{s.ds_margin_front:.2f}, "
                  f"stance margin {s.stance_margin:.2f}, lift-off err {s.liftoff_error:.2g}, "
                  f"max |u| {s.max_torque:.2f}")
        if a.log:
            log_walk(plan, w, a.every)
    if a.mujoco > 0:
        from semiquad.engine import walk_mujoco
        from semiquad.model.mjcf_floating import ContactSettings
        contact = None if a.foot_radius is None else ContactSettings(foot_radius=a.foot_radius)
        r = walk_mujoco(plan, a.mujoco, lead_in=a.lead_in, record_dt=0.01 if a.log else 0.05, contact=contact)
        print(f"MuJoCo, {a.mujoco} steps: {r.status} ({r.reason}); {len(r.steps)} steps")
        if a.log:
            log_mujoco(plan, r, a.every)
    if a.robust > 0:
        from semiquad.engine import walk_mujoco
        from semiquad.engine.robustness import draw_samples, perturbed_params
        ok = 0
        for i, s in enumerate(draw_samples(a.robust, size=0.1)):
            # the controllers are the nominal robot's: the plant is the perturbed one (as `semiquad robustness`)
            r = walk_mujoco(plan, 2, lead_in=a.lead_in, robot_mismatch=perturbed_params(robot.params, s),
                            record_dt=1.0)
            ok += r.status == "ok"
            print(f"  robot {i}: {r.status} ({r.reason})", flush=True)
        print(f"perturbed robots walking 2 steps in MuJoCo: {ok} of {a.robust}")


if __name__ == "__main__":
    main()
