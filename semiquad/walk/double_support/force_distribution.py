"""Ground reactions and torques of the double support (DS1 of :mod:`semiquad.walk.double_support.controller`).

The commanded acceleration is projected onto the constraint (ddX = ddX_p + Z a, J Z = 0,
J ddX_p = -dJ dX; a (3,) nearest ddX_c in the M metric). The unactuated rows of (DS1) fix F up to
the internal force: J_b^T F = (M ddX + h)_{0:3}, F = F_0 + n z; the actuated rows then give
u = (M ddX + h)_{3:7} - J_a^T F. The internal force z maximizes the smallest friction-cone margin
mu F_y - |F_x| of the two feet (a 1-D max-min of linear functions, solved exactly). If no z puts
both feet in the cone (with margin ``margin`` [N]), a small QP on (a, z) (4 cone rows) gives up the
least tracking, in the M metric, to keep them there; it is solved by DAQP (a dual active-set
solver, exact at its optimum like the enumeration of active sets it replaces: the same answers to
~1e-9, ``tests/test_double_support.py``).

Linear algebra for one state (numpy; the same steps in C in :mod:`semiquad.walk.double_support.kernel`, used
when compiled, the torque-limited branch too): M, h, J and dJ dX from one compiled call
(:meth:`~semiquad.model.floating.FloatingModel.step_terms`); Z and the minimum-norm ddX_p from one
complete QR of J^T, n and the minimum-norm F_0 from one of J_b (LAPACK called directly: the
wrappers cost more than the factorizations). Z is orthonormal and n a unit vector, so (ddX, F, u)
do not depend on which bases the factorizations return.
Units: forces [N], torques [N m], accelerations [rad/s^2, m/s^2].
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import daqp
import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.linalg import lapack

from semiquad.model.floating import FloatingModel
from semiquad.walk.double_support.kernel import kernel


class DoubleSupportCommand(NamedTuple):
    """One control step: torques u (4,) [N m], the predicted reactions F_hind, F_front (2,) [N],
    their cone margins mu F_y - |F_x| [N], and whether the QP had to give up tracking."""

    u: NDArray[np.float64]
    F_hind: NDArray[np.float64]
    F_front: NDArray[np.float64]
    margin_hind: float
    margin_front: float
    relaxed: bool


def cone_qp(
    W: NDArray[np.float64], xc: NDArray[np.float64], C: NDArray[np.float64], d: NDArray[np.float64]
) -> NDArray[np.float64]:
    """min 1/2 (x - xc)^T W (x - xc) s.t. C x >= d (W positive definite), by DAQP.

    If the rows admit no x (DAQP reports the problem infeasible: C rank-deficient), the least-squares
    solution of C x = d (the least violation).
    """
    x, _, flag, _ = daqp.solve(W, -(W @ xc), C, np.full(len(d), np.inf), d)
    if flag < 1:
        return np.asarray(np.linalg.lstsq(C, d, rcond=None)[0], dtype=np.float64)
    return np.asarray(x, dtype=np.float64)


def maxmin_lines(c: NDArray[np.float64], d: NDArray[np.float64]) -> tuple[float, float]:
    """z maximizing min_i (c_i + d_i z), and that value (lines with d = 0 just bound it).

    The maximum of a concave piecewise-linear function sits at z = 0 or where two lines cross:
    every candidate is evaluated, in order, the first best kept (plain floats: a handful of lines).
    """
    c, d = c.tolist(), d.tolist()
    k = len(c)
    lines = list(zip(c, d))
    cands = [0.0]
    for i in range(k):
        for j in range(i + 1, k):
            den = d[i] - d[j]
            if abs(den) > 1e-12:
                cands.append((c[j] - c[i]) / den)
    best_z, best = 0.0, -math.inf
    for z in cands:
        v = math.inf
        for ci, di in lines:
            e = ci + di * z
            if e < v:
                v = e
        if v > best:
            best_z, best = z, v
    return best_z, best


def _within_limits(z: float, ua: NDArray[np.float64], uz: NDArray[np.float64], tau: NDArray[np.float64],
                   c: NDArray[np.float64], d: NDArray[np.float64]) -> tuple[float, float, bool]:
    """The internal force nearest the cone margins' maximizer z among those with |ua + uz z| <= tau
    (per motor), the least cone margin min(c + d z) there, and whether such a z exists."""
    lo, hi = -math.inf, math.inf
    for a, b, t in zip(ua.tolist(), uz.tolist(), tau.tolist()):
        if abs(b) < 1e-12:
            if abs(a) > t:
                return z, float(np.min(c + d * z)), False
            continue
        z1, z2 = (-t - a) / b, (t - a) / b
        lo, hi = max(lo, min(z1, z2)), min(hi, max(z1, z2))
    if lo > hi:
        return z, float(np.min(c + d * z)), False
    z = min(max(z, lo), hi)  # the margins are concave in z: their maximum over [lo, hi]
    return z, float(np.min(c + d * z)), True


def _qr(A: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A (m, k), m > k, full column rank: Q (m, m) orthogonal, and the LAPACK factor whose upper
    triangle (k rows) is R, A = Q[:, :k] R."""
    m, k = A.shape
    qr, tau, _, info = lapack.dgeqrf(A)
    full = np.zeros((m, m), order="F")
    full[:, :k] = qr
    Q, _, info2 = lapack.dorgqr(full, tau)
    if info or info2:
        raise np.linalg.LinAlgError(f"QR failed (LAPACK info {info}, {info2})")
    return Q, qr


