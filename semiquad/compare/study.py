"""The comparative study of controllers on the same rocking orbits (``semiquad compare``).

Four controllers, one interface (:class:`semiquad.control.controller.Controller`: ``name`` and
``torque(t, q, dq)``; the closed loop takes any of them):

* transverse LQR (thesis section 5, :func:`semiquad.control.controller.design_controller`);
* input-output linearization with a PD on y (the HZD controller,
  :class:`semiquad.control.io_linearization.IOLinearization`);
* the PD on the constraints (:class:`semiquad.control.pd.ConstraintPD`: the same law at lower gains);
* a time-varying LQR on the full state along the orbit (:func:`semiquad.control.tvlqr.design_tvlqr`).

For each constraint set the study measures, on the own model: the per-coordinate region of
attraction (:func:`semiquad.control.region.joint_offset_limits`), the Floquet multipliers of the full
nonlinear closed loop (central differences of its period map, :func:`period_map_multipliers`), peak
and RMS torque from one reference disturbance, the share of mismatched robots
(:func:`semiquad.engine.robustness.draw_samples`) whose closed loop still settles, measurement-noise
tolerance under a sampled (zero-order-hold) controller, design time and time per control call, with
BLAS pinned to one thread and with the default. Everything goes into one JSON-ready dict.
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semiquad.blas import blas_threads, single_threaded_blas
from semiquad.control.closed_loop import Limits, simulate, simulate_batch, start_state
from semiquad.control.controller import Controller, design_controller
from semiquad.control.io_linearization import IOLinearization
from semiquad.control.pd import ConstraintPD
from semiquad.control.region import joint_offset_limits
from semiquad.control.tvlqr import design_tvlqr
from semiquad.engine.robustness import draw_samples, perturbed_params
from semiquad.errors import ControlError
from semiquad.model.robot import Robot
from semiquad.progress import Progress, check_cancel, report
from semiquad.vhc.gait import compute_gait, thesis_balanced_gait
from semiquad.vhc.orbit import Orbit, periodic_orbit

CONTROLLERS: tuple[str, ...] = ("transverse", "io_linearization", "pd", "tvlqr")
LABELS: dict[str, str] = {
    "transverse": "transverse LQR",
    "io_linearization": "IO linearization (HZD)",
    "pd": "PD on the constraints",
    "tvlqr": "TV-LQR (time)",
}


@dataclass(frozen=True)
class Settings:
    """What the study runs. ``full()`` is ``semiquad compare``, ``quick()`` its ``--quick`` (C1 only,
    no bisection, few robots: a smoke run of every measurement in well under a minute)."""

    sets: tuple[str, ...] = ("C1", "C2")
    roa_bisections: int = 1
    roa_periods: float = 4.0
    mismatch_sizes: tuple[float, ...] = (0.02, 0.1)
    mismatch_samples: int = 4
    mismatch_periods: float = 4.0
    mismatch_evaluations: int = 4000
    settle_tol: float = 0.05
    noise_levels: tuple[float, ...] = (1e-3, 3e-3, 1e-2, 3e-2)
    noise_seeds: int = 2
    noise_periods: float = 2.0
    control_period: float = 4e-3
    disturbance: tuple[str, float] = ("q4", 0.1)
    reference_periods: float = 4.0
    timing_calls: int = 200

    @classmethod
    def full(cls) -> Settings:
        return cls()

    @classmethod
    def quick(cls) -> Settings:
        return cls(sets=("C1",), roa_bisections=0, roa_periods=0.5, mismatch_sizes=(0.02,), mismatch_samples=1,
                   mismatch_periods=0.5, mismatch_evaluations=2000, noise_levels=(1e-3,), noise_seeds=1,
                   noise_periods=0.25, reference_periods=1.0, timing_calls=10)


# --- the controllers -------------------------------------------------------------------------------


def design(kind: str, robot: Robot, cs, theta0: float) -> tuple[Controller, Orbit]:
    """(controller, its nominal orbit) of ``kind`` (one of :data:`CONTROLLERS`), from scratch."""
    if kind == "transverse":
        c = design_controller(robot, cs, theta0)
        return c, c.orbit
    if kind == "tvlqr":
        t = design_tvlqr(robot, cs, theta0)
        return t, t.orbit
    orbit = periodic_orbit(robot, cs, theta0)
    if kind == "io_linearization":
        return IOLinearization(orbit), orbit
    if kind == "pd":
        return ConstraintPD(robot, cs), orbit
    raise ControlError(f"controller: expected one of {CONTROLLERS}, found {kind!r}")


def timed_design(kind: str, robot: Robot, cs, theta0: float) -> tuple[Controller, Orbit, dict[str, float]]:
    """Design twice (BLAS pinned to one thread, then the default threads) and time each [s]."""
    tic = time.perf_counter()
    with single_threaded_blas():
        design(kind, robot, cs, theta0)
    one = time.perf_counter() - tic
    tic = time.perf_counter()
    c, orbit = design(kind, robot, cs, theta0)
    return c, orbit, {"one_thread": one, "default": time.perf_counter() - tic}


def call_time(controller: Controller, orbit: Orbit, calls: int) -> dict[str, float]:
    """Median wall time [s] of ``controller.torque`` at one state near the orbit (the shape a real-time
    loop calls it with), BLAS pinned to one thread and with the default."""
    q, dq = start_state(orbit, q_offset=np.full(orbit.robot.n, 1e-3), t=0.3 * orbit.period)

    t = np.float64(0.3 * orbit.period)

    def median() -> float:
        controller.torque(t, q, dq)
        out = []
        for _ in range(calls):
            tic = time.perf_counter()
            controller.torque(t, q, dq)
            out.append(time.perf_counter() - tic)
        return float(statistics.median(out))

    with single_threaded_blas():
        one = median()
    return {"one_thread": one, "default": median()}


# --- convergence -------------------------------------------------------------------------------------


def period_map_multipliers(orbit: Orbit, controller: Controller, *, h: float = 1e-6) -> NDArray[np.complex128]:
    """Floquet multipliers of the full nonlinear closed loop: eigenvalues of the Jacobian of the map
    x(0) -> x(T) at the orbit's rest point, by central differences (step h) over one period (2n,),
    largest modulus first. An autonomous closed loop (no clock in the law) has one multiplier 1, the
    orbit's tangent."""
    n = orbit.robot.n
    q0, dq0 = orbit.state(0.0)
    x0 = np.r_[q0, dq0]
    X = np.concatenate([x0 + h * np.eye(2 * n), x0 - h * np.eye(2 * n)])
    run = simulate_batch(orbit, controller, X[:, :n], X[:, n:], periods=1.0, samples_per_period=1, rtol=1e-11,
                         atol=1e-12)
    if any(s != "ok" for s in run.status):
        raise ControlError(f"period map of {controller.name}: expected every perturbed run 'ok', found "
                           f"{sorted(set(run.status))}")
    XT = np.concatenate([run.q[-1], run.dq[-1]], axis=1)
    J = (XT[: 2 * n] - XT[2 * n :]).T / (2 * h)
    mu = np.linalg.eigvals(J).astype(np.complex128)
    return mu[np.argsort(-np.abs(mu))]


