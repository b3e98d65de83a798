"""The double support phase (which the thesis leaves out, section 2.3.2): a closed-chain controller.

With both feet held, the 7-DOF model (eq. 23, errata) reads

    M ddX + h = S^T u + J^T F,      J ddX + dJ dX = 0,                                      (DS1)

h = C dX + G (7,), S = [0_{4x3}, I_4], J = [J_hind; J_front] (4, 7) the foot Jacobians and F = [F_hind;
F_front] (4,) the ground reactions [N]. The chain has 7 - 4 = 3 degrees of freedom and 4 actuators:
one actuator too many, which buys one internal force (a horizontal squeeze between the feet).

Plan (:func:`plan_reconfiguration`): the joint angles X[2:] go linearly (wrapped to the nearest turn)
from the start pose to the goal, each sample projected back onto the closed chain (Gauss-Newton,
minimum-norm correction, feet at the start pose's feet); the samples are splined in the path
parameter s, and s(t) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7, tau = t / T, starts and stops
at rest.

Control (:class:`DoubleSupportController`), a task-space computed torque on (DS1). The commanded
acceleration ddX_c = ddX_r + K_d (dX_r - dX) + K_p (X_r - X) is projected onto the constraint
(ddX = ddX_p + Z a, J Z = 0, J ddX_p = -dJ dX; a (3,) nearest ddX_c in the M metric). The unactuated
rows of (DS1) fix F up to the internal force: J_b^T F = (M ddX + h)_{0:3}, F = F_0 + n z; the
actuated rows then give u = (M ddX + h)_{3:7} - J_a^T F. The internal force z maximizes the smallest
friction-cone margin mu F_y - |F_x| of the two feet (a 1-D max-min of linear functions, solved
exactly). If no z puts both feet in the cone (with margin ``margin`` [N]), a small QP on (a, z) (4 cone rows,
solved exactly by enumerating active sets) gives up the least tracking, in the M metric, to keep
them there.

What the shipped gait asks for (measured, ``tests/test_double_support.py``): its touchdown pose has
the centre of mass 9 mm behind the hind foot, and the next step's start (the mirror image) 9 mm ahead
of the front foot, so neither can be held at rest with unilateral forces (the front foot would have
to pull about 1.1 N). The controller therefore runs with the front foot barely loaded (at the margin)
for the first ~1 s while it lags the reference, catches up, and ends at lift-off: the hind foot
unloads (:func:`simulate_double_support`) a little before the goal, and the next single support
starts from that moving state.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.model.floating import FloatingModel
from semiquad.walk.contact_solve import contact_solve
from semiquad.walk.double_support.closed_chain import DoubleSupportError, feet_positions
from semiquad.walk.double_support.command import CompiledCommand
from semiquad.walk.double_support.force_distribution import DoubleSupportCommand, distribute
from semiquad.walk.double_support.kernel import kernel
from semiquad.walk.double_support.reconfiguration import ReconfigurationPlan
from semiquad.walk.impact import cone_margin

TWO_PI = 2 * math.pi
GROUND_TOLERANCE = 1e-3  # [m]: how far a joint point (feet excluded) may go below the ground


@dataclass(frozen=True, eq=False)
class DoubleSupportController:
    """Computed torque on the closed chain with cone-keeping force distribution (module doc).

    Attributes:
        model, plan: the 7-DOF model and the reference. kp [1/s^2], kd [1/s]: task gains.
        mu: friction coefficient. margin: required cone margin [N] before the QP relaxes tracking.
        compiled: the distribution's linear algebra in the compiled kernel where available.
        tau_max: the motors' limits (4,) [N m] in joint order (the robot file's), or None: the
            force distribution keeps the torque within them (``distribute(tau_max=)``), giving up
            tracking first; where no command meets cones and limits together the torque is
            saturated, as a motor would (the predicted reactions are then the unsaturated ones).
    """

    model: FloatingModel
    plan: ReconfigurationPlan
    kp: float = 400.0
    kd: float = 40.0
    mu: float = 0.6
    margin: float = 0.3
    compiled: bool = True
    tau_max: NDArray[np.float64] | None = None

    def command(self, t: float, X: npt.ArrayLike, dX: npt.ArrayLike) -> DoubleSupportCommand:
        """Torques and predicted reactions at (t, X, dX) (eq. DS1).

        With ``compiled`` and a kernel, one C call (:class:`~semiquad.walk.double_support.command.CompiledCommand`:
        ``command_at(plan.reference(t), X, dX)`` to round-off); else that numpy composition.
        """
        fast = self._compiled_command
        if fast is not None:
            cmd = fast(t, X, dX)
            if cmd is not None:
                return cmd
        return self.command_at(self.plan.reference(t), X, dX)[0]

    @functools.cached_property
    def _compiled_command(self) -> CompiledCommand | None:
        """The C command of this controller (made on first use), or None (not compiled, no kernel)."""
        kern = kernel(self.model) if self.compiled else None
        if kern is None:
            return None
        tau = None if self.tau_max is None else np.array(self.tau_max, dtype=float)
        return CompiledCommand(kern, self.plan, kp=float(self.kp), kd=float(self.kd), mu=float(self.mu),
                               margin=float(self.margin), tau_max=tau)

    def command_at(
        self,
        reference: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
        X: npt.ArrayLike,
        dX: npt.ArrayLike,
    ) -> tuple[DoubleSupportCommand, NDArray[np.float64]]:
        """The command at a reference (X_r, dX_r, ddX_r) already evaluated, and the tracking error
        X_r - X (7,) (angles wrapped)."""
        X = np.asarray(X, dtype=float)
        dX = np.asarray(dX, dtype=float)
        Xr, dXr, ddXr = reference
        e = Xr - X
        e[2:] = [math.remainder(v, TWO_PI) for v in e[2:].tolist()]  # wrapped to [-pi, pi], exactly
        ddXc = ddXr + self.kd * (dXr - dX) + self.kp * e
        cmd = distribute(self.model, X, dX, ddXc, mu=self.mu, margin=self.margin, compiled=self.compiled,
                         tau_max=self.tau_max)[0]
        tau = self.tau_max
        if tau is not None and not all(abs(a) <= t for a, t in zip(cmd.u.tolist(), tau.tolist())):
            cmd = cmd._replace(u=np.clip(cmd.u, -tau, tau))  # where no command meets cones and limits together
        return cmd, e


class DoubleSupportRun(NamedTuple):
    """A simulated double support: samples at the control rate (k rows).

    t (k,) [s], X, dX (k, 7), u (k, 4) [N m], F_hind, F_front (k, 2) [N] (from the plant's contact
    solve), margin_hind, margin_front (k,) [N], relaxed (k,) bool, foot_drift (k,) [m] (largest foot
    displacement from the held position), tracking_error (k,) (inf-norm of X_r - X), status.
    """

    t: NDArray[np.float64]
    X: NDArray[np.float64]
    dX: NDArray[np.float64]
    u: NDArray[np.float64]
    F_hind: NDArray[np.float64]
    F_front: NDArray[np.float64]
    margin_hind: NDArray[np.float64]
    margin_front: NDArray[np.float64]
    relaxed: NDArray[np.bool_]
    foot_drift: NDArray[np.float64]
    tracking_error: NDArray[np.float64]
    end: str
    status: str


def simulate_double_support(
    controller: DoubleSupportController,
    X0: npt.ArrayLike,
    dX0: npt.ArrayLike,
    *,
    settle: float = 0.3,
    dt: float = 2e-3,
    lifting: Literal["hind", "front"] | None = "hind",
    compiled: bool = True,
    ground_tolerance: float = GROUND_TOLERANCE,
) -> DoubleSupportRun:
    """Run the plant ``FloatingModel.solve(..., contact='double')`` under the controller.

    The torque is held over each control period dt [s] (zero-order hold) and the plant integrated
    by classical RK4 within it; the run lasts the plan's duration plus ``settle`` [s]. A step where
    the plant's reaction leaves the cone (margin < 0) is recorded, not stopped. With ``compiled``
    (default) each RK4 step runs in the compiled kernel of :mod:`semiquad.walk.double_support.kernel` where one
    is available (the same arithmetic), else in numpy.

    Lift-off: the shipped gait's end poses hold the centre of mass a few mm outside the feet, so the
    goal cannot be held at rest with unilateral forces; the lifting foot unloads on the way there.
    With ``lifting`` set, the run ends (end = 'liftoff') at the first sample in the second half of
    the plan where that foot's cone row is the binding one in the QP (its normal force at the
    required margin): the next single support starts from that state.

    Ground: the run stops (status 'a joint hit the ground: ...') at the first sample where a joint
    point other than the feet is more than ``ground_tolerance`` [m] below the ground (the plant holds
    the feet only; like the single supports' event).
    """
    m = controller.model
    T = controller.plan.duration + settle
    k = round(T / dt)
    X = np.asarray(X0, dtype=float)
    dX = np.asarray(dX0, dtype=float)
    rec: dict[str, list] = {n: [] for n in ("t", "X", "dX", "u", "Fh", "Ff", "rel", "err")}
    status = "ok"
    end = "time"
    foot = {"hind": 0, "front": 1}.get(lifting) if lifting is not None else None
    if lifting is not None and foot is None:
        raise DoubleSupportError(f"lifting: expected 'hind', 'front' or None, found {lifting!r}")

    solve = contact_solve(m).solve
    kern = kernel(m) if compiled else None

    def f(x, u):
        """d/dt [X, dX] of the plant (14,) and its contact solution [ddX, F_hind, F_front] (11,)."""
        r = solve(x[:7], x[7:], u, "double")
        out = np.empty(14)
        out[:7] = x[7:]
        out[7:] = r[:7]
        return out, r

    def lowest_joint(X: NDArray[np.float64]) -> tuple[int, float]:
        """The lowest joint point other than the feet: (index, height [m])."""
        h = m.joint_positions(X)[1:-1, 1]
        j = int(np.argmin(h))
        return j + 1, float(h[j])

    x = np.concatenate([X, dX])
    unloaded = controller.margin + 1e-6  # the lifting foot at the required margin
    for i in range(k + 1):
        t = i * dt
        X, dX = x[:7], x[7:]
        cmd, e = controller.command_at(controller.plan.reference(t), X, dX)
        if kern is not None:  # the whole RK4 step in C; its first stage gives the sample's reactions
            stepped = kern.rk4(x, cmd.u, dt)
            if stepped is None:
                status = f"singular contact solve at t = {t:.3f} s"
                break
            x_next, sol = stepped
        else:
            k1, sol = f(x, cmd.u)  # the sample's reactions are the first RK4 stage's
        for n, v in (
            ("t", t),
            ("X", X),
            ("dX", dX),
            ("u", cmd.u),
            ("Fh", sol[7:9]),
            ("Ff", sol[9:11]),
            ("rel", cmd.relaxed),
            ("err", float(abs(e).max())),
        ):
            rec[n].append(v)
        low = lowest_joint(X)
        if low[1] < -ground_tolerance:
            status = f"a joint hit the ground: P{low[0]} at {1e3 * low[1]:.1f} mm at t = {t:.3f} s"
            break
        if i == k:
            break
        if foot is not None and cmd.relaxed and t >= controller.plan.duration / 2:
            mg = (cmd.margin_hind, cmd.margin_front)[foot]
            if mg <= unloaded:
                end = "liftoff"
                break
        if kern is not None:
            x = x_next
        else:
            k2 = f(x + (dt / 2) * k1, cmd.u)[0]
            k3 = f(x + (dt / 2) * k2, cmd.u)[0]
            k4 = f(x + dt * k3, cmd.u)[0]
            x = x + (dt / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)):
            status = f"diverged at t = {t:.3f} s"
            break
    Xs = np.array(rec["X"])
    Fh, Ff = np.array(rec["Fh"]), np.array(rec["Ff"])
    drift = np.max(np.abs(feet_positions(m, Xs) - controller.plan.feet), axis=-1)
    return DoubleSupportRun(
        np.array(rec["t"]),
        Xs,
        np.array(rec["dX"]),
        np.array(rec["u"]),
        Fh,
        Ff,
        cone_margin(Fh, controller.mu),
        cone_margin(Ff, controller.mu),
        np.array(rec["rel"]),
        drift,
        np.array(rec["err"]),
        end,
        status,
    )
