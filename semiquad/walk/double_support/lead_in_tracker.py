"""The first part of a double support tracked as a single support: a time-varying LQR on the stance chain.

A touchdown of the shipped gait lands at rest with the centre of mass a few mm outside the feet
(behind the hind foot after a front step): the foot that just landed can only push, which tips the
robot further out, so the double-support plan (:func:`semiquad.walk.double_support.feasible_reference.
plan_feasible_reconfiguration`) loads it with almost nothing (its cone margin, 0.1 N) while internal
motion carries the centre of mass over the old stance foot. In that stretch the closed-chain
controller (:class:`semiquad.walk.double_support.controller.DoubleSupportController`) has the landed foot at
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
from semiquad.walk.double_support.closed_chain import DoubleSupportError
from semiquad.walk.double_support.reconfiguration import ReconfigurationPlan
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
        """How long it tracks [s] (from :attr:`start` to :attr:`end`)."""
        return float(self.t[-1] - self.t[0])

    @property
    def start(self) -> float:
        """The plan time it starts at [s] (0: the touchdown)."""
        return float(self.t[0])

    @property
    def end(self) -> float:
        """The plan time it ends at [s]."""
        return float(self.t[-1])

    def _at(self, t: float) -> tuple[int, float]:
        dt = float(self.t[1] - self.t[0])
        k = min(max(int((t - float(self.t[0])) / dt), 0), len(self.t) - 2)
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
    start: float = 0.0,
) -> LeadInTracker:
    """The LQR of the plan's ``duration`` [s] from plan time ``start`` [s] (0: its first ``duration``)
    on the chain standing on ``stance`` (module doc).

    Q = diag(q_weight I_n, dq_weight I_n), R = r I_{n-1}; samples every ``dt`` [s].

    Raises:
        DoubleSupportError: start < 0, a duration with start + duration outside (0, plan.duration], dt
            not in (0, duration], or weights that are not positive.
    """
    if not (np.isfinite(duration) and np.isfinite(start) and start >= 0 and 0 < duration
            and start + duration <= plan.duration + 1e-12):
        raise DoubleSupportError(f"duration: expected 0 < duration, 0 <= start and start + duration <= "
                                 f"{plan.duration:g} s, found {duration!r} from {start!r}")
    if not (0 < dt <= duration):
        raise DoubleSupportError(f"dt: expected 0 < dt <= {duration:g} s, found {dt!r}")
    if not (q_weight > 0 and dq_weight > 0 and r > 0):
        raise DoubleSupportError(f"weights: expected > 0, found {q_weight!r}, {dq_weight!r}, {r!r}")
    n = robot.n
    ts = start + np.linspace(0.0, duration, int(round(duration / dt)) + 1)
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


AIRBORNE_SAMPLES = 5  # a landed foot is off the ground after this many samples in a row without a contact force


class LeadIn:
    """The lead-in of one double support: a :class:`LeadInTracker` over the plan's first ``least``
    seconds, extended ``chunk`` seconds at a time while the landed foot is off the ground, at most to
    ``most`` [s] after the touchdown; then the closed-chain controller takes over for good.

    Why extend: after a front-stance step's touchdown the landed hind foot carries next to nothing
    for about a second (the plan's share is 0.1 N), and it can bounce off the ground. The
    closed-chain controller has the foot on the ground: handed a foot in the air, it let the foot
    fly 5 mm within 0.1 s (MuJoCo, noise 1e-3 rad with the delay; docs/mujoco.md, "Sensor noise").
    The tracker's chain has that foot free, as it then is.

    The foot is off the ground when its measured normal force has been at most ``off`` [N] for the
    last ``airborne`` samples: a lightly loaded foot in MuJoCo reads 0 N on single samples between
    0.16 N ones, and one such sample must not extend the lead-in. At the end of each stretch the
    lead-in hands over unless the foot is off the ground; during an extension it hands over at the
    first sample with a contact force. A walk whose landed feet are down at ``least`` (the
    noise-free walk) never extends.

    Each extension is designed when it is needed (:func:`design_lead_in_tracker` from the plan
    time reached), about 10 ms of wall time per 0.1 s; a remainder to ``most`` shorter than
    ``chunk`` / 2 is not tracked (the hand-over comes then).

    Raises:
        DoubleSupportError: not 0 < least <= most, chunk <= 0, airborne < 1 (and as
            :func:`design_lead_in_tracker`).
    """

    def __init__(self, robot: Robot, stance: Stance, plan: ReconfigurationPlan, least: float, *,
                 most: float = 1.2, chunk: float = 0.1, off: float = 0.05, airborne: int = AIRBORNE_SAMPLES):
        if not (0 < least <= most and chunk > 0 and airborne >= 1):
            raise DoubleSupportError(f"lead-in: expected 0 < least <= most, chunk > 0 and airborne >= 1, found "
                                     f"{least!r}, {most!r}, {chunk!r}, {airborne!r}")
        self.robot, self.stance, self.plan = robot, stance, plan
        self.least, self.most, self.chunk, self.off = float(least), min(float(most), plan.duration), chunk, off
        self.airborne = int(airborne)
        self.tracker = design_lead_in_tracker(robot, stance, plan, min(self.least, plan.duration))
        self.extensions = 0
        self.unloaded = 0  # samples in a row without a contact force on the landed foot
        self.handed_over: float | None = None  # [s] after the touchdown, once handed over

    def torque(self, s: float, X: npt.ArrayLike, dX: npt.ArrayLike, landed_force: float) -> NDArray[np.float64] | None:
        """The motors' torques (n-1,) [N m] in joint order at s [s] after the touchdown for the 7-DOF
        state, or None once the closed-chain controller has taken over; ``landed_force``: the landed
        foot's measured normal force [N], once per control sample."""
        if self.handed_over is not None:
            return None
        loaded = landed_force > self.off
        self.unloaded = 0 if loaded else self.unloaded + 1
        tr = self.tracker
        if s >= tr.end:
            rest = self.most - tr.end
            if self.unloaded < self.airborne or rest < 0.5 * self.chunk:
                self.handed_over = s
                return None
            self.tracker = tr = design_lead_in_tracker(self.robot, self.stance, self.plan, min(self.chunk, rest),
                                                       start=tr.end)
            self.extensions += 1
        elif self.extensions and loaded:
            self.handed_over = s
            return None
        return tr.torque(s, X, dX)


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