def is_autonomous(controller: Controller) -> bool:
    return getattr(controller, "schedule", "projection") != "time"


def rate(mu: NDArray[np.complex128], autonomous: bool) -> float:
    """The largest |mu| but the tangent's multiplier 1 of an autonomous loop (the one nearest 1)."""
    m = np.asarray(mu)
    if autonomous and m.size:
        m = np.delete(m, int(np.argmin(np.abs(m - 1.0))))
    return float(np.abs(m).max())


# --- mismatched robots and noise --------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OnPlant:
    """A controller applied to another robot: only ``torque`` (the closed loop then integrates the
    plant's forward dynamics, not the controller's model)."""

    controller: Controller

    @property
    def name(self) -> str:
        return self.controller.name

    def torque(self, t, q, dq):
        return self.controller.torque(t, q, dq)


def settles(orbit: Orbit, plant: Robot, controller: Controller, *, periods: float, tol: float,
            evaluations: int = 20_000) -> tuple[bool, str]:
    """(the closed loop on ``plant`` from the orbit's rest point stays 'ok' and its last period stays
    within ``tol`` of the nominal orbit, the status); a run needing more than ``evaluations``
    right-hand-side evaluations in a quarter period ends 'failed' (it chatters or is about to diverge)."""
    run = simulate(dataclasses.replace(orbit, robot=plant), OnPlant(controller), *orbit.state(0.0), periods=periods,
                   samples_per_period=50, limits=Limits(evaluations=evaluations))
    ok = run.status == "ok" and bool(run.periods) and run.periods[-1].max_distance < tol
    return ok, run.summary


