"""Transverse coordinates, the feedback transform and the transverse linearization (thesis section 5.1).

The phase is theta = q1 (constraint sets with ``phase == "q1"``), so q = [theta; phi(theta) + y] and

* eqs. (39)-(40) (errata): y = q_{2..n} - phi(theta), dy = dq_{2..n} - phi'(theta) dtheta, shape (n-1,);
* eq. (58): x_perp = [I, y, dy], size 2n - 1, with I the general integral of eq. (20) relative to the
  nominal orbit (:meth:`semiquad.vhc.orbit.Orbit.general_integral`).

Feedback transform, eqs. (45)-(48). With ddq = M^-1 (B u - C dq - G) = f0 + M^-1 B u and
ddy = ddq_{2..n} - phi' ddtheta - phi'' dtheta^2 = E_L ddq - phi'' dtheta^2, E_L = [-phi', I_{n-1}]
(the rows 2..n of L^-1 in eq. 47; dL/dt [dtheta; dy] = [0; phi'' dtheta^2]):

    ddy = v = N u + R,   N = E_L M^-1 B  (n-1, n-1),   R = E_L f0 - phi'' dtheta^2  (n-1,),
    u = N^-1 (v - R).

Eq. (54) with eq. (55) as the errata read it: write the unactuated row of eq. (4) in (theta, y)
coordinates, F(theta, dtheta, ddtheta, y, dy, ddy) = e1' (M ddq + C dq + G). F = 0 on every solution
and F(., 0, 0, 0) = alpha ddtheta + beta dtheta^2 + gamma = W, so to first order
W = g_v ddy + g_dy dy + g_y y with

    g_v = -dF/dddy = -M_{1,2..n},   g_dy = -dF/ddy = -d(C dq)_1/ddq_{2..n},
    g_y = -dF/dy = -(dM_{1,:}/dq_{2..n} ddq + d(C dq)_1/dq_{2..n} + dG_1/dq_{2..n}),

all on the orbit (y = dy = ddy = 0). With eq. (57), dI/dt = 2 dtheta / alpha (W - beta I), this gives
the T-periodic linear system of eqs. (59)-(60), x_perp' = A(t) x_perp + B(t) v:

    A = [[a11, a12, a13], [0, 0, I], [0, 0, 0]],  B = [[b1], [0], [I]],
    a11 = -2 dtheta* beta / alpha,  a12 = 2 dtheta* g_y / alpha,  a13 = 2 dtheta* g_dy / alpha,
    b1 = 2 dtheta* g_v / alpha.

Everything is generic in n and vectorized over leading axes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from semiquad.errors import ControlError
from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.orbit import Orbit
from semiquad.vhc.reduced import coefficients

#: The transverse coordinates are undefined for these inputs (phase, sizes). (the ControlError stage's
#: class itself)
TransverseError = ControlError


def _check(robot: Robot, cs: ConstraintSet) -> None:
    if cs.phase != "q1":
        raise TransverseError(f"transverse coordinates need phase 'q1' (theta = q1), found {cs.phase!r}")
    if cs.n != robot.n:
        raise TransverseError(f"constraint set {cs.name!r} has {cs.n} coordinates, the robot {robot.n}")


# --- dynamics terms, eq. (4) ------------------------------------------------------------------------


class DynamicsTerms(NamedTuple):
    """M (..., n, n), c = C dq (..., n), G (..., n) at one state, computed once."""

    M: NDArray[np.float64]
    c: NDArray[np.float64]
    G: NDArray[np.float64]


def dynamics_terms(robot: Robot, q: NDArray[np.float64], dq: NDArray[np.float64]) -> DynamicsTerms:
    """M, C dq, G of eq. (4); C dq from the Christoffel symbols of eq. (6) (errata) and dM/dq.

    c_k = sum_ij (dM_kj/dq_i - 1/2 dM_ij/dq_k) dq_i dq_j; equal to ``robot.coriolis_times_dq`` and
    cheaper for the generated model.
    """
    dM = robot.mass_matrix_derivative(q)  # [k, i, j] = dM_ij / dq_k
    c = np.einsum("...ikj,...i,...j->...k", dM, dq, dq) - 0.5 * np.einsum("...kij,...i,...j->...k", dM, dq, dq)
    return DynamicsTerms(robot.mass_matrix(q), c, robot.gravity(q))


# --- coordinates, eqs. (39), (40), (58) -------------------------------------------------------------


def errors(cs: ConstraintSet, q: npt.ArrayLike, dq: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """y = q_{2..n} - phi(q1), dy = dq_{2..n} - phi'(q1) dq1 (eqs. 39-40, errata), each (..., n-1) [rad], [rad/s]."""
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    th = q[..., 0]
    y = q[..., 1:] - cs.q(th)[..., 1:]
    dy = dq[..., 1:] - cs.dq_dtheta(th)[..., 1:] * dq[..., :1]
    return y, dy


