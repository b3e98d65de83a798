"""Time integration of eq. (12) (scipy ``solve_ivp``): the second, independent way to solve it.

The model is evaluated exactly at every step, with terminal events (turning point, switching surface,
touchdown, alpha = 0, joint range and speed limits). Units: theta [rad], dtheta [rad/s], t [s].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.reduced.coefficients import ReducedDynamicsError, coefficients

EventName = Literal["turning", "switch", "touchdown", "joint_range", "speed", "singular"]


@dataclass(frozen=True)
class ReducedMotion:
    """A time-domain solution of eq. (12): samples ``t, theta, dtheta`` (shape (k,)) and how it ended."""

    t: NDArray[np.float64] = field(repr=False)
    theta: NDArray[np.float64] = field(repr=False)
    dtheta: NDArray[np.float64] = field(repr=False)
    end: str
    events: dict[str, list[float]]  # event name -> times at which it fired


def integrate(
    robot: Robot,
    cs: ConstraintSet,
    theta0: float,
    dtheta0: float = 0.0,
    *,
    t_max: float = 10.0,
    stop_at: tuple[EventName, ...] = ("turning",),
    turning_count: int = 1,
    theta_switch: float | None = None,
    disturbance=None,
    rtol: float = 1e-11,
    atol: float = 1e-12,
    max_step: float = np.inf,
) -> ReducedMotion:
    """Integrate eq. (12) in time with the model evaluated exactly at every step.

    Args:
        stop_at: terminal events among 'turning' (dtheta = 0; the ``turning_count``-th stops),
            'switch' (theta = theta_switch), 'touchdown' (swing foot y = 0 moving down), 'joint_range',
            'speed' (robot limits). alpha = 0 always stops, with a diagnostic naming theta.
        disturbance: optional ``f(t, theta, dtheta) -> torque`` [N m] added on the unactuated row,
            alpha ddtheta + beta dtheta^2 + gamma = disturbance (to test that I then drifts).
    """
    lim = robot.params.limits
    alpha0 = abs(float(coefficients(robot, cs, theta0).unactuated[0]))

    def rhs(t, x):
        th, dth = x
        a, b, g = coefficients(robot, cs, th).unactuated
        d = 0.0 if disturbance is None else float(disturbance(t, th, dth))
        return [dth, float((d - b * dth * dth - g) / a)]

    def event(name, fun, terminal, direction=0):
        fun.terminal = terminal
        fun.direction = direction
        fun.__name__ = name
        return fun

    evs = [
        event("turning", lambda t, x: x[1], turning_count if "turning" in stop_at else False),
        # alpha shrinking to 1e-4 of its start value: ddtheta blows up long before alpha = 0 is
        # reached, so stop there rather than let the step size collapse
        event("singular", lambda t, x: abs(float(coefficients(robot, cs, x[0]).unactuated[0])) - 1e-4 * alpha0, True),
        event("touchdown", lambda t, x: float(robot.swing_foot(cs.q(x[0]))[1]), "touchdown" in stop_at, -1),
    ]
    if theta_switch is not None:
        evs.append(event("switch", lambda t, x: x[0] - theta_switch, "switch" in stop_at))
    q_min, q_max = lim.q_min, lim.q_max
    if q_min is not None and q_max is not None:
        def joint_margin(t, x):
            q = cs.q(x[0])
            return float(np.min(np.minimum(q - q_min, q_max - q)))

        evs.append(event("joint_range", joint_margin, "joint_range" in stop_at, -1))
    if lim.dq_max is not None:
        def speed_margin(t, x):
            return float(np.min(lim.dq_max - np.abs(cs.dq_dtheta(x[0]) * x[1])))

        evs.append(event("speed", speed_margin, "speed" in stop_at, -1))

    # From rest, start a hair later on the Taylor expansion so that dtheta = 0 at t = 0 is not taken
    # for a turning point (error O(eps^3)).
    t0, x0 = 0.0, [float(theta0), float(dtheta0)]
    if dtheta0 == 0.0:
        eps = 1e-7
        dd = rhs(0.0, x0)[1]
        t0, x0 = eps, [x0[0] + 0.5 * dd * eps * eps, dd * eps]
    from scipy.integrate import solve_ivp  # here: scipy.integrate costs ~1 s to import (the studio starts without it)

    sol = solve_ivp(rhs, (t0, t_max), x0, method="DOP853", rtol=rtol, atol=atol, events=evs,
                    max_step=max_step)
    if sol.status == -1:
        raise ReducedDynamicsError(
            f"integration failed at t = {sol.t[-1]:.4f} s, theta = {sol.y[0, -1]:.6f} rad: {sol.message}"
        )
    fired = {e.__name__: [float(v) for v in te] for e, te in zip(evs, sol.t_events)}
    end = "t_max"
    if sol.status == 1:
        for e, te in zip(evs, sol.t_events):
            if e.terminal and len(te) >= int(e.terminal):
                end = e.__name__
        if end == "singular":
            raise ReducedDynamicsError(
                f"alpha(theta) vanishes at theta = {sol.y[0, -1]:.6f} rad (t = {sol.t[-1]:.4f} s): "
                "the constraint set is singular there"
            )
    t = np.concatenate([[0.0], sol.t]) if t0 > 0 else sol.t
    th = np.concatenate([[float(theta0)], sol.y[0]]) if t0 > 0 else sol.y[0]
    dth = np.concatenate([[0.0], sol.y[1]]) if t0 > 0 else sol.y[1]
    return ReducedMotion(t, th, dth, end, fired)