def mismatch_share(orbit: Orbit, controller: Controller, base: Robot, size: float, samples: int, *, periods: float,
                   tol: float, evaluations: int = 20_000) -> dict[str, Any]:
    rows = []
    for s in draw_samples(samples, size=size, seed=0):
        plant = Robot(perturbed_params(base.params, s), compiled=False)
        ok, summary = settles(orbit, plant, controller, periods=periods, tol=tol, evaluations=evaluations)
        rows.append({"seed": s.seed, "settled": ok, "status": summary})
    share = sum(1 for r in rows if r["settled"]) / max(len(rows), 1)
    ok_share = sum(1 for r in rows if r["status"] == "ok") / max(len(rows), 1)
    return {"size": size, "share": share, "ok_share": ok_share, "rows": rows}


def sampled_runs(orbit: Orbit, controller: Controller, q0: NDArray[np.float64], dq0: NDArray[np.float64],
                 noise: NDArray[np.float64], *, periods: float, control_period: float, seed: int = 0,
                 substeps: int = 4) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """b closed loops with a sampled controller: every ``control_period`` the controller sees the state
    plus Gaussian noise (std noise[i] on q [rad] and 10 noise[i] on dq [rad/s]) and its torque is held
    (zero-order hold); the plant is integrated by RK4 in ``substeps`` steps per sample. Returns (alive
    (b,): finite, theta in the orbit's range, speed < 50 rad/s throughout; max distance to the orbit
    over the last period (b,), inf when not alive)."""
    robot = orbit.robot
    n = robot.n
    b = q0.shape[0]
    lo, hi = orbit.theta_range
    rng = np.random.default_rng(seed)
    q, dq = q0.copy(), dq0.copy()
    alive = np.ones(b, dtype=bool)
    k_total = int(round(periods * orbit.period / control_period))
    k_last = int(round((periods - 1.0) * orbit.period / control_period))
    worst = np.zeros(b)
    dt = control_period / substeps
    sig = noise[:, None]
    for k in range(k_total):
        t = k * control_period
        u = np.zeros((b, n - 1))
        a = np.flatnonzero(alive)
        if a.size == 0:
            break
        qm = q[a] + sig[a] * rng.standard_normal((a.size, n))
        dqm = dq[a] + 10.0 * sig[a] * rng.standard_normal((a.size, n))
        ua = controller.torque(np.full(a.size, t), qm, dqm)
        u[a] = ua

        def f(qq, vv, ua=ua):
            return vv, robot.forward_dynamics(qq, vv, ua)

        for _ in range(substeps):
            qa, va = q[a], dq[a]
            k1 = f(qa, va)
            k2 = f(qa + 0.5 * dt * k1[0], va + 0.5 * dt * k1[1])
            k3 = f(qa + 0.5 * dt * k2[0], va + 0.5 * dt * k2[1])
            k4 = f(qa + dt * k3[0], va + dt * k3[1])
            q[a] = qa + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            dq[a] = va + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        fin = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(dq), axis=1)
        qs = np.where(fin[:, None], q, 0.0)
        dqs = np.where(fin[:, None], dq, 0.0)
        alive &= fin & (qs[:, 0] > lo) & (qs[:, 0] < hi) & (np.abs(dqs).max(axis=1) < 50.0)
        if k >= k_last and alive.any():
            a = np.flatnonzero(alive)
            worst[a] = np.maximum(worst[a], orbit.distance(q[a], dq[a], samples=256))
    return alive, np.where(alive, worst, np.inf)


def noise_tolerance(orbit: Orbit, controller: Controller, st: Settings) -> dict[str, Any]:
    """Per noise level, the share of seeds that stay alive and within ``settle_tol`` of the orbit over
    the last period; ``tolerated``: the largest level at which every seed did (0 if none)."""
    levels = np.repeat(np.asarray(st.noise_levels, dtype=float), st.noise_seeds)
    q0, dq0 = orbit.state(0.0)
    Q0 = np.repeat(q0[None], levels.size, axis=0)
    D0 = np.repeat(dq0[None], levels.size, axis=0)
    alive, worst = sampled_runs(orbit, controller, Q0, D0, levels, periods=st.noise_periods,
                                control_period=st.control_period)
    good = alive & (worst < st.settle_tol)
    shares = [float(good[levels == lv].mean()) for lv in st.noise_levels]
    tol = 0.0
    for lv, s in zip(st.noise_levels, shares, strict=True):
        if s < 1.0:
            break
        tol = lv
    return {"levels": list(st.noise_levels), "share": shares, "tolerated": tol,
            "worst_distance": [float(np.max(worst[levels == lv])) for lv in st.noise_levels]}


