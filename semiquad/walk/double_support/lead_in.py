"""The constraints of the double support's lead-in and their Jacobian, for all samples at once.

:func:`semiquad.walk.double_support.feasible_reference.plan_feasible_reconfiguration` asks, for coefficients c (5 K),
that the reference X_k = proj(G_k(c)), G_k = base_k + [0, 0, sum_j c_ij b_j(t_k)] (k = 1 .. N - 2,
the end poses fixed), splined in t (clamped: dX = D1 X, ddX = D2 X, D1 and D2 (N, N) fixed by the
knots), keeps both feet's cone margins and every joint's height g(c) >= 0 at every sample. Finite
differences of g cost 5 K + 1 evaluations of N projections and N force distributions each; here
(all exact to rounding or to a local second-order finite difference, ``tests/test_feasible_reference.py``):

* proj: the Gauss-Newton iteration of :func:`~semiquad.walk.double_support.closed_chain.project_to_chain` on all
  samples at once (:func:`~semiquad.walk.double_support.closed_chain.project_to_chain_batch`), carrying its
  tangents dX_k/dG_k along the five joint angles (forward mode through every step);
* dX_k/dc_ij = (dX_k/dG_k)[:, 2 + i] b_j(t_k); the spline's D1, D2 carry it to dX, ddX;
* the heights' rows are the joint Jacobians; the cone margins m_k(X, dX, ddX) (2,) of
  :func:`~semiquad.walk.double_support.force_distribution.distribute` are differentiated per sample in their own 21
  inputs (central differences: they are piecewise smooth, the kinks where the best internal force
  changes its pair of lines or a tangential force its sign), then chained.

Units: t [s], lengths [m], angles [rad], forces [N].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from semiquad.model.floating import FloatingModel
from semiquad.walk.double_support.closed_chain import DoubleSupportError, project_to_chain_batch
from semiquad.walk.double_support.force_distribution import distribute
from semiquad.walk.double_support.kernel import kernel

_FD = 1e-6  # relative step of the margins' central differences


def spline_matrices(t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """D1, D2 (N, N): the clamped cubic spline through values y at the knots t has derivatives
    D1 y and D2 y there (the spline is linear in its data)."""
    sp = CubicSpline(t, np.eye(len(t)), axis=0, bc_type="clamped")
    return sp(t, 1), sp(t, 2)


def margins(model: FloatingModel, X, dX, ddX, mu: float) -> NDArray[np.float64]:
    """Both feet's cone margins mu F_y - |F_x| [N] of the best internal force (never relaxed) for
    states (n, 7) each, shape (n, 2): one call of the compiled kernel, else numpy state by state."""
    k = kernel(model)
    if k is not None:
        return k.margins(np.concatenate([X, dX, ddX], axis=1), mu)
    out = np.empty((len(X), 2))
    for i, (x, v, a) in enumerate(zip(X, dX, ddX)):
        cmd = distribute(model, x, v, a, mu=mu, margin=-1e300, compiled=False)[0]
        out[i] = cmd.margin_hind, cmd.margin_front
    return out


def margin_jacobians(model: FloatingModel, X, dX, ddX, mu: float) -> NDArray[np.float64]:
    """d(margins)/d(X, dX, ddX) per state, shape (n, 2, 21), by central differences."""
    S = np.concatenate([X, dX, ddX], axis=1)  # (n, 21)
    n = len(S)
    h = _FD * np.maximum(1.0, np.abs(S))  # (n, 21)
    P = np.repeat(S[:, None, :], 42, axis=1)  # (n, 42, 21): +h e_i then -h e_i
    idx = np.arange(21)
    P[:, idx, idx] += h
    P[:, 21 + idx, idx] -= h
    P = P.reshape(-1, 21)
    m = margins(model, P[:, :7], P[:, 7:14], P[:, 14:], mu).reshape(n, 42, 2)
    return np.transpose((m[:, :21] - m[:, 21:]) / (2 * h[:, :, None]), (0, 2, 1))


class LeadInConstraints:
    """g(c) and dg/dc of the module doc for one double support (shapes: c (5 K,), g (2 N + 4 (N - 2),)).

    base (N, 7): the guesses without correction; B (N, K): the basis at the knots t (N,); X0, Xg:
    the fixed end poses; feet (4,); margin [N]: the cone margin asked of each foot, a number or
    per sample and foot (N, 2), each margin row scaled by its own; clearance [m] the unit of the
    heights' block.
    """

    def __init__(self, model: FloatingModel, t, base, B, X0, Xg, feet, *, mu: float, margin,
                 clearance: float):
        self.model, self.t, self.base, self.B = model, t, base, B
        self.X0, self.Xg, self.feet = X0, Xg, feet
        self.mu, self.clearance = float(mu), float(clearance)
        self.margin = np.broadcast_to(np.asarray(margin, dtype=float), (len(t), 2))  # (N, 2) [N]
        self.D1, self.D2 = spline_matrices(t)
        self.K = B.shape[1]

    def poses(self, c: NDArray[np.float64], *, tangents: bool = False):
        """X (N, 7), and with ``tangents`` dX_k/dG_k along the joint angles (N - 2, 7, 5)."""
        G = self.base[1:-1].copy()
        G[:, 2:] += self.B[1:-1] @ np.reshape(c, (5, self.K)).T
        E = np.zeros((len(G), 7, 5))
        E[:, 2:, :] = np.eye(5)
        try:
            Xi, T = project_to_chain_batch(self.model, G, self.feet, E if tangents else None)
        except np.linalg.LinAlgError as e:
            raise DoubleSupportError(f"projecting the lead-in's poses onto the closed chain: expected a full-rank "
                                     f"feet Jacobian, found a singular one ({e})") from e
        return np.concatenate([self.X0[None], Xi, self.Xg[None]]), T

    def values(self, c: NDArray[np.float64]) -> NDArray[np.float64]:
        """g(c), shape (2 N + 4 (N - 2),): the margins' block (N, 2) in units of the margin asked, then
        the heights' block (N - 2, 4) in units of the clearance (module doc of feasible_reference)."""
        Xs, _ = self.poses(c)
        return self._values(Xs)

    def _margins(self, Xs, dXs, ddXs) -> NDArray[np.float64]:
        try:
            return margins(self.model, Xs, dXs, ddXs, self.mu)
        except np.linalg.LinAlgError as e:
            raise DoubleSupportError(f"the feet's force distribution: expected a regular factorization, found a "
                                     f"singular one ({e})") from e

    def _values(self, Xs):
        dXs, ddXs = self.D1 @ Xs, self.D2 @ Xs
        m = self._margins(Xs, dXs, ddXs) / self.margin - 1.0
        h = self.model.joint_positions(Xs[1:-1])[:, 1:-1, 1] - self.clearance
        return np.concatenate([m.ravel(), h.ravel() / self.clearance])

    def jacobian(self, c: NDArray[np.float64]) -> NDArray[np.float64]:
        """dg/dc, shape (2 N + 4 (N - 2), 5 K)."""
        Xs, T = self.poses(c, tangents=True)
        N, K = len(Xs), self.K
        # dX_k/dc (N, 7, 5 K): column i K + j is T_k[:, i] b_j(t_k); zero at the fixed end poses
        dX = np.zeros((N, 7, 5 * K))
        dX[1:-1] = (T[:, :, :, None] * self.B[1:-1, None, None, :]).reshape(N - 2, 7, 5 * K)
        d1 = np.einsum("kl,lac->kac", self.D1, dX)
        d2 = np.einsum("kl,lac->kac", self.D2, dX)
        try:
            Jm = margin_jacobians(self.model, Xs, self.D1 @ Xs, self.D2 @ Xs, self.mu)  # (N, 2, 21)
        except np.linalg.LinAlgError as e:
            raise DoubleSupportError(f"the margins' derivatives: expected a regular force distribution near "
                                     f"every pose, found a singular one ({e})") from e
        gm = (np.einsum("kra,kac->krc", Jm[:, :, :7], dX) + np.einsum("kra,kac->krc", Jm[:, :, 7:14], d1)
              + np.einsum("kra,kac->krc", Jm[:, :, 14:], d2))
        Jy = self.model.joint_jacobians(Xs[1:-1])[:, 1:-1, 1, :]  # (N - 2, 4, 7)
        gh = np.einsum("kpa,kac->kpc", Jy, dX[1:-1])
        gm = gm / self.margin[:, :, None]
        return np.concatenate([gm.reshape(-1, 5 * K), gh.reshape(-1, 5 * K) / self.clearance])
