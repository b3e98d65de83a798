"""Robustness of the walk in MuJoCo: the controller designed on the nominal robot, the plants drawn
from a seeded distribution of robots, pushes and rough ground.

Sample i (seed ``seed + i``): every link mass, inertia and COM distance scaled by 1 + U(-size,
size), every length by 1 + U(-size/5, size/5) (the issue's +-10 % / +-2 % at size 0.1), a push
U(-push, push) [N s] on the platform at a time U(0.5, 0.9) of the nominal first step
(single support to the end of its double support), and ground tiles 5 cm long with heights
N(0, terrain) [m]. Each sample walks ``steps`` steps (:func:`semiquad.engine.mujoco_walk.walk_mujoco`).

Samples run on a concurrent.futures-style executor: a local process pool by default (forkserver,
:func:`semiquad.parallel.pool_context`), any object with ``submit`` (a
``concurrent.futures.Executor`` or a ``dask.distributed.Client``), or ``executor='serial'``.
Every worker designs the walk itself (:func:`semiquad.walk.design_walk`, ~7 s, once per process).
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from typing import Any, NamedTuple

import numpy as np

from semiquad.engine.mujoco_plant import EngineError
from semiquad.engine.mujoco_walk import walk_mujoco
from semiquad.engine.records import Push
from semiquad.errors import SemiQuadError
from semiquad.model.params import RobotParams, frozen_array
from semiquad.model.robot import Robot
from semiquad.parallel import run_tasks
from semiquad.progress import Progress, report
from semiquad.vhc.gait import GaitResult
from semiquad.vhc.ideal_tracking import GAP_ABSORBED, ideal_tracking
from semiquad.walk.landing import AimDirection

log = logging.getLogger(__name__)


class Sample(NamedTuple):
    """One perturbed plant: seed, scale factors of m, Iy, com (5,) and l (5,), push (t [s], impulse
    [N s]) or None, terrain tile heights' std [m]."""

    seed: int
    m: tuple[float, ...]
    Iy: tuple[float, ...]
    com: tuple[float, ...]
    l: tuple[float, ...]
    push: tuple[float, float] | None
    terrain_std: float


#: bounds of a study's settings, checked before any sample is drawn (:func:`check_settings`)
MAX_STUDY_SAMPLES = 10_000
MAX_SIZE = 0.5  # +-50 % on masses, inertias, COMs: every one stays positive
MAX_PUSH = 100.0  # [N s]
MAX_TERRAIN = 0.1  # [m] std of the tiles' heights
MAX_RATE = 100_000.0  # [Hz]
MAX_NOISE = 1.0  # [rad, m]
MAX_SEED = 2**32 - 1


def _bounded(name: str, v: Any, lo: float, hi: float, *, lo_open: bool = False, whole: bool = False) -> None:
    ok = (not isinstance(v, bool) and isinstance(v, (int, float, np.integer, np.floating)) and np.isfinite(v)
          and (v > lo if lo_open else v >= lo) and v <= hi and (not whole or float(v).is_integer()))
    if not ok:
        kind = "a whole number" if whole else "a finite number"
        rule = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise EngineError(f"{name}: expected {kind} in {rule}, found {v!r}")


def check_settings(n: int, *, size: float = 0.1, push: float = 0.0, terrain: float = 0.0, seed: int = 0,
                   rate: float | None = None, noise: float = 0.0) -> None:
    """Refuse a study's settings outside their bounds (the constants above) with :class:`EngineError`."""
    _bounded("n", n, 1, MAX_STUDY_SAMPLES, whole=True)
    _bounded("size", size, 0.0, MAX_SIZE)
    _bounded("push", push, 0.0, MAX_PUSH)
    _bounded("terrain", terrain, 0.0, MAX_TERRAIN)
    _bounded("seed", seed, 0, MAX_SEED, whole=True)
    if rate is not None:
        _bounded("rate", rate, 0.0, MAX_RATE, lo_open=True)
    _bounded("noise", noise, 0.0, MAX_NOISE)


def draw_samples(n: int, *, size: float = 0.1, push: float = 0.0, terrain: float = 0.0, seed: int = 0,
                 step_time: float = 7.3, links: int = 5) -> list[Sample]:
    """The n perturbations of the study (module docstring); ``step_time``: the nominal first step [s];
    ``links``: the robot's (its factors per link; the 5-link draws are the study's as published).

    Raises:
        EngineError: a setting outside its bounds (:func:`check_settings`).
    """
    check_settings(n, size=size, push=push, terrain=terrain, seed=seed)
    out = []
    for i in range(n):
        rng = np.random.default_rng(seed + i)
        f = lambda s, rng=rng: tuple(float(v) for v in 1.0 + rng.uniform(-s, s, links))  # noqa: E731
        m, Iy, com, l = f(size), f(size), f(size), f(size / 5)
        p = (float(rng.uniform(0.5, 0.9) * step_time), float(rng.uniform(-push, push))) if push > 0 else None
        out.append(Sample(seed + i, m, Iy, com, l, p, float(terrain)))
    return out


