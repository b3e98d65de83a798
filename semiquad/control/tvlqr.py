"""A time-varying LQR on the full state along the orbit: the classic trajectory-tracking alternative.

Old Drake's ``tvlqr`` linearizes the full dynamics along a nominal trajectory and solves the Riccati
equation backwards along it. For a periodic orbit the same idea gives a periodic Riccati equation,
solved here by :func:`semiquad.control.riccati.solve_periodic_riccati` (the solver of section 5.2):

* nominal: q*(t), dq*(t) on the orbit, ddq*(t) = phi' ddtheta* + phi'' dtheta*^2, and the torque
  u*(t) = [M ddq* + C dq* + G]_{2..n} (eq. 13: the unactuated row is zero on the orbit);
* linearization of eq. (45), x = [q; dq] (2n), dx = x - x*(t), du = u - u*(t):

      dx' = A(t) dx + B(t) du,   A = [[0, I], [d ddq/dq, d ddq/ddq]],   B = [[0], [M^-1 B]],

  with d ddq/dq, d ddq/ddq by central differences of ``Robot.forward_dynamics`` at (x*, u*) and B
  exact, on a uniform grid, splined periodically (:class:`FullStateLinearization`);
* u = u*(tau) - K(tau) (x - x*(tau)), K = R^-1 B' P (eq. 64 for the 2n-state system).

The phase direction. Along the orbit of an *autonomous* closed loop, the tangent x*'(t) is a neutral
direction (a Floquet multiplier 1): a solution shifted in time is still a solution. The system above
is not autonomous: it is driven by the open-loop torque u*(t), and a time shift of the state is not a
solution of it (it would need the shifted u*). So (A, B) has no neutral mode forced by the orbit, and
with the clock as phase ('time', as tvlqr does) the periodic Riccati equation has a stabilising
solution whenever (A, B) is stabilisable: the controller brings the robot back onto x*(t) at the
clock's time, spending torque to catch up with a phase it has lost. ``discount`` > 0 solves the
problem for A - discount I (a cost discounted by exp(-2 discount t)): the closed loop's multipliers
are exp(discount T) times those of the discounted design, so a mode the input cannot reach may stay
marginal rather than make the solver fail. Whether it is needed is measured, not assumed: on C1 and
C2 the plain problem (discount 0) has a stabilising solution (``tests/test_tvlqr.py``), so the shipped
design uses none; :meth:`FullStateLinearization.open_loop_multipliers` shows what the gain faces. With the projection phase ('projection': tau the orbit point nearest to (theta, dtheta),
:meth:`semiquad.vhc.orbit.Orbit.project`) the controller becomes a state feedback, the closed loop
autonomous, and the tangent direction neutral again (multiplier 1): the robot returns to the orbit,
not to the clock. The gain is the same; only where it is read differs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from semiquad.control.controller import Schedule, check_schedule
from semiquad.control.riccati import Method, PeriodicRiccatiSolution, solve_periodic_riccati
from semiquad.control.riccati_flow import closed_loop_transition, magnus_exponentials, product, uniform_grid
from semiquad.control.transverse import coordinates
from semiquad.errors import ControlError
from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.orbit import Orbit, periodic_orbit

#: Weights of the full-state design (:func:`full_state_weights`): q [rad], dq [rad/s], u [N m]. On C1,
#: r = 10 puts the fastest eigenvalue of A - B K near 145 1/s and the largest closed-loop multiplier at
#: 0.033 (the transverse controller's: 0.005); r = 0.1 gives 1450 1/s and 5e-4, a stiff closed loop
#: (DOP853 takes ~30,000 evaluations for four periods) that a 4 ms sampled controller cannot hold.
TVLQR_WEIGHTS: dict[str, float] = {"w_q": 100.0, "w_dq": 1.0, "r": 10.0}


def nominal(orbit: Orbit, t: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                                     NDArray[np.float64]]:
    """q*(t), dq*(t), ddq*(t) (t.shape + (n,)) and u*(t) (t.shape + (n-1,)) [N m] on the orbit."""
    th, dth, ddth = orbit.at(t)
    q, dq = orbit.cs.state(th, dth)
    d1 = orbit.cs.dq_dtheta(th)
    d2 = orbit.cs.d2q_dtheta2(th)
    ddq = d1 * ddth[..., None] + d2 * (dth**2)[..., None]
    u = orbit.robot.inverse_dynamics(q, dq, ddq)[..., 1:]
    return q, dq, ddq, u


def full_jacobians(robot: Robot, q: NDArray[np.float64], dq: NDArray[np.float64], u: NDArray[np.float64], *,
                   h: float = 1e-6) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A (k, 2n, 2n) and B (k, 2n, n-1) of x' = (dq, forward_dynamics(q, dq, u)) at k states.

    d ddq/dq and d ddq/ddq by central differences (step h [rad], [rad/s]: truncation ~h^2, round-off
    ~1e-16 / h); d ddq/du = M^-1 B exactly."""
    k, n = q.shape
    A = np.zeros((k, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    E = np.eye(n) * h
    Q0 = np.repeat(q[:, None], n, axis=1)
    D0 = np.repeat(dq[:, None], n, axis=1)
    qs = np.concatenate([Q0 + E, Q0 - E, Q0, Q0], axis=1)  # (k, 4n, n): q +- h e_i, then dq +- h e_i
    dqs = np.concatenate([D0, D0, D0 + E, D0 - E], axis=1)
    us = np.repeat(u[:, None], 4 * n, axis=1)
    f = robot.forward_dynamics(qs, dqs, us)  # (k, 4n, n)
    A[:, n:, :n] = np.swapaxes((f[:, :n] - f[:, n : 2 * n]) / (2 * h), -1, -2)
    A[:, n:, n:] = np.swapaxes((f[:, 2 * n : 3 * n] - f[:, 3 * n :]) / (2 * h), -1, -2)
    B = np.zeros((k, 2 * n, n - 1))
    B[:, n:] = np.linalg.solve(robot.mass_matrix(q), np.broadcast_to(robot.B, (k, n, n - 1)))
    return A, B


@dataclass(frozen=True, eq=False)
class FullStateLinearization:
    """dx' = A(t) dx + B(t) du along the orbit, 2n states, n-1 inputs (a
    :class:`semiquad.control.riccati_flow.PeriodicSystem`), periodic cubic splines through the samples.

    ``discount`` [1/s] is subtracted from A's diagonal (the module docstring); 0 is the plain system."""

    orbit: Orbit
    t: NDArray[np.float64] = field(repr=False)
    A_samples: NDArray[np.float64] = field(repr=False)
    B_samples: NDArray[np.float64] = field(repr=False)
    _A: CubicSpline = field(repr=False)
    _B: CubicSpline = field(repr=False)
    _nominal: CubicSpline = field(repr=False)
    discount: float = 0.0

    @property
    def period(self) -> float:
        return self.orbit.period

    def A(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """A(t) - discount I, shape t.shape + (2n, 2n); t wrapped modulo T."""
        A = self._A(self.orbit.wrap(t))
        return A - self.discount * np.eye(A.shape[-1]) if self.discount else A

    def B(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """B(t), shape t.shape + (2n, n-1)."""
        return self._B(self.orbit.wrap(t))

    def with_discount(self, discount: float) -> FullStateLinearization:
        if not (np.isfinite(discount) and discount >= 0):
            raise ControlError(f"discount: expected a finite number >= 0 [1/s], found {discount!r}")
        return FullStateLinearization(self.orbit, self.t, self.A_samples, self.B_samples, self._A, self._B,
                                      self._nominal, float(discount))

    def nominal(self, t: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """x*(t) = (q*, dq*) and u*(t) from a periodic spline through :func:`nominal` at 8 times the
        linearization's samples (one spline call per control call, not a model call)."""
        z = self._nominal(self.orbit.wrap(t))
        n = self.orbit.robot.n
        return z[..., :n], z[..., n : 2 * n], z[..., 2 * n :]

    def open_loop_multipliers(self, *, steps: int = 800) -> NDArray[np.complex128]:
        """Floquet multipliers of dx' = A(t) dx (2n,), largest modulus first."""
        mu = np.linalg.eigvals(product(magnus_exponentials(self.A, uniform_grid(self.period, steps))))
        return mu.astype(np.complex128)[np.argsort(-np.abs(mu))]


def full_state_linearization(orbit: Orbit, *, samples: int = 400, h: float = 1e-6) -> FullStateLinearization:
    """Sample A(t), B(t) at ``samples`` uniform times over the period and spline them periodically."""
    if orbit.cs.n != orbit.robot.n:
        raise ControlError(f"constraint set {orbit.cs.name!r} has {orbit.cs.n} coordinates, the robot {orbit.robot.n}")
    t = np.linspace(0.0, orbit.period, samples + 1)
    q, dq, _, u = nominal(orbit, t[:-1])
    A, B = full_jacobians(orbit.robot, q, dq, u, h=h)
    A = np.concatenate([A, A[:1]])
    B = np.concatenate([B, B[:1]])
    tn = np.linspace(0.0, orbit.period, 8 * samples + 1)
    qn, dqn, _, un = nominal(orbit, tn[:-1])
    Z = np.concatenate([qn, dqn, un], axis=-1)
    Z = np.concatenate([Z, Z[:1]])
    for a in (t, A, B):
        a.setflags(write=False)
    return FullStateLinearization(orbit, t, A, B, CubicSpline(t, A, axis=0, bc_type="periodic"),
                                  CubicSpline(t, B, axis=0, bc_type="periodic"),
                                  CubicSpline(tn, Z, axis=0, bc_type="periodic"))


def full_state_weights(n: int, *, w_q: float | None = None, w_dq: float | None = None,
                       r: float | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Q = diag(w_q 1_n, w_dq 1_n) (2n, 2n), R = r 1_{n-1}; left-out weights from :data:`TVLQR_WEIGHTS`."""
    d = TVLQR_WEIGHTS
    w_q = d["w_q"] if w_q is None else w_q
    w_dq = d["w_dq"] if w_dq is None else w_dq
    r = d["r"] if r is None else r
    return np.diag(np.r_[np.full(n, w_q), np.full(n, w_dq)]), r * np.eye(n - 1)


@dataclass(frozen=True, eq=False)
class TVLQRController:
    """u = u*(tau) - K(tau) (x - x*(tau)) on the full state x = [q; dq] (module docstring).

    Attributes:
        orbit, linearization, riccati: the nominal orbit, its full-state linearization (with the
            design's discount), the periodic Riccati solution (K (p, 2n)).
        schedule: 'time' (tau = t mod T, as tvlqr does) or 'projection'.
        design_time: wall time [s] of :func:`design_tvlqr` (orbit, linearization, Riccati).
    """

    orbit: Orbit
    linearization: FullStateLinearization = field(repr=False)
    riccati: PeriodicRiccatiSolution = field(repr=False)
    schedule: Schedule = "time"
    design_time: float = float("nan")

    @property
    def name(self) -> str:
        return f"TV-LQR ({self.schedule})"

    def with_schedule(self, schedule: Schedule) -> TVLQRController:
        return TVLQRController(self.orbit, self.linearization, self.riccati, check_schedule(schedule),
                               self.design_time)

    def phase(self, t: npt.ArrayLike, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        if self.schedule == "time":
            return self.orbit.wrap(t)
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        return self.orbit.project(q[..., 0], dq[..., 0])[0]

    def _torque(self, t, q, dq):
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        tau = self.phase(np.broadcast_to(np.asarray(t, float), q.shape[:-1]), q, dq)
        qs, dqs, us = self.linearization.nominal(tau)
        dx = np.concatenate([q - qs, dq - dqs], axis=-1)
        du = -np.einsum("...ij,...j->...i", self.riccati.gain(tau), dx)
        return us + du, du, tau

    def torque(self, t, q, dq) -> NDArray[np.float64]:
        """u (..., n-1) [N m] at times t (...) and states (q, dq) (..., n)."""
        return self._torque(t, q, dq)[0]

    def closed_loop(self, t, q, dq) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        u = self._torque(t, q, dq)[0]
        return u, self.orbit.robot.forward_dynamics(q, dq, u)

    def evaluate(self, t, q, dq):
        """(u, du = u - u*, x_perp = [I, y, dy] (eq. 58, for comparison), tau)."""
        u, du, tau = self._torque(t, q, dq)
        return u, du, coordinates(self.orbit, q, dq), tau


def design_tvlqr(
    robot: Robot,
    cs: ConstraintSet,
    theta0: float,
    *,
    Q: npt.ArrayLike | None = None,
    R: npt.ArrayLike | None = None,
    steps: int = 1600,
    samples: int = 400,
    schedule: Schedule = "time",
    discount: float = 0.0,
    orbit: Orbit | None = None,
    method: Method = "orthogonal",
    tol: float = 1e-11,
) -> TVLQRController:
    """Orbit from rest at ``theta0`` (or ``orbit``), its full-state linearization, the periodic Riccati gain.

    Q, R default to :func:`full_state_weights` (n). ``method`` defaults to orthogonal iteration with
    subspace tolerance ``tol``: the open loop's multipliers spread over 15 decades (C1: 5e10 down to
    1e-5; C2: 3e15 down to 0.3), so the Hamiltonian monodromy of the one-shot method overflows, and
    the backward sweeps' subspace gap stalls at a few 1e-13 (round-off, not a multiplier near the unit
    circle: the closed loop's largest is 5e-4 on C1), above the solver's default 1e-13. P(t) changes
    fast along the orbit, so the grid is fine (1600 steps: the residual of eq. (64) between grid points
    falls as steps^-4, 4e-6 on C1 at 800 steps). ``method='backward'`` gives the same gain in ~2 s.

    Raises:
        ControlError: weights of the wrong size; no stabilising solution
            (:class:`semiquad.errors.NoStabilizingSolutionError`; try ``discount`` > 0).
    """
    tic = time.perf_counter()
    orbit = orbit if orbit is not None else periodic_orbit(robot, cs, theta0)
    n = orbit.robot.n
    Qd, Rd = full_state_weights(n)
    Q = Qd if Q is None else np.asarray(Q, dtype=float)
    R = Rd if R is None else np.asarray(R, dtype=float)
    lin = full_state_linearization(orbit, samples=samples).with_discount(discount)
    opts = {"tol": tol} if method == "orthogonal" else {}
    sol = solve_periodic_riccati(lin, Q, R, steps=steps, method=method, **opts)
    return TVLQRController(orbit, lin, sol, check_schedule(schedule), time.perf_counter() - tic)


def true_multipliers(controller: TVLQRController, *, steps: int = 800) -> NDArray[np.complex128]:
    """Floquet multipliers of dx' = (A(t) - B(t) K(t)) dx for the undiscounted A (2n,), largest first."""
    lin = controller.linearization.with_discount(0.0)
    mu = np.linalg.eigvals(closed_loop_transition(lin, controller.riccati.gain, uniform_grid(lin.period, steps)))
    return mu.astype(np.complex128)[np.argsort(-np.abs(mu))]


__all__ = [
    "FullStateLinearization",
    "TVLQRController",
    "TVLQR_WEIGHTS",
    "design_tvlqr",
    "full_jacobians",
    "full_state_linearization",
    "full_state_weights",
    "nominal",
    "true_multipliers",
]