def coordinates(orbit: Orbit, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
    """x_perp = [I, y, dy] of eq. (58), shape (..., 2n-1); I [rad^2/s^2], y [rad], dy [rad/s]."""
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    y, dy = errors(orbit.cs, q, dq)
    I = orbit.general_integral(q[..., 0], dq[..., 0])
    return np.concatenate([I[..., None], y, dy], axis=-1)


def state_from_coordinates(
    orbit: Orbit, theta: npt.ArrayLike, x_perp: npt.ArrayLike, direction: npt.ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The state (q, dq) with phase ``theta`` and transverse coordinates x_perp (inverse of :func:`coordinates`).

    dtheta = direction * sqrt(Y*(theta) + I); ``direction`` is the sign of dtheta (+1 or -1).
    """
    cs = orbit.cs
    theta = np.asarray(theta, dtype=float)
    x = np.asarray(x_perp, dtype=float)
    m = cs.n - 1
    I, y, dy = x[..., 0], x[..., 1 : 1 + m], x[..., 1 + m :]
    dth = np.asarray(direction, dtype=float) * np.sqrt(np.clip(orbit.Y(theta) + I, 0.0, None))
    q = cs.q(theta).copy()
    q[..., 1:] += y
    dq = cs.dq_dtheta(theta) * dth[..., None]
    dq[..., 1:] += dy
    return q, dq


# --- feedback transform, eqs. (45)-(48) -------------------------------------------------------------


class FeedbackTransform(NamedTuple):
    """v = N u + R (eq. 48) at a state, and the open-loop acceleration terms behind it.

    N: (..., n-1, n-1); R: (..., n-1) [rad/s^2]; MinvB: M^-1 B (..., n, n-1); f0: M^-1 (-C dq - G) (..., n).
    """

    N: NDArray[np.float64]
    R: NDArray[np.float64]
    MinvB: NDArray[np.float64]
    f0: NDArray[np.float64]

    def torque(self, v: npt.ArrayLike) -> NDArray[np.float64]:
        """u = N^-1 (v - R), shape (..., n-1) [N m]; v = ddy [rad/s^2]."""
        rhs = np.asarray(v, dtype=float) - self.R
        return np.asarray(np.linalg.solve(self.N, rhs[..., None])[..., 0], dtype=np.float64)

    def acceleration(self, u: npt.ArrayLike) -> NDArray[np.float64]:
        """ddq = f0 + M^-1 B u of eq. (45), shape (..., n) [rad/s^2]."""
        return self.f0 + np.einsum("...ij,...j->...i", self.MinvB, np.asarray(u, dtype=float))


def feedback_transform(robot: Robot, cs: ConstraintSet, q: npt.ArrayLike, dq: npt.ArrayLike) -> FeedbackTransform:
    """N(theta, y) and R(theta, dtheta, y, dy) of eq. (47) at states (q, dq), each (..., n)."""
    _check(robot, cs)
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    n = robot.n
    M, c, G = dynamics_terms(robot, q, dq)
    rhs = np.concatenate([np.broadcast_to(robot.B, M.shape[:-2] + (n, n - 1)), -(c + G)[..., None]], axis=-1)
    sol = np.linalg.solve(M, rhs)
    MinvB, f0 = sol[..., :-1], sol[..., -1]
    th, dth = q[..., 0], dq[..., 0]
    d1 = cs.dq_dtheta(th)[..., 1:]
    d2 = cs.d2q_dtheta2(th)[..., 1:]
    N = MinvB[..., 1:, :] - d1[..., :, None] * MinvB[..., :1, :]
    R = f0[..., 1:] - d1 * f0[..., :1] - d2 * dth[..., None] ** 2
    return FeedbackTransform(N, R, MinvB, f0)


# --- eq. (54): the coefficients g_v, g_dy, g_y -----------------------------------------------------


class GCoefficients(NamedTuple):
    """g_v [kg m^2], g_dy [kg m^2 / s], g_y [N m / rad] of eq. (54), each shape (..., n-1)."""

    g_v: NDArray[np.float64]
    g_dy: NDArray[np.float64]
    g_y: NDArray[np.float64]


def g_coefficients(
    robot: Robot, cs: ConstraintSet, theta: npt.ArrayLike, dtheta: npt.ArrayLike, ddtheta: npt.ArrayLike,
    *, h: float = 1e-3,
) -> GCoefficients:
    """The partial derivatives of eq. (54) (errata to eq. 55) on the constraint manifold.

    d(C dq)/ddq is a central difference with unit step, exact for the quadratic C(q, dq) dq;
    d(C dq)/dq is a fourth-order central difference with step ``h`` [rad] (truncation ~ h^4); the other
    derivatives are the model's analytic dM/dq and dG/dq.
    """
    _check(robot, cs)
    theta = np.asarray(theta, dtype=float)
    q, dq, ddq = cs.state(theta, dtheta, ddtheta)
    n = robot.n
    M = robot.mass_matrix(q)
    dM = robot.mass_matrix_derivative(q)
    dG = robot.gravity_jacobian(q)
    E = np.eye(n)
    g_v = -M[..., 0, 1:]
    c0 = lambda qq, vv: dynamics_terms(robot, qq, vv).c[..., 0]  # noqa: E731
    g_dy = np.stack([-(c0(q, dq + E[j]) - c0(q, dq - E[j])) / 2.0 for j in range(1, n)], axis=-1)
    dc_dq = np.stack(
        [
            (c0(q - 2 * h * E[j], dq) - 8 * c0(q - h * E[j], dq) + 8 * c0(q + h * E[j], dq) - c0(q + 2 * h * E[j], dq))
            / (12 * h)
            for j in range(1, n)
        ],
        axis=-1,
    )
    dMddq = np.einsum("...kj,...j->...k", dM[..., 1:, 0, :], ddq)
    g_y = -(dMddq + dc_dq + dG[..., 0, 1:])
    return GCoefficients(g_v, g_dy, g_y)


# --- eqs. (59)-(60): the transverse linearization ---------------------------------------------------


def linearization_matrices(
    robot: Robot, cs: ConstraintSet, theta: npt.ArrayLike, dtheta: npt.ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A (..., 2n-1, 2n-1) and B (..., 2n-1, n-1) of eqs. (59)-(60) at orbit points (theta*, dtheta*).

    ddtheta* follows from eq. (12) at the point.
    """
    theta = np.asarray(theta, dtype=float)
    dtheta = np.asarray(dtheta, dtype=float)
    al, be, ga = coefficients(robot, cs, theta).unactuated
    ddtheta = -(be * dtheta**2 + ga) / al
    g = g_coefficients(robot, cs, theta, dtheta, ddtheta)
    n = robot.n
    m = n - 1
    k = 2 * dtheta / al
    A = np.zeros(theta.shape + (2 * m + 1, 2 * m + 1))
    Bm = np.zeros(theta.shape + (2 * m + 1, m))
    A[..., 0, 0] = -k * be
    A[..., 0, 1 : 1 + m] = k[..., None] * g.g_y
    A[..., 0, 1 + m :] = k[..., None] * g.g_dy
    A[..., 1 : 1 + m, 1 + m :] = np.eye(m)
    Bm[..., 0, :] = k[..., None] * g.g_v
    Bm[..., 1 + m :, :] = np.eye(m)
    return A, Bm


@dataclass(frozen=True, eq=False)
class TransverseLinearization:
    """The T-periodic system x_perp' = A(t) x_perp + B(t) v of eq. (62) along an orbit.

    A(t), B(t) are periodic cubic splines through exact samples (eqs. 59-60) on a uniform grid of
    ``samples`` points per period; :meth:`exact` evaluates eqs. (59)-(60) directly.

    Attributes:
        orbit: the nominal orbit; period: T [s]; t: sample times (samples + 1,), A_samples, B_samples.
    """

    orbit: Orbit
    t: NDArray[np.float64] = field(repr=False)
    A_samples: NDArray[np.float64] = field(repr=False)
    B_samples: NDArray[np.float64] = field(repr=False)
    _A: CubicSpline = field(repr=False)
    _B: CubicSpline = field(repr=False)

    @property
    def period(self) -> float:
        return self.orbit.period

    @property
    def n_states(self) -> int:
        return int(self.A_samples.shape[-1])

    @property
    def n_inputs(self) -> int:
        return int(self.B_samples.shape[-1])

    def A(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """A(t), shape t.shape + (2n-1, 2n-1); t wrapped modulo T."""
        return self._A(self.orbit.wrap(t))

    def B(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """B(t), shape t.shape + (2n-1, n-1)."""
        return self._B(self.orbit.wrap(t))

    def exact(self, t: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A(t), B(t) evaluated from eqs. (59)-(60) at the orbit point at t (no interpolation)."""
        th, dth, _ = self.orbit.at(t)
        return linearization_matrices(self.orbit.robot, self.orbit.cs, th, dth)


def transverse_linearization(orbit: Orbit, *, samples: int = 800) -> TransverseLinearization:
    """Sample eqs. (59)-(60) along ``orbit`` at ``samples`` uniform times and spline them periodically."""
    _check(orbit.robot, orbit.cs)
    t = np.linspace(0.0, orbit.period, samples + 1)
    th, dth, _ = orbit.at(t[:-1])
    A, B = linearization_matrices(orbit.robot, orbit.cs, th, dth)
    A = np.concatenate([A, A[:1]])
    B = np.concatenate([B, B[:1]])
    for a in (t, A, B):
        a.setflags(write=False)
    return TransverseLinearization(
        orbit, t, A, B, CubicSpline(t, A, axis=0, bc_type="periodic"), CubicSpline(t, B, axis=0, bc_type="periodic")
    )
