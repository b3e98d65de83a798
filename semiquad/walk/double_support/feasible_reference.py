"""A double-support reference the feet can carry: the straight reconfiguration plus a planned lead-in.

Why (measured, ``tests/test_walk_ground.py``): the shipped gait touches down with the centre of mass
d = 9 mm behind the hind foot. With both feet at the same height the angular momentum about the
hind foot L_h obeys dL_h/dt = m g d + l F_front,y (l the feet's distance), and F_front,y >= 0, so
a reference that starts at rest and barely moves (the straight path of
:func:`~semiquad.walk.double_support.reconfiguration.plan_reconfiguration`, time law ~ tau^4) cannot be tracked:
the controller's cone-keeping QP gives up tracking and the robot turns back about the hind foot
until the hind knee is 0.12 m below the ground (own model; MuJoCo: it falls). The centre of mass can
only be brought over the feet by an internal motion that spins the links backwards while it moves
forwards.

Plan: X_r(t) = proj(X_path(s(t)) + ddX_1 phi(T - t) + [0, 0, sum_j c_j b_j(t)]), the corrections
b_j(t) = (t/T_1)^(2+j) (1 - t/T_1)^3 / 0.03456 on [0, T_1] (zero value and velocity at t = 0, C2 at T_1,
b_0''(0) > 0) in the five joint angles; c (5, K) solves (SLSQP, from the feasible acceleration at rest)

    max s - 1e-4 |c|^2 (s <= 0)  s.t.  (mu F_y - |F_x|) / margin - 1 >= s on both feet and
    (h - clearance) / clearance >= s for every joint point (feet excluded), at every sample

(the least violation first, then the least change; accepted at s >= -0.1, 90 % of what was asked;
with ``landing`` the foot that has just landed is asked for a margin ramping from ``margin`` at t = 0
to ``landing_margin`` at t = ``ramp`` and held after: each foot's row is scaled by its own margin),
the reactions F those of the reference's own inverse dynamics with the best internal force
(:func:`~semiquad.walk.double_support.force_distribution.distribute`; the vertical ones do not depend on it).
g and its exact Jacobian come from :mod:`semiquad.walk.double_support.lead_in` (all samples at once); SLSQP runs
on c / kappa with kappa = (2 1e-4)^-1/2 (the objective's Hessian is then the identity its
quasi-Newton matrix starts from: 6-25 steps instead of 50-60), and again on c itself if that answer
is not accepted. The acceptance is checked on the final c at every sample.
Units: t [s], lengths [m], angles [rad], forces [N].
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize

from semiquad.model.floating import FloatingModel
from semiquad.walk.double_support.closed_chain import DoubleSupportError, feet_positions
from semiquad.walk.double_support.force_distribution import feasible_acceleration
from semiquad.walk.double_support.lead_in import LeadInConstraints
from semiquad.walk.double_support.reconfiguration import ReconfigurationPlan, phi, straight_path, time_law

log = logging.getLogger(__name__)


class FeasibleReference(NamedTuple):
    """The planned reference, its correction coefficients c (5, K) (a warm start for the next
    plan), and the least force margin [N] and joint clearance [m] over its samples."""

    plan: ReconfigurationPlan
    coefficients: NDArray[np.float64]
    force_margin: float
    clearance: float


def lead_in_basis(t: NDArray[np.float64], lead: float, order: int) -> NDArray[np.float64]:
    """b_j(t), j < order, shape (len(t), order) (module doc)."""
    tt = np.clip(t, 0.0, lead) / lead
    base = tt**2 * (1 - tt) ** 3 / 0.03456  # peak 1 (at t = 0.4 T_1)
    return np.stack([base * tt**j for j in range(order)], axis=1)


_W = 1e-4  # the weight of |c|^2 in the objective
_KAPPA = (2 * _W) ** -0.5


def _least_violation(
    problem: LeadInConstraints, c0: NDArray[np.float64], s0: float, kappa: float, max_iterations: int
) -> NDArray[np.float64]:
    """c of max s - w |c|^2 subject to g(c) >= s, s <= 0 (the least violation first, then the least
    change), by SLSQP from (c0, s0) with the exact Jacobian of :mod:`semiquad.walk.double_support.lead_in`.

    SLSQP sees c / kappa: with kappa = (2 w)^-1/2 the objective's Hessian is the identity its
    quasi-Newton matrix starts from (with kappa = 1 it starts 5000x too stiff and creeps: 60 steps).
    """
    n = c0.size

    def ineq(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return problem.values(kappa * x[:-1]) - x[-1]

    def ineq_jac(x: NDArray[np.float64]) -> NDArray[np.float64]:
        Jc = kappa * problem.jacobian(kappa * x[:-1])
        return np.concatenate([Jc, -np.ones((len(Jc), 1))], axis=1)

    w = _W * kappa**2
    res = minimize(
        lambda x: float(-x[-1] + w * x[:-1] @ x[:-1]), np.r_[c0 / kappa, s0],
        jac=lambda x: np.r_[2 * w * x[:-1], -1.0], method="SLSQP",
        bounds=[(None, None)] * n + [(None, 0.0)],
        constraints=[{"type": "ineq", "fun": ineq, "jac": ineq_jac}],
        options={"maxiter": max_iterations, "ftol": 1e-9},
    )
    log.debug("feasible reference: %s after %d iterations (kappa %g)", res.message, res.nit, kappa)
    return np.asarray(kappa * res.x[:-1], dtype=np.float64)


def plan_feasible_reconfiguration(
    model: FloatingModel,
    X_start: npt.ArrayLike,
    X_goal: npt.ArrayLike,
    *,
    duration: float = 4.5,
    mu: float = 0.6,
    margin: float = 0.1,
    clearance: float = 0.005,
    lead: float = 1.5,
    order: int = 4,
    samples: int = 91,
    warm_start: NDArray[np.float64] | None = None,
    max_iterations: int = 60,
    landing: int | None = None,
    landing_margin: float = 0.0,
    ramp: float = 0.3,
) -> FeasibleReference:
    """Plan the double support from X_start to (the closed-chain pose nearest) X_goal with a lead-in
    of ``lead`` [s] (module doc), checked at ``samples`` times.

    ``warm_start``: coefficients (5, order) of an earlier plan (the walk's double supports of one
    kind are alike); if they already meet the constraints, no optimization runs.

    ``landing`` (0 hind, 1 front, None): the foot asked for the cone margin
    max(margin, landing_margin min(1, t / ramp)) [N] instead of ``margin`` (module doc). Measured on
    the shipped gait's first double support (``docs/mujoco.md``): 1 N is met, 3 N is not (the centre
    of mass starts 8.6 mm behind the hind foot, so the front foot's load is about m g x_com / l
    with l = 0.51 m plus what borrowed angular momentum gives).

    Raises:
        DoubleSupportError: no coefficients meet the constraints (the message gives the least margin
            and clearance found), or a bad duration.
    """
    if not (np.isfinite(duration) and duration > 0 and 0 < lead <= duration):
        raise DoubleSupportError(f"duration, lead: expected 0 < lead <= duration, found {duration!r}, {lead!r}")
    if not (margin > 0 and clearance > 0 and landing_margin >= 0):
        raise DoubleSupportError(f"margin, clearance, landing_margin: expected > 0, > 0, >= 0, found {margin!r}, "
                                 f"{clearance!r}, {landing_margin!r}")
    X0 = np.asarray(X_start, dtype=float)
    feet = feet_positions(model, X0)
    Xg, Xg_p, path = straight_path(model, X0, X_goal)
    T = float(duration)
    a1 = feasible_acceleration(model, Xg_p, mu=mu)
    t = np.linspace(0.0, T, samples)
    base = path(time_law(t / T)) + a1[None, :] * phi(T - t, 0.3)[:, None]
    B = lead_in_basis(t, lead, order)

    margins = np.full((samples, 2), float(margin))
    if landing not in (None, 0, 1) or not (ramp > 0):
        raise DoubleSupportError(f"landing, ramp: expected None, 0 or 1 and ramp > 0, found {landing!r}, {ramp!r}")
    if landing is not None:
        margins[:, landing] = np.maximum(margin, landing_margin * np.clip(t / ramp, 0.0, 1.0))
    problem = LeadInConstraints(model, t, base, B, X0, Xg_p, feet, mu=mu, margin=margins, clearance=clearance)
    if warm_start is None:  # b_0 starts with the feasible acceleration at rest nearest zero
        c0 = np.zeros((5, order))
        c0[:, 0] = feasible_acceleration(model, X0, mu=mu, margin=margin)[2:] * (0.03456 * lead**2 / 2)
        c0 = c0.ravel()
    else:
        c0 = np.ravel(warm_start).astype(float)
    g0 = problem.values(c0)
    c, least = c0, float(g0.min())
    if least < 0:
        # the scaled problem first (fast); if its answer is not accepted (or it strays where a pose
        # cannot be projected), SLSQP on c itself (slow, small steps); the least violation is kept
        for kappa in (_KAPPA, 1.0):
            try:
                ck = _least_violation(problem, c0, float(g0.min()), kappa, max_iterations)
                gk = float(problem.values(ck).min())
            except DoubleSupportError as e:
                log.debug("feasible reference: SLSQP (kappa %g) stopped: %s", kappa, e)
                continue
            if gk > least:
                c, least = ck, gk
            if least >= -0.1:
                break
    g = problem.values(c)
    nf = 2 * samples
    fm, cl = float((margins.ravel() * (g[:nf] + 1)).min()), float(clearance * (g[nf:].min() + 1))
    i = int(np.argmin(g))
    if i < nf:
        where = f"foot {i % 2} at t = {t[i // 2]:.2f} s"
    else:
        where = f"P{(i - nf) % 4 + 1} at t = {t[(i - nf) // 4 + 1]:.2f} s"
    log.debug("feasible reference: least constraint %.3g (%s)", g.min(), where)
    if g.min() < -0.1:  # accepted at 90 % of the margin and clearance asked for
        raise DoubleSupportError(
            f"no double-support reference meets the feet's cones and the ground: least force margin "
            f"{fm:.3g} N (expected >= {margins.min():g}, the landing foot {landing_margin:g} from t = "
            f"{ramp:g} s on when asked), least clearance {1e3 * cl:.3g} mm (expected >= "
            f"{1e3 * clearance:g})"
        )
    Xs, _ = problem.poses(c)
    sp = CubicSpline(t, Xs, axis=0, bc_type="clamped")
    plan = ReconfigurationPlan(X0, Xg_p, feet, T, float(np.max(np.abs(Xg_p - Xg))), cl, sp)
    return FeasibleReference(plan, c.reshape(5, order), fm, cl)