def perturbed_params(base: RobotParams, s: Sample) -> RobotParams:
    """The plant's robot of sample s: the COM distances are scaled as c_k (then written back as the
    file's s in its own convention), the lengths after them (a COM stays inside its link).

    For a link whose file measures s from its end (c = l - s), s' = l' - c' is formed as
    s + (l' - l) - (f - 1) c, so factors of exactly 1 give back the file's s bit for bit (l - (l - s)
    can round away from s)."""
    l = base.l * np.array(s.l)
    fc = np.array(s.com)
    c = np.minimum(base.com_distance * fc, l)
    s_end = np.where(c < l, base.s + (l - base.l) - (fc - 1.0) * base.com_distance, 0.0)
    sv = np.where(np.array(base.s_from_end), s_end, c)
    return dataclasses.replace(
        base, l=frozen_array(l), s=frozen_array(sv), m=frozen_array(base.m * np.array(s.m)),
        Iy=frozen_array(base.Iy * np.array(s.Iy)), source=f"{base.source} (robustness sample {s.seed})",
    )


def terrain_tiles(
    s: Sample, *, x0: float = -1.0, x1: float = 3.0, width: float = 0.05
) -> list[tuple[float, float, float]] | None:
    """Ground tiles (x0, x1, height) of sample s, None for flat ground; the tile under the start is flat."""
    if s.terrain_std <= 0:
        return None
    rng = np.random.default_rng(10_000 + s.seed)
    edges = np.arange(x0, x1 + width / 2, width)
    h = rng.normal(0.0, s.terrain_std, len(edges) - 1)
    tiles = [(float(a), float(b), float(z)) for a, b, z in zip(edges[:-1], edges[1:], h)]
    return [(a, b, 0.0 if a <= 0.0 < b or a <= 0.434 < b else z) for a, b, z in tiles]


_PLAN: dict[str, Any] = {}


def run_sample(s: Sample, steps: int, rate: float, noise: float, delay: bool,
               landing_depth: float = 0.0, observer: float = 0.0, estimate: bool | None = None,
               landing_direction: AimDirection = "knee") -> dict[str, Any]:
    """Walk one sample in this process (the walk designed once per process and landing aim,
    :func:`semiquad.walk.design_walk`); a JSON-ready row."""
    from semiquad.blas import single_threaded_blas
    from semiquad.walk.plan import design_walk

    with single_threaded_blas():
        key = f"plan {float(landing_depth)!r} {landing_direction}"
        if key not in _PLAN:
            _PLAN[key] = design_walk(landing_depth=float(landing_depth), landing_direction=landing_direction)
        plan = _PLAN[key]
        params = perturbed_params(plan.robot.params, s)
        r = walk_mujoco(plan, steps, rate=rate, noise=noise, delay=delay, seed=s.seed, robot_mismatch=params,
                        push=None if s.push is None else Push(*s.push), terrain=terrain_tiles(s), record_dt=1.0,
                        observer=observer, estimate=estimate)
    return {
        "sample": s._asdict(), "status": r.status, "reason": r.reason, "where": r.where.to_dict(),
        "steps": len(r.steps),
        "touchdowns": len(r.touchdowns), "ideal": ideal_row(Robot(params), plan.gait),
        "step_length_error": [st.step_length - st.nominal_step_length for st in r.steps],
        "max_torque": [st.max_torque for st in r.steps], "slip": [st.stance_slip for st in r.steps],
        "sim_time": r.sim_time, "wall_time": r.wall_time,
    }


def ideal_row(plant: Robot, nominal: GaitResult) -> dict[str, Any]:
    """What the gait itself leaves this robot (:func:`semiquad.vhc.ideal_tracking.ideal_tracking`, ~4 ms),
    JSON-ready; a diagnostic, so a failure of its own is reported in the row ('error'), never raised."""
    try:
        res = ideal_tracking(plant, nominal)
    except (SemiQuadError, ValueError) as e:
        log.warning("ideal tracking failed on %s: %s", plant.params.source, e)
        return {"kind": "error", "reason": str(e), "worst_shortfall_rad": float("nan"), "landing_gaps_m": []}
    return {"kind": res.kind, "reason": res.reason, "worst_shortfall_rad": res.worst_shortfall,
            "landing_gaps_m": res.landing_gaps}