def _solve_rt(qr: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """R^T x = b with R the upper triangle of a LAPACK QR factor (k rows)."""
    k = qr.shape[1]
    x, info = lapack.dtrtrs(qr[:k], b, lower=0, trans=1)
    if info:
        raise np.linalg.LinAlgError(f"singular triangular factor (LAPACK info {info})")
    return x


@functools.lru_cache(maxsize=16)
def _cone_rows(mu: float) -> NDArray[np.float64]:
    """The cone margins mu F_y -+ F_x of both feet as rows acting on F = [F_hind; F_front] (read-only)."""
    R = np.array([[-1, mu, 0, 0], [1, mu, 0, 0], [0, 0, -1, mu], [0, 0, 1, mu]], float)
    R.setflags(write=False)
    return R


def feasible_acceleration(
    model: FloatingModel, X: npt.ArrayLike, *, mu: float = 0.6, margin: float = 0.0
) -> NDArray[np.float64]:
    """At rest at X, the closed-chain acceleration nearest zero (M metric) with both feet's reactions
    in the friction cone (with ``margin`` [N]), shape (7,)."""
    return distribute(model, X, np.zeros(7), np.zeros(7), mu=mu, margin=margin)[1]


def distribute(
    model: FloatingModel,
    X: npt.ArrayLike,
    dX: npt.ArrayLike,
    ddXc: npt.ArrayLike,
    *,
    mu: float = 0.6,
    margin: float = 0.0,
    compiled: bool = True,
    tau_max: NDArray[np.float64] | None = None,
) -> tuple[DoubleSupportCommand, NDArray[np.float64]]:
    """Closed-chain inverse dynamics of (DS1) with the force distribution of the module doc.

    Returns the command (torques, reactions, margins) and the acceleration it produces (7,).
    With ``compiled`` (default) the linear algebra runs in the compiled kernel of
    :mod:`semiquad.walk.double_support.kernel` where one is available; else, or with ``compiled=False``, numpy.

    ``tau_max`` (4,) [N m]: the motors' limits. The torque is affine in (a, z),
    u = u_0 + U_a a + u_z z, so |u_i| <= tau_max_i are 8 more linear rows: the internal force is
    first sought among the z that keep them at the tracking acceleration (the cone margins'
    maximum clamped to that interval: they are concave in z), and the QP on (a, z) gets the 8 rows
    beside the 4 cone rows. An answer of the unlimited distribution within the limits is kept as
    it is (the limits are then inactive: the same optimum). Where no (a, z) meets cones and limits
    together, the QP's least violation is returned (the caller saturates).
    """
    X = np.asarray(X, dtype=float)
    dX = np.asarray(dX, dtype=float)
    ddXc = np.asarray(ddXc, dtype=float)
    k = kernel(model) if compiled else None
    if k is not None:
        status, out, qp = k.distribute(X, dX, ddXc, float(mu), float(margin))
        if status == 1:
            x = cone_qp(*qp)
            out = k.finish(x[:3], float(x[3]))
        if tau_max is not None and not all(abs(a) <= t for a, t in zip(out[:4].tolist(), tau_max.tolist())):
            status, out, qp = k.limited(np.asarray(tau_max, dtype=float), float(margin))  # the C of _within_limits
            if status == 2:
                x = cone_qp(*qp)
                out = k.finish(x[:3], float(x[3]))
        cmd = DoubleSupportCommand(out[:4], out[4:6], out[6:8], float(out[15]), float(out[16]), status != 0)
        return cmd, out[8:15]
    M, h, J, Jd = model.step_terms(X, dX)
    Q, qr = _qr(J.T)  # J^T = Q1 R
    Z = Q[:, 4:]  # (7, 3) orthonormal, J Z = 0
    ddXp = -Q[:, :4] @ _solve_rt(qr, Jd)  # minimum norm: J ddXp = R^T Q1^T ddXp = -Jd
    MZ = M @ Z
    H = Z.T @ MZ
    lu, piv, a_c, info = lapack.dgesv(H, MZ.T @ (ddXc - ddXp))
    if info:
        raise np.linalg.LinAlgError(f"singular closed-chain mass matrix (LAPACK info {info})")
    Qb, qrb = _qr(J[:, :3])  # J_b = Qb1 R_b
    nvec = Qb[:, 3]  # internal force direction, unit, J_b^T n = 0
    w_p = M @ ddXp + h  # w(a) = w_p + M Z a
    # minimum-norm F0 of J_b^T F0 = w_{0:3} (R_b^T Qb1^T F0 = w_{0:3}), affine in a: F0 = G a + f0
    rhs = np.empty((3, 4))
    rhs[:, :3] = MZ[:3]
    rhs[:, 3] = w_p[:3]
    Gf = Qb[:, :3] @ _solve_rt(qrb, rhs)
    G, f0 = Gf[:, :3], Gf[:, 3]
    RG = _cone_rows(mu) @ Gf  # cone margins of F0: RG[:, :3] a + RG[:, 3]
    Rn = _cone_rows(mu) @ nvec  # and their change per unit internal force
    z, best = maxmin_lines(RG[:, :3] @ a_c + RG[:, 3], Rn)
    Ja_t = J[:, 3:].T
    if tau_max is not None:  # u = u0 + Ua a + uz z (docstring)
        u0, Ua, uz = w_p[3:] - Ja_t @ f0, MZ[3:] - Ja_t @ G, -(Ja_t @ nvec)
        z, best, held = _within_limits(z, u0 + Ua @ a_c, uz, np.asarray(tau_max, float), RG[:, :3] @ a_c + RG[:, 3], Rn)
    relaxed = False
    a = a_c
    if best < margin or (tau_max is not None and not held):
        # QP in x = [a, z] with 4 cone rows C x >= d (and 8 torque rows with limits)
        relaxed = True
        C = np.empty((4, 4))
        C[:, :3] = RG[:, :3]
        C[:, 3] = Rn
        d = margin - RG[:, 3]
        if tau_max is not None:
            Uz = np.column_stack([Ua, uz])  # u - u0 = Uz x
            C = np.vstack([C, -Uz, Uz])
            d = np.concatenate([d, u0 - tau_max, -tau_max - u0])
        W = np.zeros((4, 4))
        W[:3, :3] = H
        W[3, 3] = 1e-6 * float(np.trace(H))
        x = cone_qp(W, np.concatenate([a_c, [z]]), C, d)
        a, z = x[:3], float(x[3])
    w = w_p + MZ @ a
    F = G @ a + f0 + nvec * z
    u = w[3:] - Ja_t @ F
    hx, hy, fx, fy = F.tolist()
    cmd = DoubleSupportCommand(u, F[:2], F[2:], mu * hy - abs(hx), mu * fy - abs(fx), relaxed)
    return cmd, ddXp + Z @ a
