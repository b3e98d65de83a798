"""The first part of a double support tracked as a single support: a time-varying LQR on the stance chain.

A touchdown of the shipped gait lands at rest with the centre of mass a few mm outside the feet
(behind the hind foot after a front step): the foot that just landed can only push, which tips the
robot further out, so the double-support plan (:func:`semiquad.walk.feasible_reference.
plan_feasible_reconfiguration`) loads it with almost nothing (its cone margin, 0.1 N) while internal
motion carries the centre of mass over the old stance foot. In that stretch the closed-chain
controller (:class:`semiquad.walk.double_support.DoubleSupportController`) has the landed foot at
its force floor, and the rotation about the old stance foot is left open-loop: unstable like an
inverted pendulum, it grows from small errors (a one-sample measurement delay in MuJoCo,
docs/mujoco.md).

:func:`design_lead_in_tracker` stabilises that stretch as what it is, a motion of the pinned stance
chain (eq. 4, the old stance foot pinned, the landed foot free):

    M(q) ddq + C(q, dq) dq + G(q) = B u,      x = [q; dq] (2n,), u (n-1,),

linearized along the plan's reference x_r(t) (:func:`semiquad.walk.stance.stance_coordinates` of
the plan's X_r, dX_r) every ``dt`` seconds (A by central differences, B = [0; M^-1 B] exactly),
dx = A(t) x + B(t) du. The
feed-forward u_r(t) is rows 2..n of the reference's inverse dynamics M ddq_r + C dq_r + G; row 1 (the
unactuated ankle) is what the landed foot's planned force gives, ``residual``. The gains come from
the discrete-time Riccati recursion of the zero-order-hold discretization over dt,
x_{k+1} = A_d x_k + B_d u_k with [A_d, B_d] the top rows of expm([[A_k, B_k], [0, 0]] dt) (a sampled
controller that holds its torque for dt, as the walk's at dt = its control period), stage cost
(x' Q x + u' R u) dt,

    K_k = (R dt + B_d' P_{k+1} B_d)^-1 B_d' P_{k+1} A_d,
    P_k = Q dt + A_d' P_{k+1} (A_d - B_d K_k),

from P_N at the end, the discrete algebraic Riccati solution there (the infinite-horizon LQR of the
last sample's linearization). The torque is u = u_r(t) - K(t) (x - x_r(t)), both linearly
interpolated in t.

Units: t [s], angles [rad], torques [N m].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.linalg import expm, solve_discrete_are

from semiquad.model.robot import Robot
from semiquad.walk.closed_chain import DoubleSupportError
from semiquad.walk.reconfiguration import ReconfigurationPlan
from semiquad.walk.stance import Stance, joint_torques, on_branch, stance_coordinates


@dataclass(frozen=True, eq=False)
class LeadInTracker:
    """A time-varying LQR along the first ``duration`` seconds of a double-support plan (module doc).

    Attributes:
        robot: the stance chain's pinned model (the front step's robot, or the hind step's for 'front').
        stance: the foot the chain stands on (the step's stance foot before the touchdown).
        t: sample times (k,) [s] from the touchdown; q, dq: the reference (k, n) [rad, rad/s];
        u: its feed-forward (k, n-1) [N m] in the chain's joint order; K: gains (k, n-1, 2n).
        residual: row 1 of the reference's inverse dynamics (k,) [N m]: the landed foot's planned share.
    """

    robot: Robot = field(repr=False)
    stance: Stance
    t: NDArray[np.float64] = field(repr=False)
    q: NDArray[np.float64] = field(repr=False)
    dq: NDArray[np.float64] = field(repr=False)
    u: NDArray[np.float64] = field(repr=False)
    K: NDArray[np.float64] = field(repr=False)
    residual: NDArray[np.float64] = field(repr=False)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def _at(self, t: float) -> tuple[int, float]:
        dt = float(self.t[1] - self.t[0])
        k = min(max(int(t / dt), 0), len(self.t) - 2)
        return k, min(max((t - float(self.t[k])) / dt, 0.0), 1.0)

    def chain_torque(self, t: float, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """u (n-1,) [N m] in the chain's joint order at time t [s] for the chain's state q, dq (n,)."""
        k, w = self._at(t)
        q = on_branch(q, float(self.q[0, 0]))
        x = np.concatenate([q - ((1 - w) * self.q[k] + w * self.q[k + 1]),
                            np.asarray(dq, dtype=float) - ((1 - w) * self.dq[k] + w * self.dq[k + 1])])
        Kt = (1 - w) * self.K[k] + w * self.K[k + 1]
        return (1 - w) * self.u[k] + w * self.u[k + 1] - Kt @ x

    def torque(self, t: float, X: npt.ArrayLike, dX: npt.ArrayLike) -> NDArray[np.float64]:
        """The motors' torques (n-1,) [N m] in joint order (qh1..qh4) at time t [s] for the 7-DOF state."""
        q, dq = stance_coordinates(X, dX, self.stance)
        return joint_torques(self.chain_torque(t, q, dq), self.stance)


def design_lead_in_tracker(
    robot: Robot,
    stance: Stance,
    plan: ReconfigurationPlan,
    duration: float,
    *,
    dt: float = 0.001,
    q_weight: float = 100.0,
    dq_weight: float = 10.0,
    r: float = 1.0,
) -> LeadInTracker:
    """The LQR of the plan's first ``duration`` [s] on the chain standing on ``stance`` (module doc).

    Q = diag(q_weight I_n, dq_weight I_n), R = r I_{n-1}; samples every ``dt`` [s].

    Raises:
        DoubleSupportError: a duration outside (0, plan.duration], dt not in (0, duration], or
            weights that are not positive.
    """
    if not (np.isfinite(duration) and 0 < duration <= plan.duration):
        raise DoubleSupportError(f"duration: expected 0 < duration <= {plan.duration:g} s, found {duration!r}")
    if not (0 < dt <= duration):
        raise DoubleSupportError(f"dt: expected 0 < dt <= {duration:g} s, found {dt!r}")
    if not (q_weight > 0 and dq_weight > 0 and r > 0):
        raise DoubleSupportError(f"weights: expected > 0, found {q_weight!r}, {dq_weight!r}, {r!r}")
    n = robot.n
    ts = np.linspace(0.0, duration, int(round(duration / dt)) + 1)
    h = float(ts[1] - ts[0])
    q, dq, ddq = (np.empty((len(ts), n)) for _ in range(3))
    for i, t in enumerate(ts):
        Xr, dXr, ddXr = plan.reference(float(t))
        q[i], dq[i] = stance_coordinates(Xr, dXr, stance)
        ddq[i] = stance_coordinates(Xr, ddXr, stance)[1]  # the velocity map is linear and constant
    q = on_branch(q, float(q[0, 0]))
    tau = robot.inverse_dynamics(q, dq, ddq)
    u = tau[:, 1:]
    A, B = _linearization(robot, q, dq, u)
    Q = np.diag(np.r_[np.full(n, q_weight), np.full(n, dq_weight)])
    R = r * np.eye(n - 1)
    K = np.empty((len(ts), n - 1, 2 * n))
    Ad, Bd = _zero_order_hold(A[-1], B[-1], h)
    P = solve_discrete_are(Ad, Bd, Q * h, R * h)
    K[-1] = np.linalg.solve(R * h + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    for k in range(len(ts) - 2, -1, -1):
        Ad, Bd = _zero_order_hold(A[k], B[k], h)
        K[k] = np.linalg.solve(R * h + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
        P = Q * h + Ad.T @ P @ (Ad - Bd @ K[k])
        P = 0.5 * (P + P.T)
    return LeadInTracker(robot, stance, ts, q, dq, u, K, tau[:, 0].copy())


def _zero_order_hold(
    A: NDArray[np.float64], B: NDArray[np.float64], h: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A_d, B_d of dx/dt = A x + B u with u held over h [s]."""
    m, k = A.shape[0], B.shape[1]
    E = np.zeros((m + k, m + k))
    E[:m, :m], E[:m, m:] = A, B
    F = expm(E * h)
    return F[:m, :m], F[:m, m:]


def _linearization(
    robot: Robot, q: NDArray[np.float64], dq: NDArray[np.float64], u: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A (k, 2n, 2n) of dx/dt = [dq; ddq(q, dq, u)] by central differences, and B (k, 2n, n-1) exactly:
    ddq is affine in u, d ddq / du = M^-1 B."""
    n = robot.n
    k = len(q)
    A = np.zeros((k, 2 * n, 2 * n))
    B = np.zeros((k, 2 * n, n - 1))
    A[:, :n, n:] = np.eye(n)
    ex = 1e-6
    E = ex * np.eye(n)
    # all 4n perturbed states of all k samples in one batched evaluation (numpy's, vectorized)
    Qs = np.concatenate([q[:, None] + E, q[:, None] - E, np.repeat(q[:, None], 2 * n, axis=1)], axis=1)
    dQs = np.concatenate([np.repeat(dq[:, None], 2 * n, axis=1), dq[:, None] + E, dq[:, None] - E], axis=1)
    Us = np.repeat(u[:, None], 4 * n, axis=1)
    f = robot.forward_dynamics(Qs, dQs, Us)  # (k, 4n, n)
    A[:, n:, :n] = np.swapaxes(f[:, :n] - f[:, n:2 * n], 1, 2) / (2 * ex)
    A[:, n:, n:] = np.swapaxes(f[:, 2 * n:3 * n] - f[:, 3 * n:], 1, 2) / (2 * ex)
    B[:, n:, :] = np.linalg.solve(robot.mass_matrix(q), np.broadcast_to(robot.B, (k, n, n - 1)))
    return A, B
