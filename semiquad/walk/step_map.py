"""The walk's step-to-step return map and its multipliers (the hybrid cycle's Poincare map).

:func:`return_map` goes from a pre-impact touchdown state of gait step 0 (stance hind) to the
pre-impact state ``steps`` touchdowns later (steps = 2: one gait cycle);
:func:`return_map_multipliers` gives its numerical Jacobian's eigenvalues at the closed loop's fixed
point, in pinned coordinates z = (q, dq) from the hind foot, the map's x-translation factored out.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.blas import single_threaded_blas
from semiquad.model.floating import floating_from_pinned, pinned_from_floating
from semiquad.walk.cycle import WalkError
from semiquad.walk.plan import WalkPlan
from semiquad.walk.simulate import walk_from


def return_map(
    plan: WalkPlan, X: npt.ArrayLike, dX: npt.ArrayLike, *, steps: int = 2
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """From a pre-impact touchdown state of gait step 0 (stance hind) to the pre-impact state
    ``steps`` touchdowns later, both (ndof,) with the hind foot shifted to x = 0.

    Raises:
        WalkError: the walk does not complete the steps.
    """
    res, _ = walk_from(plan, X, dX, n_steps=steps + 1, start="touchdown", sample_dt=0.05, final_ds=False)
    if len(res.touchdowns) < steps + 1:
        raise WalkError(
            f"the return map needs {steps} more touchdowns, found {len(res.touchdowns) - 1}: {res.summary}"
        )
    nd = plan.model.ndof
    Xn = res.touchdowns[steps].copy()
    Xn[0] -= plan.model.joint_positions(Xn[:nd])[0, 0]
    return Xn[:nd], Xn[nd:]


class ReturnMap(NamedTuple):
    """Numerical Jacobian of the touchdown-to-touchdown map in pinned coordinates z = (q, dq) (2n,),
    at a fixed point z* found by iterating the map; multipliers sorted by modulus (largest first)."""

    z_star: NDArray[np.float64]
    fixed_point_residual: float
    jacobian: NDArray[np.float64]
    multipliers: NDArray[np.complex128]


@single_threaded_blas()
def return_map_multipliers(plan: WalkPlan, *, iterations: int = 2, eps: float = 1e-5) -> ReturnMap:
    """Eigenvalues of the Jacobian of the one-cycle return map (central differences, 2 x 2n runs).

    Start: the nominal touchdown, iterated ``iterations`` times towards the closed loop's fixed point.
    """
    n = plan.robot.n
    seg = plan.gait.segments[plan.steps[0][-1]]
    z = np.concatenate([seg.profile.q[-1], seg.profile.dq[-1]])

    def F(z: NDArray[np.float64]) -> NDArray[np.float64]:
        X, dX = floating_from_pinned(plan.robot, z[:n], z[n:])
        Xn, dXn = return_map(plan, X, dX)
        q, dq = pinned_from_floating(Xn, dXn)
        return np.concatenate([q, dq])

    for _ in range(iterations):
        z = F(z)
    Fz = F(z)
    res = float(np.max(np.abs(Fz - z)))
    Jm = np.empty((2 * n, 2 * n))
    for i in range(2 * n):
        e = np.zeros(2 * n)
        e[i] = eps
        Jm[:, i] = (F(z + e) - F(z - e)) / (2 * eps)
    mu = np.linalg.eigvals(Jm).astype(np.complex128)
    return ReturnMap(z, res, Jm, mu[np.argsort(-np.abs(mu))])
