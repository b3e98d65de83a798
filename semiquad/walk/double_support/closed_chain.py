"""The closed chain of double support: both feet on the ground (7-DOF model, eq. 23, errata).

Feet positions and Jacobians, the projection of a pose onto the chain with both feet held, a pose from
its joint points, the centre of mass, and the static normal forces that hold a pose at rest.
Units: lengths [m], angles [rad], forces [N].
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import WalkError
from semiquad.model.floating import FloatingModel, floating_from_pinned, pinned_from_floating
from semiquad.model.robot import Robot

#: A reconfiguration cannot be planned (feet mismatch, path through the ground) or simulated. (the
#: WalkError stage's class itself)
DoubleSupportError = WalkError


def wrap_angles(a):
    return np.angle(np.exp(1j * np.asarray(a, dtype=float)))


def feet_positions(model: FloatingModel, X: npt.ArrayLike) -> NDArray[np.float64]:
    """[P_0, P_5] flattened, shape (4,) [m]."""
    P = model.joint_positions(X)
    return np.concatenate([P[..., 0, :], P[..., 5, :]], axis=-1)


def feet_jacobian(model: FloatingModel, X: NDArray[np.float64]) -> NDArray[np.float64]:
    """J = [J_hind; J_front], shape (4, 7)."""
    J = model.joint_jacobians(X)
    return np.concatenate([J[0], J[5]], axis=0)


def project_to_chain(
    model: FloatingModel,
    X: npt.ArrayLike,
    feet: npt.ArrayLike,
    *,
    tol: float = 1e-11,
    iters: int = 50,
) -> NDArray[np.float64]:
    """The pose nearest X (minimum-norm Gauss-Newton steps J^+ r = J^T (J J^T)^-1 r) with the feet
    at ``feet`` (4,) [m]."""
    X = np.array(X, dtype=float)
    feet = np.asarray(feet, dtype=float)
    zero = np.zeros(model.ndof)
    for _ in range(iters):
        r = feet_positions(model, X) - feet
        if np.max(np.abs(r)) < tol:
            return X
        J = model.step_terms(X, zero).J  # the compiled feet Jacobian (4, 7)
        X = X - J.T @ np.linalg.solve(J @ J.T, r)  # J^+ r: J has full row rank
    raise DoubleSupportError(
        f"projection onto the closed chain did not converge: foot error {np.max(np.abs(r)):.3g} m, expected < {tol:g} m"
    )


def project_to_chain_batch(
    model: FloatingModel,
    G: npt.ArrayLike,
    feet: npt.ArrayLike,
    tangents: npt.ArrayLike | None = None,
    *,
    tol: float = 1e-11,
    iters: int = 50,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
    """:func:`project_to_chain` of every row of G (n, 7) at once (the same Gauss-Newton steps, each
    row stopped where its own foot error falls below ``tol``), and the derivatives of the projected
    poses along ``tangents`` (n, 7, m): forward mode through every step X+ = X - J^T y, S y = r,
    S = J J^T, r = f(X) - feet,

        dX+ = dX - dJ^T y - J^T S^-1 (J dX - (dJ J^T + J dJ^T) y),

    dJ = (J(X + e dX) - J(X - e dX)) / 2 e along each tangent (error O(e^2), e |dX| = 1e-5), then
    projected once more onto J dX = 0 at the converged pose (the step's derivative where r = 0).
    Returns (X (n, 7), the tangents (n, 7, m) or None).
    """
    X = np.array(G, dtype=float)
    feet = np.asarray(feet, dtype=float)
    T = None if tangents is None else np.array(tangents, dtype=float)
    left = np.arange(len(X))
    r = np.zeros((0, 4))
    for _ in range(iters):
        r = feet_positions(model, X[left]) - feet
        keep = np.max(np.abs(r), axis=1) >= tol
        left, r = left[keep], r[keep]
        if len(left) == 0:
            break
        Xa = X[left]
        J = model.feet_jacobian(Xa)  # (a, 4, 7)
        Jt = np.swapaxes(J, 1, 2)
        S = J @ Jt
        y = np.linalg.solve(S, r[..., None])  # (a, 4, 1)
        X[left] = Xa - (Jt @ y)[..., 0]
        if T is not None:
            V = T[left]  # (a, 7, m)
            e = 1e-5 / np.maximum(np.linalg.norm(V, axis=1), 1e-300)  # (a, m)
            step = np.swapaxes(V * e[:, None, :], 1, 2)  # (a, m, 7)
            Jp = model.feet_jacobian(Xa[:, None, :] + step)
            Jm = model.feet_jacobian(Xa[:, None, :] - step)
            dJ = (Jp - Jm) / (2 * e[:, :, None, None])  # (a, m, 4, 7)
            Jty = Jt @ y  # (a, 7, 1)
            dS_y = dJ @ Jty[:, None] + J[:, None] @ (np.swapaxes(dJ, 2, 3) @ y[:, None])  # (a, m, 4, 1)
            rhs = J @ V - np.swapaxes(dS_y[..., 0], 1, 2)  # (a, 4, m)
            dJt_y = np.swapaxes((np.swapaxes(dJ, 2, 3) @ y[:, None])[..., 0], 1, 2)  # (a, 7, m)
            T[left] = V - dJt_y - Jt @ np.linalg.solve(S, rhs)
    else:
        raise DoubleSupportError(
            f"projection onto the closed chain did not converge: foot error {np.max(np.abs(r)):.3g} m, "
            f"expected < {tol:g} m"
        )
    if T is not None:
        J = model.feet_jacobian(X)
        Jt = np.swapaxes(J, 1, 2)
        T = T - Jt @ np.linalg.solve(J @ Jt, J @ T)
    return X, T


def floating_from_points(robot: Robot, P: npt.ArrayLike) -> NDArray[np.float64]:
    """X (7,) of the pose with joint points P (6, 2) [m], hind foot P_0 first (inverse of
    ``FloatingModel.joint_positions``): the link angles a_k = atan2(P_k - P_{k-1}) give the pinned
    q (eq. 25: q_1 = a_1, q_{k+1} = a_k - a_{k+1}, wrapped to (-pi, pi]), then eq. (29) with the hind
    foot at P_0. ``robot`` is the pinned model of the same parameters.
    """
    P = np.asarray(P, dtype=float)
    if P.shape != (6, 2):
        raise DoubleSupportError(f"P: expected shape (6, 2), found {P.shape}")
    d = np.diff(P, axis=0)
    a = np.arctan2(d[:, 1], d[:, 0])
    q = np.concatenate([[a[0] % (2 * np.pi)], wrap_angles(a[:-1] - a[1:])])
    return floating_from_pinned(robot, q, foot=P[0])


def com_x(model: FloatingModel, robot: Robot, X: npt.ArrayLike) -> float:
    """World x of the total centre of mass [m] (the pinned chain's COM from the hind foot)."""
    X = np.asarray(X, dtype=float)
    q = pinned_from_floating(X)
    return float(model.joint_positions(X)[0, 0] + robot.com(q)[0])


def static_normal_forces(
    model: FloatingModel, robot: Robot, X: npt.ArrayLike
) -> tuple[float, float]:
    """At rest, the feet's normal forces (hind, front) [N]: the moment balance about each foot,
    F_hind = m g (x_f - x_c) / (x_f - x_h), F_front = m g (x_c - x_h) / (x_f - x_h)."""
    P = model.joint_positions(X)
    xh, xf = P[0, 0], P[5, 0]
    W = float(robot.params.m.sum() * robot.params.g)
    xc = com_x(model, robot, X)
    return W * (xf - xc) / (xf - xh), W * (xc - xh) / (xf - xh)