# --- the study --------------------------------------------------------------------------------------


def reference_run(orbit: Orbit, controller: Controller, st: Settings) -> dict[str, Any]:
    """The closed loop from the reference disturbance: torque peak and RMS [N m], distance per period."""
    n = orbit.robot.n
    label, size = st.disturbance
    off = np.zeros(2 * n)
    idx = (int(label[2:]) - 1 + n) if label.startswith("dq") else int(label[1:]) - 1
    off[idx] = size
    run = simulate(orbit, controller, *start_state(orbit, q_offset=off[:n], dq_offset=off[n:]),
                   periods=st.reference_periods)
    u = run.u
    return {
        "status": run.summary,
        "peak_torque": float(np.abs(u).max()) if u.size else float("nan"),
        "rms_torque": float(np.sqrt(np.mean(u**2))) if u.size else float("nan"),
        "distance_per_period": [p.max_distance for p in run.periods],
        "t": run.t.tolist(),
        "distance": run.distance.tolist(),
        "u": u.tolist(),
    }


def study(st: Settings | None = None, *, robot: Robot | None = None, progress: Progress | None = None,
          cancel: threading.Event | None = None) -> dict[str, Any]:
    """Run every measurement of :class:`Settings` for every set and controller (module docstring)."""
    st = st or Settings.full()
    tic = time.perf_counter()
    robot = robot or Robot.load()
    gait = compute_gait(robot, thesis_balanced_gait(), samples=101)
    segs = {s.label: s for s in gait.segments}
    out: dict[str, Any] = {"settings": dataclasses.asdict(st), "load_before": _loadavg(),
                           "blas_threads_default": blas_threads(), "sets": {}}
    steps = len(st.sets) * len(CONTROLLERS)
    done = 0
    for name in st.sets:
        if name not in segs:
            raise ControlError(f"set: expected one of {sorted(segs)}, found {name!r}")
        s = segs[name]
        theta0 = float(s.swing.theta0)
        rows: dict[str, Any] = {}
        for kind in CONTROLLERS:
            check_cancel(cancel, "the comparison study")
            report(progress, done / steps, f"{name}: {LABELS[kind]}")
            c, orbit, design_time = timed_design(kind, s.robot, s.constraints, theta0)
            row: dict[str, Any] = {"label": LABELS[kind], "name": c.name, "period": float(orbit.period)}
            row["design_time"] = design_time
            row["call_time"] = call_time(c, orbit, st.timing_calls)
            mu = period_map_multipliers(orbit, c)
            row["multipliers_abs"] = [float(v) for v in np.abs(mu)]
            row["autonomous"] = is_autonomous(c)
            row["rate"] = rate(mu, row["autonomous"])
            row["reference"] = reference_run(orbit, c, st)
            lim = joint_offset_limits(orbit, c, bisections=st.roa_bisections, periods=st.roa_periods)
            row["roa"] = {"labels": list(lim.labels), "positive": lim.positive.tolist(),
                          "negative": lim.negative.tolist(), "resolution": float(lim.resolution[0]),
                          "max_offset": lim.max_offset.tolist()}
            row["mismatch"] = [mismatch_share(orbit, c, s.robot, size, st.mismatch_samples,
                                              periods=st.mismatch_periods, tol=st.settle_tol,
                                              evaluations=st.mismatch_evaluations)
                               for size in st.mismatch_sizes]
            row["noise"] = noise_tolerance(orbit, c, st)
            rows[kind] = row
            done += 1
        out["sets"][name] = {"theta0": theta0, "controllers": rows}
    out["load_after"] = _loadavg()
    out["wall_time"] = time.perf_counter() - tic
    report(progress, 1.0, "done")
    return out


def _loadavg() -> str:
    try:
        with open("/proc/loadavg", encoding="utf-8") as f:
            return f.read().strip()
    except OSError:
        return "unknown" if not hasattr(os, "getloadavg") else " ".join(f"{v:.2f}" for v in os.getloadavg())


__all__ = ["CONTROLLERS", "LABELS", "OnPlant", "Settings", "design", "is_autonomous", "mismatch_share",
           "noise_tolerance", "period_map_multipliers", "rate", "reference_run", "sampled_runs", "settles", "study"]
