"""The robustness study's robots under perfect tracking of the gait's constraints (no MuJoCo, no controller).

For each robot of :func:`semiquad.engine.robustness.draw_samples` (the MuJoCo study's robots, same
seeds and sizes): :func:`semiquad.vhc.ideal_tracking.ideal_tracking` of the designed gait on it, and
whether it could stand in the gait's double-support poses at all: the horizontal distance of its
centre of mass inside the two feet at each step's start and touchdown (the same joint angles; at rest
with feet that can only push, a robot stands only if that margin is > 0). Each robot takes a few ms.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from semiquad.engine.robustness import check_settings, draw_samples, perturbed_params
from semiquad.model.robot import Robot
from semiquad.model.symmetry import hind_step_robot
from semiquad.progress import Progress, check_cancel, report
from semiquad.synthesis.optimize import com_margin
from semiquad.vhc.gait import GaitResult, compute_gait, thesis_balanced_gait
from semiquad.vhc.ideal_tracking import JUMP_TOL, LANDING_TOL, ideal_tracking

KINDS = ("ok", "switch", "landing", "limits", "dynamics")


def double_support_margins(plant: Robot, nominal: GaitResult) -> list[float]:
    """:func:`~semiquad.synthesis.optimize.com_margin` of the plant at every step's start and touchdown
    pose (in order) [m]: how far its centre of mass lies inside the feet, negative outside."""
    hind, _ = hind_step_robot(plant)
    out = []
    for step in nominal.step_segments:
        model = hind if step[0].segment.mirrored else plant
        out += [com_margin(model, step[0].profile.q[0]), com_margin(model, step[-1].profile.q[-1])]
    return out


def ideal_tracking_study(
    n: int = 50,
    *,
    size: float = 0.1,
    seed: int = 0,
    nominal: GaitResult | None = None,
    robot: Robot | None = None,
    jump_tol: float = JUMP_TOL,
    landing_tol: float = LANDING_TOL,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> dict[str, Any]:
    """The study (module docstring) on ``n`` robots of spread ``size`` (masses, inertias, COMs +-size,
    lengths +-size/5) drawn from ``seed``; ``nominal``: the designed gait (default: the thesis's
    balanced gait on ``robot``, default the shipped robot).

    Returns a JSON-ready dict: settings; ``success_rate`` (every step switched and landed within the
    tolerances and met every check); ``kinds`` (how many robots ended each way, :class:`~semiquad.vhc.
    ideal_tracking.IdealStep`); ``standing_rate`` (margin > 0 in every double-support pose); the
    statistics of the worst shortfall [rad], the landing gaps [m] and the margins [m]; the rows.

    Raises:
        EngineError: n < 1.
    """
    check_settings(n, size=size, seed=seed)
    robot = Robot.load() if robot is None else robot
    nominal = compute_gait(robot, thesis_balanced_gait()) if nominal is None else nominal
    rows = []
    for i, s in enumerate(draw_samples(int(n), size=size, seed=seed, links=robot.n)):
        check_cancel(cancel)
        plant = Robot(perturbed_params(robot.params, s))
        res = ideal_tracking(plant, nominal, jump_tol=jump_tol, landing_tol=landing_tol)
        margins = double_support_margins(plant, nominal)
        rows.append({
            "seed": s.seed, "ok": res.ok, "kind": res.kind, "reason": res.reason,
            "worst_shortfall_rad": res.worst_shortfall, "landing_gaps_m": res.landing_gaps,
            "support_margins_m": margins, "can_stand": bool(min(margins) > 0),
        })
        report(progress, (i + 1) / n, f"robot {i + 1} of {n}: {res.kind}")
    return summarize_ideal(rows, dict(n=n, size=size, seed=seed, gait=nominal.gait.name, jump_tol=jump_tol,
                                      landing_tol=landing_tol))


def summarize_ideal(rows: list[dict[str, Any]], settings: dict[str, Any]) -> dict[str, Any]:
    """Rates, counts and statistics of :func:`ideal_tracking_study`'s rows."""
    def stats(a) -> dict[str, float]:
        a = np.asarray(a, dtype=float)
        a = a[np.isfinite(a)]
        if not a.size:
            return {"min": float("nan"), "median": float("nan"), "max": float("nan")}
        return {"min": float(a.min()), "median": float(np.median(a)), "max": float(a.max())}

    n = len(rows)
    return {
        "settings": settings, "samples": n,
        "success_rate": sum(r["ok"] for r in rows) / n,
        "kinds": {k: sum(r["kind"] == k for r in rows) for k in KINDS},
        "standing_rate": sum(r["can_stand"] for r in rows) / n,
        "worst_shortfall_rad": stats([r["worst_shortfall_rad"] for r in rows]),
        "landing_gap_m": stats([g for r in rows for g in r["landing_gaps_m"]]),
        "least_support_margin_m": stats([min(r["support_margins_m"]) for r in rows]),
        "rows": rows,
    }
