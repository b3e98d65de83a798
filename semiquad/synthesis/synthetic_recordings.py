"""Test recordings the project makes itself (thesis section 3.1 and section 7.1).

Two kinds of motion of the pinned single-support model, eq. (4):

* :func:`pd_recording`: made like the original Nantes motion. Each actuated joint q2..q5 tracks a
  piecewise-cubic reference with a PD law (plus gravity and acceleration feed-forward); several sets
  of references lead through the phases of the step. r'' jumps at the knots and where one set hands
  over to the next, so the recorded accelerations jump there: the property that defeated the thesis's
  fit (section 3.4, point 2). The stance ankle q1 is unactuated; PD lag keeps the motion off any exact
  constraint.
* :func:`vhc_recording`: a motion that obeys known constraints exactly: the reduced dynamics, eq. (12),
  of a constraint set integrated in time from rest, there and back (two turning points), sampled with
  q, dq, ddq from eq. (11). Smooth, and the ground truth for testing the reparameterisation.

``scripts/make_recordings.py`` writes the shipped files in ``assets/recordings/`` from
:func:`default_pd_recording` and :func:`default_vhc_recording`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from semiquad.errors import SynthesisError
from semiquad.model.robot import Robot
from semiquad.synthesis.recording import Recording
from semiquad.vhc.constraints import ConstraintSet, linear_constraints, polynomial_constraints
from semiquad.vhc.gait import C1_DEFINITION, C2_DEFINITION
from semiquad.vhc.reduced import acceleration, integrate


@dataclass(frozen=True)
class PDRecording:
    """A PD-tracked motion: the recording, the applied torques u (m, n-1) [N m], the switch times [s]
    (where one reference set hands over to the next) and the knot times (where r'' jumps)."""

    recording: Recording
    u: NDArray[np.float64]
    switch_times: NDArray[np.float64]
    knot_times: NDArray[np.float64]


@dataclass(frozen=True)
class PiecewiseReference:
    """Piecewise-cubic references of q2..qn as functions of the ankle angle q1 (cubic Hermite).

    ``knots`` (k,) [rad] increasing, ``values`` and ``slopes`` (k, n-1): r and dr/dq1 at the knots.
    The second derivative jumps at the interior knots.
    """

    knots: NDArray[np.float64]
    values: NDArray[np.float64]
    slopes: NDArray[np.float64]
    _splines: tuple[CubicHermiteSpline, Any, Any] = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        sp = CubicHermiteSpline(self.knots, self.values, self.slopes, axis=0, extrapolate=True)
        object.__setattr__(self, "_splines", (sp, sp.derivative(), sp.derivative(2)))

    def __call__(self, q1):
        """r, dr/dq1, d2r/dq1^2 at q1 (cubic extrapolation beyond the knots), each (..., n-1)."""
        q1 = np.asarray(q1, dtype=float)
        return tuple(s(q1) for s in self._splines)


def reference_from_constraints(cs: ConstraintSet, knots: npt.ArrayLike) -> PiecewiseReference:
    """Sample a q1-phase constraint set at knots: values and slopes of q2..qn (eq. 11)."""
    k = np.sort(np.asarray(knots, dtype=float))
    return PiecewiseReference(k, cs.q(k)[:, 1:], cs.dq_dtheta(k)[:, 1:])


class _Turning:
    """solve_ivp's terminal event of pd_recording: dq1 = 0 moving against ``direction``, once q1 has
    moved 1 mrad from ``q1_start`` (ignoring the switching transient)."""

    terminal = True
    direction = -1

    def __init__(self, n: int, motion: float, q1_start: float):
        self.n, self.motion, self.q1_start = n, motion, q1_start

    def __call__(self, t: float, x: NDArray[np.float64]) -> float:
        moved = (x[0] - self.q1_start) * self.motion > 1e-3
        return float(x[self.n] * self.motion) if moved else 1.0


def pd_recording(
    robot: Robot,
    q0: npt.ArrayLike,
    references: Sequence[PiecewiseReference],
    *,
    bandwidth: float = 30.0,
    damping: float = 1.0,
    rate: float = 100.0,
    t_max: float = 10.0,
    rtol: float = 1e-9,
    atol: float = 1e-10,
) -> PDRecording:
    """Simulate eq. (4) from rest at q0 with PD tracking of piecewise-cubic references.

    The actuated joints track r(q1) of the current reference set: the torques u solve eq. (4) for the
    PD output dynamics ddy = -Kp y - Kd dy of y = q_a - r(q1) (computed torque; Kp = w^2,
    Kd = 2 zeta w with w = ``bandwidth`` [rad/s], zeta = ``damping``). A set hands over to the next
    where dq1 changes sign (the ankle's turning point), and the recording ends at the last set's turning
    point: all joint velocities then nearly vanish together, as in the thesis's recording
    (section 3.4, point 1).

    Why references of q1 and computed torque: with an unactuated ankle, time-indexed references leave
    the ankle an inverted pendulum (from C1's start the robot fell 0.6-0.9 rad within 0.6-0.8 s), and
    plain joint PD on r(q1) is unstable with C1's slopes (|r'| up to 13): the ankle's motion is fed back
    13-fold into the joints.
    """
    q0 = np.asarray(q0, dtype=float)
    n = robot.n
    if q0.shape != (n,):
        raise SynthesisError(f"q0: expected shape ({n},), found {q0.shape}")
    kp = bandwidth**2
    kd = 2.0 * damping * bandwidth

    def accel(ref, q, dq):
        """ddq and u of eq. (4) with ddy = -Kp y - Kd dy for y = q_a - r(q1)."""
        r, r1, r2 = ref(q[0])
        y = q[1:] - r
        dy = dq[1:] - r1 * dq[0]
        w = r2 * dq[0] ** 2 - kp * y - kd * dy
        M = robot.mass_matrix(q)
        h = robot.coriolis_times_dq(q, dq) + robot.gravity(q)
        den = M[0, 0] + M[0, 1:] @ r1
        if abs(den) < 1e-12:
            raise SynthesisError(f"the unactuated row is singular at q1 = {q[0]:.6f} rad (alpha = 0)")
        dd1 = -(M[0, 1:] @ w + h[0]) / den
        ddq = np.concatenate([[dd1], r1 * dd1 + w])
        return ddq, M[1:] @ ddq + h[1:]

    ts, qs, dqs, ddqs, us, switches = [], [], [], [], [], []
    knots: list[float] = []
    x = np.concatenate([q0, np.zeros(n)])
    t0 = 0.0
    direction = 1.0
    for k, ref in enumerate(references):
        def rhs(t, x, ref=ref):
            return np.concatenate([x[n:], accel(ref, x[:n], x[n:])[0]])

        # the first set moves the way gravity pulls; each later one reverses at the turning point
        direction = (1.0 if rhs(t0, x)[n] > 0 else -1.0) if k == 0 else -direction

        turning = _Turning(n, direction, float(x[0]))

        def knot(t, x, ref=ref):
            return float(np.prod(x[0] - ref.knots[1:-1])) if ref.knots.size > 2 else 1.0

        sol = solve_ivp(rhs, (t0, t0 + t_max), x, method="DOP853", rtol=rtol, atol=atol, dense_output=True,
                        events=[turning, knot])
        if sol.status != 1:
            raise SynthesisError(f"reference set {k}: no turning point of q1 within {t_max} s ({sol.message})")
        t1 = float(sol.t[-1])
        knots.extend(float(v) for v in sol.t_events[1])
        tk = np.arange(np.ceil(t0 * rate - 1e-9), np.floor(t1 * rate + 1e-9) + 1) / rate + 0.0
        tk = tk[(tk >= t0 - 1e-12) & (tk < t1)] if k + 1 < len(references) else tk[tk <= t1]
        X = sol.sol(tk).T
        q, dq = X[:, :n], X[:, n:]
        acc = [accel(ref, a, b) for a, b in zip(q, dq)]
        ts.append(tk)
        qs.append(q)
        dqs.append(dq)
        ddqs.append(np.array([a[0] for a in acc]).reshape(-1, n))
        us.append(np.array([a[1] for a in acc]).reshape(-1, n - 1))
        x = sol.y[:, -1]
        t0 = t1
        switches.append(t1)
    rec = Recording(np.concatenate(ts), np.vstack(qs), np.vstack(dqs), np.vstack(ddqs), "pd_recording")
    return PDRecording(rec, np.vstack(us), np.array(switches[:-1]), np.array(knots))


def vhc_recording(
    robot: Robot, cs: ConstraintSet, theta0: float, *, turns: int = 2, rate: float = 100.0, t_max: float = 20.0
) -> Recording:
    """Sample the reduced dynamics of ``cs`` from rest at theta0 up to its ``turns``-th turning point.

    Returns q, dq, ddq from eq. (11) at ``rate`` [Hz]; the motion is exactly on the constraints.
    """
    sol = integrate(robot, cs, theta0, 0.0, stop_at=("turning",), turning_count=turns, t_max=t_max)
    if sol.end != "turning":
        raise SynthesisError(f"{cs.name or 'constraint set'}: expected {turns} turning points, "
                             f"the motion ended by {sol.end!r}")
    ddth = acceleration(robot, cs, sol.theta, sol.dtheta)
    th_s = CubicHermiteSpline(sol.t, sol.theta, sol.dtheta)
    dth_s = CubicHermiteSpline(sol.t, sol.dtheta, ddth)
    t = np.arange(0.0, sol.t[-1], 1.0 / rate)
    theta, dtheta = th_s(t), dth_s(t)
    q, dq, ddq = cs.state(theta, dtheta, acceleration(robot, cs, theta, dtheta))
    return Recording(t, q, dq, ddq, f"vhc_recording({cs.name})")


# --- the shipped recordings --------------------------------------------------------------------------


def default_pd_references() -> tuple[NDArray[np.float64], list[PiecewiseReference]]:
    """q0 (C1's start, eq. 37) and two reference sets: C1's line (lift), then a bent C2 (extend),
    the latter sampled at four knots so that r'' jumps three times."""
    c1_definition = C1_DEFINITION
    c1 = linear_constraints(**c1_definition)
    q0 = c1.q(c1_definition["theta0"])
    lift = reference_from_constraints(c1, [2.88, 2.93])
    extend = reference_from_constraints(default_vhc_set(), [2.77, 2.82, 2.86, 2.93])
    return q0, [lift, extend]


def default_pd_recording(robot: Robot) -> PDRecording:
    """The lift-then-extend front step of the shipped ``pd_step_7dof.csv`` (before conversion to 7-DOF)."""
    q0, refs = default_pd_references()
    return pd_recording(robot, q0, refs)


def default_vhc_set() -> ConstraintSet:
    """Known smooth constraints: C2 of eq. (38) bent by a quadratic, phi_i + c_i (theta - 2.79)(theta - 2.91)."""
    c2 = linear_constraints(**C2_DEFINITION)
    bend = np.array([8.0, -10.0, 6.0, 6.0])
    rows = []
    for i in range(1, 5):
        quad = bend[i - 1] * np.poly([2.79, 2.91])
        rows.append(np.polyadd(quad, c2.coeffs[i]))
    return polynomial_constraints(np.array(rows), name="C2bent")


def default_vhc_recording(robot: Robot) -> Recording:
    """The smooth shipped recording ``vhc_smooth.npz``: :func:`default_vhc_set` from rest at 2.91, there and back."""
    return vhc_recording(robot, default_vhc_set(), 2.91, turns=2, rate=100.0)