def robustness(
    n: int = 50,
    *,
    steps: int = 10,
    size: float = 0.1,
    push: float = 0.0,
    terrain: float = 0.0,
    seed: int = 0,
    rate: float = 1000.0,
    noise: float = 0.0,
    delay: bool = False,
    landing_depth: float = 0.0,
    observer: float = 0.0,
    estimate: bool | None = None,
    landing_direction: AimDirection = "knee",
    executor: Any = None,
    workers: int | None = None,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> dict[str, Any]:
    """The study (module docstring): success rate (walked all ``steps`` with status 'ok'), step-length
    errors [m], torques [N m], the five worst samples with their parameters, and the rows.

    ``landing_depth`` [m]: the walk's landing aim (:mod:`semiquad.walk.landing`; 0: the gait's
    touchdown), ``landing_direction`` its direction ('knee', 'vertical'). ``observer`` [1/s]: the
    single supports' disturbance observer's bandwidth (:mod:`semiquad.estimation.disturbance_observer`;
    0: none); ``estimate``: the controller is fed the
    :class:`~semiquad.estimation.state_estimator.StateEstimator`'s estimate (None: with noise).
    ``progress(fraction, message)`` as samples finish; ``cancel`` stops submitting and returns what
    finished (``complete`` False).

    Raises:
        EngineError: n < 1 or an executor without ``submit``.
    """
    check_settings(n, size=size, push=push, terrain=terrain, seed=seed, rate=rate, noise=noise)
    samples = draw_samples(int(n), size=size, push=push, terrain=terrain, seed=seed)
    args = (steps, rate, noise, delay, float(landing_depth), float(observer), estimate, landing_direction)
    rows: list[dict[str, Any]] = []

    def keep(i: int, row: dict[str, Any]) -> None:
        rows.append(row)
        report(progress, (i + 1) / n, f"sample {i + 1} of {n}: {row['status']}")

    complete = run_tasks(run_sample, [(s, *args) for s in samples], keep, executor=executor, workers=workers,
                         cancel=cancel, error=EngineError)
    settings = dict(n=n, steps=steps, size=size, push=push, terrain=terrain, seed=seed, rate=rate, noise=noise,
                    delay=delay, landing_depth=float(landing_depth), observer=float(observer),
                    estimate=noise > 0 if estimate is None else bool(estimate), landing_direction=landing_direction)
    return summarize(rows, steps=steps, settings=settings, complete=complete)


def summarize(
    rows: list[dict[str, Any]], *, steps: int, settings: dict[str, Any], complete: bool = True
) -> dict[str, Any]:
    """Success rate, error and torque statistics and the worst cases of finished rows."""
    def walked(r: dict[str, Any]) -> bool:
        return r["status"] == "ok" and r["steps"] >= steps

    ok = [r for r in rows if walked(r)]
    errs = np.abs(np.concatenate([r["step_length_error"] for r in rows] + [np.zeros(0)]))
    tq = np.concatenate([r["max_torque"] for r in rows] + [np.zeros(0)])
    worst = sorted(rows, key=lambda r: (r["steps"], -max(np.abs(r["step_length_error"]), default=0.0)))[:5]
    pct = lambda a, q: float(np.percentile(a, q)) if len(a) else float("nan")  # noqa: E731
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    predicted = [r for r in rows if "ideal" in r and r["ideal"]["landing_gaps_m"]
                 and r["ideal"]["landing_gaps_m"][0] <= GAP_ABSORBED]
    predicted_walked = sum(walked(r) for r in predicted)
    return {
        "settings": settings, "complete": complete, "samples": len(rows),
        "ideal_first_landing_within": {  # robots whose first landing under perfect tracking turns within 3 mm
            "gap_m": GAP_ABSORBED, "robots": len(predicted), "of_them_walked": predicted_walked,
            "others_walked": len(ok) - predicted_walked,
        },
        "success_rate": len(ok) / len(rows) if rows else float("nan"), "statuses": statuses,
        "first_touchdown_rate": sum(r["touchdowns"] >= 1 for r in rows) / len(rows) if rows else float("nan"),
        "mean_steps": float(np.mean([r["steps"] for r in rows])) if rows else float("nan"),
        "step_length_error_m": {"median": pct(errs, 50), "p95": pct(errs, 95), "max": pct(errs, 100)},
        "max_torque_Nm": {"median": pct(tq, 50), "p95": pct(tq, 95), "max": pct(tq, 100)},
        "worst": worst, "rows": rows,
    }

