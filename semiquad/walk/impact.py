"""Rigid, inelastic impact at touchdown on the 7-DOF model, and its friction-cone check.

Thesis section 2.1 assumes that an impact "instantly damps the motion" (the *stop* model); here the
standard rigid impact model (the impulsive form of eq. 23) is the default. With M = M(X) (7, 7), the
stacked Jacobians J (2k, 7) of the k feet that must stay put after the impact (k = 2: both feet), the
pre-impact velocity dX- and the ground impulses Lambda (2k,) on those feet [N s] (x forward, y up):

    M (dX+ - dX-) = J^T Lambda,    J dX+ = 0,                                   (impulsive eq. 23)

solved as the saddle-point system [[M, -J^T], [J, 0]] [dX+; Lambda] = [M dX-; 0]. Equivalently
dX+ = (I - M^-1 J^T (J M^-1 J^T)^-1 J) dX-, the M-orthogonal projection of dX- onto the velocities
that keep the feet still, so the kinetic energy can only drop: Delta K = 1/2 (dX- - dX+)^T M (dX- - dX+)
>= 0 (the energy lost is the kinetic energy of the velocity jump).

The *stop* model sets dX+ = 0. The feet's impulses alone cannot in general absorb M dX- (7 equations,
2k unknowns), so the model implies impulsive joint torques iota (4,) [N m s] from locked actuators:
-M dX- = J^T Lambda + S^T iota, S = [0_{4x3}, I_4]; the minimum-norm (Lambda, iota) is reported.

Friction cone (Coulomb, eq. 23's contact forces): an impulse is admissible when it is unilateral and
within the cone, Lambda_y >= 0 and |Lambda_x| <= mu Lambda_y. :func:`cone_margin` returns
mu Lambda_y - |Lambda_x| [N s]: >= 0 exactly inside the cone (it is negative for any pulling impulse),
and its size says by how much the check passes or fails.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import WalkError
from semiquad.model.floating import FloatingModel

Foot = Literal["hind", "front"]
ImpactModel = Literal["rigid", "stop"]
_POINT = {"hind": 0, "front": 5}
_ROWS = {"hind": slice(0, 2), "front": slice(2, 4)}  # the feet's rows in StepTerms.J


#: Inputs to an impact computation are malformed (feet, model, friction coefficient, shapes). (the
#: WalkError stage's class itself)
ImpactError = WalkError


class ImpactResult(NamedTuple):
    """Outcome of one impact.

    Attributes:
        dX_plus: post-impact velocity (7,) [m/s, rad/s].
        impulse_hind, impulse_front: ground impulse on each foot (2,) [N s]; zero for a foot that is
            not held (it is free to leave).
        joint_impulse: impulsive joint torques (4,) [N m s]; zero for the rigid model.
        energy_loss: K(dX-) - K(dX+) [J], >= 0.
        margin_hind, margin_front: cone margins mu Lambda_y - |Lambda_x| [N s] (nan for a free foot).
        in_cone: every held foot's impulse is inside the friction cone.
        foot_velocity_minus: pre-impact foot velocities (2, 2) [m/s], rows hind, front.
    """

    dX_plus: NDArray[np.float64]
    impulse_hind: NDArray[np.float64]
    impulse_front: NDArray[np.float64]
    joint_impulse: NDArray[np.float64]
    energy_loss: float
    margin_hind: float
    margin_front: float
    in_cone: bool
    foot_velocity_minus: NDArray[np.float64]


def cone_margin(F: npt.ArrayLike, mu: float) -> NDArray[np.float64]:
    """mu F_y - |F_x| for forces or impulses F (..., 2): >= 0 iff F_y >= 0 and |F_x| <= mu F_y."""
    F = np.asarray(F, dtype=float)
    if F.shape[-1:] != (2,):
        raise ImpactError(f"F: expected shape (..., 2), found {F.shape}")
    return mu * F[..., 1] - np.abs(F[..., 0])


def _check(X, dX, feet, model_kind, mu):
    X = np.asarray(X, dtype=float)
    dX = np.asarray(dX, dtype=float)
    if X.shape != (7,) or dX.shape != (7,):
        raise ImpactError(f"X, dX: expected shape (7,) each, found {X.shape} and {dX.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(dX))):
        raise ImpactError("X, dX: expected finite values, found nan or inf")
    feet = tuple(feet)
    bad = [f for f in feet if f not in _POINT]
    if bad or len(set(feet)) != len(feet) or not feet:
        raise ImpactError(f"feet: expected distinct names from {sorted(_POINT)}, found {feet!r}")
    if model_kind not in ("rigid", "stop"):
        raise ImpactError(f"model: expected 'rigid' or 'stop', found {model_kind!r}")
    if not (np.isfinite(mu) and mu > 0):
        raise ImpactError(f"mu: expected a friction coefficient > 0, found {mu!r}")
    return X, dX, feet


def foot_jacobian(
    model: FloatingModel, X: NDArray[np.float64], feet: Sequence[Foot]
) -> NDArray[np.float64]:
    """Stacked foot Jacobians d P_foot / d X, shape (2 len(feet), 7)."""
    J = model.joint_jacobians(X)
    return np.concatenate([J[_POINT[f]] for f in feet], axis=0)


def impact(
    model: FloatingModel,
    X: npt.ArrayLike,
    dX_minus: npt.ArrayLike,
    *,
    feet: Sequence[Foot] = ("hind", "front"),
    model_kind: ImpactModel = "rigid",
    mu: float = 0.6,
) -> ImpactResult:
    """Post-impact velocity and foot impulses at configuration X (impulsive eq. 23, see module doc).

    Args:
        model: the 7-DOF model.
        X: configuration at impact (7,) [m, rad]; dX_minus: velocity just before (7,).
        feet: the feet held after the impact (default both; ``("front",)`` lets the hind foot leave).
        model_kind: 'rigid' (M (dX+ - dX-) = J^T Lambda, J dX+ = 0) or 'stop' (dX+ = 0, thesis 2.1).
        mu: friction coefficient for the cone check.
    """
    X, dX, feet = _check(X, dX_minus, feet, model_kind, mu)
    st = model.step_terms(X, dX)  # M and the feet's Jacobians from one (compiled) call
    M = st.M
    Jall = st.J  # rows [P_0 x, P_0 y, P_5 x, P_5 y]
    J = np.concatenate([Jall[_ROWS[f]] for f in feet], axis=0)
    k = J.shape[0]
    if model_kind == "rigid":
        K = np.zeros((7 + k, 7 + k))
        K[:7, :7] = M
        K[:7, 7:] = -J.T
        K[7:, :7] = J
        sol = np.linalg.solve(K, np.concatenate([M @ dX, np.zeros(k)]))
        dXp, lam, iota = sol[:7], sol[7:], np.zeros(4)
    else:
        S = np.zeros((4, 7))
        S[:, 3:] = np.eye(4)
        A = np.concatenate([J.T, S.T], axis=1)  # (7, k + 4)
        z = np.linalg.lstsq(A, -M @ dX, rcond=None)[0]
        dXp, lam, iota = np.zeros(7), z[:k], z[k:]
    imp = {"hind": np.zeros(2), "front": np.zeros(2)}
    for i, f in enumerate(feet):
        imp[f] = lam[2 * i : 2 * i + 2]
    margins = {f: (float(cone_margin(imp[f], mu)) if f in feet else float("nan")) for f in _POINT}
    loss = 0.5 * float(dX @ M @ dX) - 0.5 * float(dXp @ M @ dXp)  # K- - K+ (same X, same V)
    v_minus = (Jall @ dX).reshape(2, 2)
    in_cone = all(margins[f] >= 0 for f in feet)
    return ImpactResult(
        dXp,
        imp["hind"],
        imp["front"],
        iota,
        loss,
        margins["hind"],
        margins["front"],
        in_cone,
        v_minus,
    )
