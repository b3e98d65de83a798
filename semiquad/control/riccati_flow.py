"""The flows the periodic Riccati solvers propagate (section 5.2): Magnus steps, the Hamiltonian
system of eq. (67), backward subspace sweeps, and the closed-loop check. The solvers that use them
are :func:`semiquad.control.riccati.solve_periodic_riccati`'s methods.

* :class:`PeriodicSystem`: what a periodic linear system x' = A(t) x + B(t) v (eq. 62) provides.

* :func:`magnus_exponentials`: exp(Omega_k) of each step of a grid for x' = F(t) x, by the sixth-order
  Magnus integrator of Blanes, Casas and Ros (three Gauss-Legendre points per step, one matrix
  exponential per step, all steps at once). For the Hamiltonian H(t) of eq. (67) each Omega_k is
  Hamiltonian, so exp(Omega_k) is symplectic and its inverse is exactly -J exp(Omega_k)' J
  (:func:`symplectic_inverse`).
* :func:`backward_sweeps`: the stabilising solution's subspace [X(t); Y(t)] (P = Y X^-1, errata) is the
  stable invariant subspace of the Hamiltonian flow: it contracts forward in time, so carrying it
  forward amplifies round-off toward the unstable directions (an error growing like the monodromy's
  spread). Carried *backward*, the same subspace is the dominant one: errors shrink by
  (largest stable multiplier)^2 per period. Each step applies one inverse step map and a QR
  factorisation (the steps of one sweep are sequential; the QRs of a grid are independent of the
  flow and never formed as a product).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.linalg import expm

from semiquad.errors import ControlError as RiccatiError
from semiquad.errors import NoStabilizingSolutionError


class PeriodicSystem(Protocol):
    """A T-periodic linear system: ``A(t)`` (k, m, m), ``B(t)`` (k, m, p) for times t of shape (k,)."""

    @property
    def period(self) -> float: ...

    def A(self, t: npt.ArrayLike) -> NDArray[np.float64]: ...

    def B(self, t: npt.ArrayLike) -> NDArray[np.float64]: ...


def periodic_spline(t: NDArray[np.float64], Y: NDArray[np.float64]) -> CubicSpline:
    """A periodic cubic spline through Y (k, ...) on the grid t (k,) (Y[-1] is replaced by Y[0])."""
    Y = np.array(Y, copy=True)
    Y[-1] = Y[0]
    return CubicSpline(t, Y, axis=0, bc_type="periodic")


#: a subspace gap that stops shrinking below this is round-off in the sweeps, not slow convergence
STALLED_GAP = 1e-9

_C6 = np.sqrt(15.0) / 10.0  # Gauss-Legendre nodes at 1/2 -+ sqrt(15)/10 and 1/2 of a step


def uniform_grid(period: float, steps: int) -> NDArray[np.float64]:
    """t_k = k T / steps, k = 0..steps (steps >= 4)."""
    if steps < 4:
        raise RiccatiError(f"steps: expected at least 4, found {steps}")
    return np.linspace(0.0, period, steps + 1)


def _comm(X, Y):
    return X @ Y - Y @ X


def magnus_exponentials(
    F: Callable[[NDArray[np.float64]], NDArray[np.float64]], t: NDArray[np.float64]
) -> NDArray[np.float64]:
    """exp(Omega_k) (steps, d, d) for x' = F(t) x on each step [t_k, t_k+1] of ``t``; F(tau) is (k, d, d).

    Sixth-order Magnus (Blanes, Casas, Oteo, Ros, Phys. Rep. 470 (2009), eq. 253):
    a1 = h F(c2), a2 = sqrt(15) h / 3 (F(c3) - F(c1)), a3 = 10 h / 3 (F(c3) - 2 F(c2) + F(c1)),
    C1 = [a1, a2], C2 = -[a1, 2 a3 + C1] / 60, Omega = a1 + a3 / 12 + [-20 a1 - a3 + C1, a2 + C2] / 240.
    """
    h = np.diff(t)
    t0 = t[:-1]
    F1, F2, F3 = F(t0 + (0.5 - _C6) * h), F(t0 + 0.5 * h), F(t0 + (0.5 + _C6) * h)
    hh = h[:, None, None]
    a1 = hh * F2
    a2 = (np.sqrt(15.0) / 3.0) * hh * (F3 - F1)
    a3 = (10.0 / 3.0) * hh * (F3 - 2.0 * F2 + F1)
    C1 = _comm(a1, a2)
    C2 = -_comm(a1, 2.0 * a3 + C1) / 60.0
    Om = a1 + a3 / 12.0 + _comm(-20.0 * a1 - a3 + C1, a2 + C2) / 240.0
    return expm(Om)


def hamiltonian(system: PeriodicSystem, Q: NDArray[np.float64], Rinv: NDArray[np.float64]):
    """H(t) = [[A, -S], [-Q, -A']] (k, 2m, 2m) of eq. (67), S = B R^-1 B'."""

    def H(t):
        A = system.A(t)
        B = system.B(t)
        S = B @ Rinv @ np.swapaxes(B, -1, -2)
        top = np.concatenate([A, -S], axis=-1)
        bot = np.concatenate([np.broadcast_to(-Q, A.shape), -np.swapaxes(A, -1, -2)], axis=-1)
        return np.concatenate([top, bot], axis=-2)

    return H


def symplectic_inverse(E: NDArray[np.float64]) -> NDArray[np.float64]:
    """E^-1 = -J E' J (..., 2m, 2m) for symplectic E (E' J E = J, J = [[0, I], [-I, 0]]): no solve."""
    m = E.shape[-1] // 2
    Et = np.swapaxes(E, -1, -2)
    # -J X J with X = [[a, b], [c, d]] is [[d', -b'], [-c', a']] applied blockwise to X = E'
    a, b = Et[..., :m, :m], Et[..., :m, m:]
    c, d = Et[..., m:, :m], Et[..., m:, m:]
    top = np.concatenate([d, -c], axis=-1)
    bot = np.concatenate([-b, a], axis=-1)
    return np.concatenate([top, bot], axis=-2)


def product(E: NDArray[np.float64]) -> NDArray[np.float64]:
    """E_{N-1} ... E_1 E_0 (d, d)."""
    Phi = np.eye(E.shape[-1])
    for Ek in E:
        Phi = Ek @ Phi
    return Phi


def subspace_gap(U: NDArray[np.float64], V: NDArray[np.float64]) -> float:
    """||V - U U' V||_2 for orthonormal bases U, V (d, m): the sine of the largest principal angle."""
    return float(np.linalg.norm(V - U @ (U.T @ V), 2))


def backward_sweeps(
    Einv: NDArray[np.float64], W_T: NDArray[np.float64], *, tol: float, max_periods: int, min_periods: int = 1
) -> tuple[NDArray[np.float64], int, float]:
    """Sweep a subspace backward over the period until it repeats: (Ws (N+1, 2m, m), periods, gap).

    W_N = W_T; W_k = qr(E_k^-1 W_{k+1}) for k = N-1 .. 0; the next sweep starts from W_N = W_0 of the
    last one, until the gap between W_0 and that sweep's start is below ``tol`` (after at least
    ``min_periods`` sweeps).

    Raises:
        NoStabilizingSolutionError: no repetition within ``max_periods`` (a multiplier on or near the
            unit circle).
    """
    N = Einv.shape[0]
    Ws = np.empty((N + 1,) + W_T.shape)
    W = np.linalg.qr(W_T)[0]
    gap = np.inf
    for period in range(1, max_periods + 1):
        W_start = W
        Ws[N] = W
        for k in range(N - 1, -1, -1):
            W = np.linalg.qr(Einv[k] @ W)[0]
            Ws[k] = W
        gap = subspace_gap(W_start, W)
        if gap < tol and period >= min_periods:
            return Ws, period, gap
    why = (f"the gap stalled at round-off (below {STALLED_GAP:g}): lost precision, not a multiplier on the "
           "unit circle; a larger tol accepts it" if gap < STALLED_GAP else "a multiplier is on or near the unit circle")
    raise NoStabilizingSolutionError(
        f"the backward sweeps did not repeat in {max_periods} periods (subspace gap {gap:.3g}, expected < {tol:g}): "
        f"{why}",
        np.array([], dtype=complex),
    )


def closed_loop_transition(system, gain, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """The transition of x' = (A(t) - B(t) K(t)) x from t[0] to t[-1] (sixth-order Magnus on the
    grid t), (m, m); ``gain(t)`` returns K (k, p, m)."""

    def F(tt):
        return system.A(tt) - system.B(tt) @ gain(tt)

    return product(magnus_exponentials(F, t))


def closed_loop_multipliers(system: PeriodicSystem, gain, *, steps: int = 800) -> NDArray[np.complex128]:
    """Floquet multipliers of x' = (A(t) - B(t) K(t)) x, sorted by modulus (largest first).

    ``gain(t)`` returns K (k, p, m). Sixth-order Magnus over one period.
    """
    mu = np.linalg.eigvals(closed_loop_transition(system, gain, uniform_grid(system.period, steps))).astype(np.complex128)
    return mu[np.argsort(-np.abs(mu))]
