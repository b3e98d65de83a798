"""Closed-loop simulation on the full n-DOF dynamics (thesis sections 5.3 and 6), with an honest status.

The plant is ``Robot`` 's forward dynamics, eq. (45), under any :class:`Controller` (the transverse
controller of :mod:`semiquad.control.controller`, the PD of :mod:`semiquad.control.pd`).
:func:`simulate` (one start, with outputs) and :func:`simulate_batch` (b starts at once) integrate
with scipy's DOP853 and judge every start: 'ok', or 'diverged' with the reason (a non-finite state,
theta leaving the orbit's range, speed or torque beyond :class:`Limits`), or 'failed' (the
integrator stopped); a diverged run's samples end before the first one beyond the bounds, so no
frozen state is ever reported as motion. Units: t [s], q [rad], dq [rad/s], u [N m], I [rad^2/s^2].
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.control.budgeted_integration import integrate_in_pieces
from semiquad.control.controller import ClosedLoopError, Controller, TransverseController, design_controller
from semiquad.control.transverse import coordinates
from semiquad.model.robot import Robot
from semiquad.progress import Progress
from semiquad.status import NOWHERE, Status, Where, check_status
from semiquad.vhc.orbit import Orbit

# --- simulation ---------------------------------------------------------------------------------------


class Limits(NamedTuple):
    """Bounds beyond which a closed-loop run counts as diverged (besides a non-finite state and theta
    leaving the orbit's range, where I and the phase are undefined).

    Attributes:
        speed: largest |dq_i| [rad/s] (C1's orbit moves at most 0.023 rad/s on q1; the shipped
            controller's runs from 1 rad on q2 stay below 3 rad/s on every joint);
        effort: largest |u_i| [N m] (the shipped C1 controller needs about 18 N m from 1 rad on q2);
        evaluations: right-hand-side evaluations allowed per quarter period; a start that needs more
            has *stalled* (status 'failed'). Under the 'projection' schedule the nearest orbit point,
            hence tau and K(tau), jumps near the centre of the orbit's loop, and a state caught there
            chatters across the jump: DOP853's step falls to ~1e-9 s and the run would never end
            (measured on C2 from dq2 + 1.5 rad/s at t = 0.4585 s). A regular quarter period takes at
            most about 2,000 (C1's region-of-attraction starts).
    """

    speed: float = 50.0
    effort: float = 1e3
    evaluations: int = 20_000


DIVERGED: Status = "diverged"


class PeriodSummary(NamedTuple):
    """Per period k (t in [k T, (k+1) T]): largest |y|_inf [rad], |I| [rad^2/s^2], distance to the orbit,
    |u|_inf [N m], and the distance and |I| at the period's end."""

    index: int  # type: ignore[assignment]  # shadows tuple.index: the period's number
    max_abs_y: float
    max_abs_I: float
    max_distance: float
    max_abs_u: float
    end_distance: float
    end_abs_I: float


@dataclass(frozen=True, eq=False)
class ClosedLoopRun:
    """A closed-loop simulation: per-step samples (k,) and per-period summaries.

    Attributes: t (k,), q (k, n), dq (k, n), u (k, n-1), x_perp (k, 2n-1), I (k,), distance (k,),
    tau (k,) (the controller's phase, NaN for controllers without one), periods (complete periods
    only), status: 'ok', 'diverged' (the samples end before the first one beyond :class:`Limits`, a
    non-finite state or theta outside the orbit's range) or 'failed' (the integrator stopped);
    reason: why, empty when 'ok'; where: the time of the last sample of a motion that did not end
    'ok' (:mod:`semiquad.status`).
    """

    controller: str
    t: NDArray[np.float64] = field(repr=False)
    q: NDArray[np.float64] = field(repr=False)
    dq: NDArray[np.float64] = field(repr=False)
    u: NDArray[np.float64] = field(repr=False)
    x_perp: NDArray[np.float64] = field(repr=False)
    distance: NDArray[np.float64] = field(repr=False)
    tau: NDArray[np.float64] = field(repr=False)
    periods: tuple[PeriodSummary, ...]
    status: Status = "ok"
    reason: str = ""
    where: Where = NOWHERE

    @property
    def I(self) -> NDArray[np.float64]:  # noqa: E743
        return self.x_perp[:, 0]

    @property
    def y(self) -> NDArray[np.float64]:
        m = (self.x_perp.shape[1] - 1) // 2
        return self.x_perp[:, 1 : 1 + m]

    @property
    def dy(self) -> NDArray[np.float64]:
        m = (self.x_perp.shape[1] - 1) // 2
        return self.x_perp[:, 1 + m :]

    @property
    def summary(self) -> str:
        """'ok' or 'diverged: <reason>' (what figures and the CLI print)."""
        return self.status if not self.reason else f"{self.status}: {self.reason}"


def start_state(
    orbit: Orbit, *, q_offset: npt.ArrayLike | None = None, dq_offset: npt.ArrayLike | None = None, t: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The orbit's state at time t (default: the rest point theta0) plus offsets, each (n,)."""
    q, dq = orbit.state(t)
    q = q + (0.0 if q_offset is None else np.asarray(q_offset, dtype=float))
    dq = dq + (0.0 if dq_offset is None else np.asarray(dq_offset, dtype=float))
    return q, dq


def closed_loop_rhs(robot: Robot, controller: Controller, lo: float, hi: float, b: int, *, speed_limit: float = 1e3,
                    frozen: NDArray[np.bool_] | None = None):
    """The ``solve_ivp`` right-hand side of eq. (45) under ``controller`` for b stacked states (2 n b,).

    A state whose theta = q1 leaves (lo, hi), that is not finite, whose speed max|dq_i| reaches
    ``speed_limit`` [rad/s], whose derivative is not finite, or that ``frozen`` (b,) marks (read at
    every call) is frozen (derivative zero), so that it stays detectable there: callers report it as
    diverged or failed (:func:`simulate_batch`), never as a motion.
    """
    n = robot.n

    def rhs(t, x):
        X = x.reshape(b, 2 * n)
        q, dq = X[:, :n], X[:, n:]
        alive = (q[:, 0] > lo) & (q[:, 0] < hi) & np.all(np.isfinite(X), axis=1) & (np.abs(dq).max(axis=1) < speed_limit)
        if frozen is not None:
            alive &= ~frozen
        out = np.zeros_like(X)
        if b == 1 and alive[0] and hasattr(controller, "closed_loop"):  # one state: the float variants
            out[0, :n] = dq[0]
            out[0, n:] = controller.closed_loop(t, q[0], dq[0])[1]
        elif np.any(alive):
            qa, dqa = q[alive], dq[alive]
            tt = np.full(qa.shape[0], t)
            if hasattr(controller, "closed_loop"):
                _, ddq = controller.closed_loop(tt, qa, dqa)
            else:
                ddq = robot.forward_dynamics(qa, dqa, controller.torque(tt, qa, dqa))
            out[alive, :n] = dqa
            out[alive, n:] = ddq
        out[~np.all(np.isfinite(out), axis=1)] = 0.0  # a non-finite torque freezes the state too
        return out.ravel()

    return rhs


class BatchRun(NamedTuple):
    """:func:`simulate_batch`'s result: t (k,), q, dq (k, b, n); per start: status ('ok', 'diverged',
    'failed'), reason ('' when ok), valid (how many leading samples are a motion: all k when ok)."""

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    dq: NDArray[np.float64]
    status: tuple[Status, ...]
    reason: tuple[str, ...]
    valid: NDArray[np.int64]


def _verdicts(orbit: Orbit, controller: Controller, t, q, dq, limits: Limits):
    """Per start, the first sample beyond the bounds and why (k if none)."""
    k, b, n = q.shape
    lo, hi = orbit.theta_range
    finite = np.all(np.isfinite(q), axis=2) & np.all(np.isfinite(dq), axis=2)
    inside = (q[..., 0] > lo) & (q[..., 0] < hi)
    speed = np.where(finite, np.abs(np.where(finite[..., None], dq, 0.0)).max(axis=2), np.inf)
    effort = np.zeros((k, b))
    ok = finite & inside & (speed < limits.speed)
    if np.any(ok):
        tt = np.broadcast_to(t[:, None], (k, b))[ok]
        effort[ok] = np.abs(controller.torque(tt, q[ok], dq[ok])).max(axis=-1)
    checks = (
        (~finite, lambda j, i: "non-finite state"),
        (~inside & finite, lambda j, i: f"theta = {q[j, i, 0]:.3f} rad left the orbit's theta range ({lo:.3f}, {hi:.3f})"),
        (finite & (speed >= limits.speed), lambda j, i: f"speed {speed[j, i]:.3g} rad/s beyond the bound {limits.speed:g} rad/s"),
        (ok & ~np.isfinite(effort), lambda j, i: "non-finite torque"),
        (ok & (effort >= limits.effort), lambda j, i: f"torque {effort[j, i]:.3g} N m beyond the bound {limits.effort:g} N m"),
    )
    valid = np.full(b, k, dtype=np.int64)
    reasons = [""] * b
    for i in range(b):
        for bad, say in checks:
            hits = np.flatnonzero(bad[:, i])
            if hits.size and hits[0] < valid[i]:
                valid[i] = hits[0]
                reasons[i] = f"{say(hits[0], i)} at t = {t[hits[0]]:.3f} s"
    return valid, reasons


def simulate_batch(
    orbit: Orbit,
    controller: Controller,
    q0: npt.ArrayLike,
    dq0: npt.ArrayLike,
    *,
    periods: float = 4.0,
    samples_per_period: int = 100,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    limits: Limits = Limits(),
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> BatchRun:
    """Integrate the closed loop from b starts at once (DOP853) and judge each start.

    The run is integrated a quarter period at a time
    (:func:`semiquad.control.budgeted_integration.integrate_in_pieces`), reporting ``progress`` after
    each piece and looking at ``cancel`` between the integrator's steps (raises
    :class:`semiquad.progress.Cancelled`; :mod:`semiquad.progress`).

    A start is 'diverged' from the first sample at which its state is not finite, theta = q1 is
    outside the orbit's theta range (where I is defined), its speed or its torque is beyond
    ``limits``; its state is frozen from then on (:func:`closed_loop_rhs`) and only the samples before
    count (``valid``). 'failed': the integrator stopped, or the start stalled it (more than
    ``limits.evaluations`` right-hand-side evaluations in a quarter period); the reason says which.
    """
    robot = orbit.robot
    n = robot.n
    q0 = np.atleast_2d(np.asarray(q0, dtype=float))
    dq0 = np.atleast_2d(np.asarray(dq0, dtype=float))
    b = q0.shape[0]
    if q0.shape != (b, n) or dq0.shape != (b, n):
        raise ClosedLoopError(f"q0, dq0: expected shape ({b}, {n}) each, found {q0.shape} and {dq0.shape}")
    lo, hi = orbit.theta_range
    T = periods * orbit.period
    t_eval = np.linspace(0.0, T, int(round(periods * samples_per_period)) + 1)
    x0 = np.concatenate([q0, dq0], axis=1)
    bad0 = ~np.all(np.isfinite(x0), axis=1)
    x0[bad0] = 0.0
    x0[bad0, 0] = hi + 1.0  # a frozen placeholder (solve_ivp refuses a non-finite start)
    stalled = np.zeros(b, dtype=bool)
    rhs = closed_loop_rhs(robot, controller, lo, hi, b, speed_limit=limits.speed, frozen=stalled)
    sol = integrate_in_pieces(rhs, T, 0.25 * orbit.period, x0, t_eval, rtol, atol, limits.evaluations, stalled,
                               progress, cancel)
    X = sol.y.T.reshape(-1, b, 2 * n)
    X[:, bad0] = np.nan
    q, dq = X[..., :n], X[..., n:]
    valid, reasons = _verdicts(orbit, controller, sol.t, q, dq, limits)
    status: list[Status] = [DIVERGED if r else "ok" for r in reasons]
    for i in np.flatnonzero(sol.stalled_from < valid_time(sol.t, valid)):
        valid[i] = int(np.searchsorted(sol.t, sol.stalled_from[i], side="right"))  # frozen from there on
        status[i] = "failed"
        reasons[i] = (f"the integrator stalled at t = {sol.stalled_at[i]:.3f} s (more than {limits.evaluations} "
                      "right-hand-side evaluations in a quarter period: the closed loop chatters)")
    if sol.status != 0:
        status = ["failed" if s == "ok" else s for s in status]
        reasons = [r or f"integration failed at t = {sol.t[-1] if sol.t.size else 0.0:.3f} s: {sol.message}" for r in reasons]
    return BatchRun(sol.t, q, dq, tuple(status), tuple(reasons), valid)


def valid_time(t: NDArray[np.float64], valid: NDArray[np.int64]) -> NDArray[np.float64]:
    """The time [s] of each start's first invalid sample, (b,) from t (k,) and valid (b,) (inf when all
    its samples are valid)."""
    return np.where(valid < t.size, t[np.minimum(valid, t.size - 1)], np.inf)


def simulate(
    orbit: Orbit,
    controller: Controller,
    q0: npt.ArrayLike,
    dq0: npt.ArrayLike,
    *,
    periods: float = 4.0,
    samples_per_period: int = 200,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    limits: Limits = Limits(),
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> ClosedLoopRun:
    """The closed loop from (q0, dq0) over ``periods`` periods of the orbit, with outputs.

    Outputs relative to ``orbit`` for any controller: x_perp (eq. 58), the distance to the orbit
    (:meth:`Orbit.distance`), the torques u, and per-period summaries of the complete periods. A run
    that diverges (:func:`simulate_batch`) ends before its first sample beyond the bounds, with status
    'diverged' and the reason.
    """
    run = simulate_batch(
        orbit, controller, q0, dq0, periods=periods, samples_per_period=samples_per_period, rtol=rtol, atol=atol,
        limits=limits, progress=progress, cancel=cancel,
    )
    k = int(run.valid[0])
    t, q, dq = run.t[:k], run.q[:k, 0], run.dq[:k, 0]
    if hasattr(controller, "evaluate"):
        u, _, x, tau = controller.evaluate(t, q, dq)
    else:
        u = controller.torque(t, q, dq)
        x = coordinates(orbit, q, dq)
        tau = np.full(t.shape, np.nan)
    dist = orbit.distance(q, dq)
    summaries = _summaries(orbit.period, t, x, dist, u)
    status = check_status(run.status[0])
    where = NOWHERE if status == "ok" else Where(t=float(t[-1]) if len(t) else 0.0)
    return ClosedLoopRun(controller.name, t, q, dq, u, x, dist, tau, summaries, status, run.reason[0], where)


def _summaries(T, t, x, dist, u) -> tuple[PeriodSummary, ...]:
    m = (x.shape[1] - 1) // 2
    out = []
    k = 0
    while t.size and (k + 1) * T <= t[-1] + 1e-9:
        sel = (t >= k * T - 1e-9) & (t <= (k + 1) * T + 1e-9)
        j = int(np.flatnonzero(sel)[-1])
        out.append(
            PeriodSummary(
                k,
                float(np.abs(x[sel, 1 : 1 + m]).max()),
                float(np.abs(x[sel, 0]).max()),
                float(dist[sel].max()),
                float(np.abs(u[sel]).max()),
                float(dist[j]),
                float(abs(x[j, 0])),
            )
        )
        k += 1
    return tuple(out)


def compare_schedules(
    controller: TransverseController,
    starts: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    *,
    periods: float = 4.0,
) -> dict[str, list[ClosedLoopRun]]:
    """Run the 'time' and the 'projection' schedules from the same starts."""
    return {
        s: [simulate(controller.orbit, controller.with_schedule(s), q0, dq0, periods=periods) for q0, dq0 in starts]
        for s in ("time", "projection")
    }


__all__ = [
    "BatchRun",
    "ClosedLoopError",
    "ClosedLoopRun",
    "Controller",
    "DIVERGED",
    "Limits",
    "PeriodSummary",
    "TransverseController",
    "closed_loop_rhs",
    "compare_schedules",
    "design_controller",
    "simulate",
    "simulate_batch",
    "start_state",
]
