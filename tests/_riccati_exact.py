"""Periodic Riccati problems with exact solutions: a constant system seen in rotating coordinates.

Take a constant system x' = A x + B u with weights Q, R and its algebraic Riccati solution P (CARE,
``scipy.linalg.solve_continuous_are``). Under a T-periodic change of coordinates z = S(t) x,

    z' = A_z(t) z + B_z(t) u,   A_z = S A S^-1 + S' S^-1,   B_z = S B,   Q_z = S^-T Q S^-1,

and the value function x' P x = z' P_z z gives the periodic Riccati solution (eq. 64) exactly:

    P_z(t) = S(t)^-T P S(t)^-1,   K_z(t) = K S(t)^-1,   closed-loop multipliers exp(eig(A - B K) T).

Here S(t) = U exp(omega t G) U' with U orthogonal, G block-diagonal with 2x2 blocks k_i [[0, -1],
[1, 0]] (integer k_i: S is T-periodic, omega = 2 pi / T) and zeros elsewhere, so S' S^-1 = omega U G U'
is constant and S^-T = S. Q_z is constant when Q commutes with every S(t): Q = U D U' with D equal on
each rotating pair (the solvers take a constant Q). A and B are random and do not commute with S, so
A_z(t), B_z(t) genuinely vary over the period.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.linalg import solve_continuous_are


@dataclass(frozen=True, eq=False)
class RotatedProblem:
    """A constant system (A, B, Q, R) in the rotating coordinates z = S(t) x (module docstring).

    Attributes:
        name: a label. period: T [s]. freqs: the integer k_i of the rotating pairs.
        A0 (m, m), B0 (m, p), R (p, p): the constant system; Q (m, m): the weight (the same in z and x).
        U (m, m): orthogonal; P_care (m, m): the CARE solution of the constant system.
    """

    name: str
    period: float
    freqs: tuple[int, ...]
    A0: NDArray[np.float64] = field(repr=False)
    B0: NDArray[np.float64] = field(repr=False)
    Q: NDArray[np.float64] = field(repr=False)
    R: NDArray[np.float64] = field(repr=False)
    U: NDArray[np.float64] = field(repr=False)
    P_care: NDArray[np.float64] = field(repr=False)

    @property
    def omega(self) -> float:
        return 2.0 * np.pi / self.period

    def _G(self) -> NDArray[np.float64]:
        m = self.A0.shape[0]
        G = np.zeros((m, m))
        for i, k in enumerate(self.freqs):
            G[2 * i + 1, 2 * i], G[2 * i, 2 * i + 1] = k, -k
        return G

    def S(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """S(t) = U exp(omega t G) U', shape t.shape + (m, m) (orthogonal)."""
        t = np.asarray(t, dtype=float)
        m = self.A0.shape[0]
        E = np.broadcast_to(np.eye(m), t.shape + (m, m)).copy()
        for i, k in enumerate(self.freqs):
            c, s = np.cos(k * self.omega * t), np.sin(k * self.omega * t)
            a, b = 2 * i, 2 * i + 1
            E[..., a, a], E[..., a, b], E[..., b, a], E[..., b, b] = c, -s, s, c
        return self.U @ E @ self.U.T

    def A(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """A_z(t) = S A S' + omega U G U', shape t.shape + (m, m)."""
        S = self.S(np.atleast_1d(np.asarray(t, dtype=float)))
        return S @ self.A0 @ np.swapaxes(S, -1, -2) + self.omega * (self.U @ self._G() @ self.U.T)

    def B(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """B_z(t) = S B, shape t.shape + (m, p)."""
        return self.S(np.atleast_1d(np.asarray(t, dtype=float))) @ self.B0

    def exact_P(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """P_z(t) = S P S', shape t.shape + (m, m)."""
        S = self.S(np.asarray(t, dtype=float))
        return S @ self.P_care @ np.swapaxes(S, -1, -2)

    def exact_multipliers(self) -> NDArray[np.complex128]:
        """exp(eig(A - B K) T) (m,), largest modulus first."""
        K = np.linalg.solve(self.R, self.B0.T @ self.P_care)
        mu = np.exp(np.linalg.eigvals(self.A0 - self.B0 @ K) * self.period)
        return mu[np.argsort(-np.abs(mu))]


def rotated_problem(
    name: str, m: int, p: int, period: float, freqs: tuple[int, ...], *, seed: int = 0, instability: float = 1.0
) -> RotatedProblem:
    """A random constant system (seeded) of m states and p inputs, rotating pairs ``freqs`` (2 len(freqs) <= m).

    A = a random matrix whose eigenvalues' real parts reach about ``instability`` [1/s] (open-loop unstable),
    B random; Q = U D U' with D equal on each rotating pair (positive definite), R = diag in [0.5, 2].
    """
    if 2 * len(freqs) > m:
        raise ValueError(f"freqs: expected at most {m // 2} rotating pairs for m = {m}, found {len(freqs)}")
    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(m, m)) / np.sqrt(m)
    A0 += (instability - np.linalg.eigvals(A0).real.max()) * np.eye(m)
    B0 = rng.normal(size=(m, p))
    U = np.linalg.qr(rng.normal(size=(m, m)))[0]
    d = rng.uniform(0.5, 3.0, m)
    for i in range(len(freqs)):
        d[2 * i + 1] = d[2 * i]
    Q = U @ np.diag(d) @ U.T
    Q = 0.5 * (Q + Q.T)
    R = np.diag(rng.uniform(0.5, 2.0, p))
    P = solve_continuous_are(A0, B0, Q, R)
    return RotatedProblem(name, float(period), tuple(freqs), A0, B0, Q, R, U, 0.5 * (P + P.T))


def exact_family() -> tuple[RotatedProblem, ...]:
    """The test family: several dimensions, periods and rotation speeds, including a fast rotation."""
    return (
        rotated_problem("m=2, slow rotation", 2, 1, 2.0, (1,), seed=1),
        rotated_problem("m=3, one pair", 3, 1, 1.3, (2,), seed=2),
        rotated_problem("m=4, two pairs", 4, 2, 3.6, (1, 3), seed=3),
        rotated_problem("m=5, transverse-sized", 5, 2, 2.5, (1, 2), seed=4, instability=2.0),
        rotated_problem("m=9, transverse-sized", 9, 4, 3.0, (1, 2), seed=5),
        rotated_problem("m=4, fast rotation", 4, 2, 1.0, (12, 5), seed=6),
    )


def relative_error(P: NDArray[np.float64], P_exact: NDArray[np.float64]) -> NDArray[np.float64]:
    """||P(t_k) - P_exact(t_k)||_F / ||P_exact(t_k)||_F per grid point (k,)."""
    return np.linalg.norm(P - P_exact, axis=(-2, -1)) / np.linalg.norm(P_exact, axis=(-2, -1))
