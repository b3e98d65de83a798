"""One single-support segment of a walk on the 7-DOF model under its transverse controller.

The 7-DOF model with the stance foot held (``FloatingModel.solve(contact='hind' or 'front')``, eq.
23/24) under the segment's transverse controller (v = -K x_perp, u = N^-1 (v - R), eqs. 48, 61, 73,
projection schedule), fed with the pinned coordinates of eq. (29) from the stance foot
(:mod:`semiquad.walk.stance`). Each segment is the first half of its constraint set's rocking orbit,
from the rest point (phase tau = 0) to the turning point (tau = T/2): the switching surfaces are
moving Poincare sections (section 5), and a segment ends where the projected phase
(:meth:`semiquad.vhc.orbit.Orbit.project`) reaches T/2; one that starts past it ends at once.
'touchdown' segments end earlier if the swing foot's height crosses zero downwards; else at
tau = T/2, where the foot is set down (a grazing touchdown: the thesis gait lands at its turning
point to within 1 um; end 'turning', height recorded). With ``held`` the swing foot starts on the
ground and stays held (contact 'double', eq. 23) until its normal force would turn negative: lift-off.

Units: t [s], lengths [m], angles [rad], forces [N].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from semiquad.control.controller import TransverseController
from semiquad.control.gain_schedule import GainSchedule
from semiquad.model.floating import FloatingModel
from semiquad.walk.contact_solve import contact_solve
from semiquad.walk.impact import cone_margin
from semiquad.walk.landing import LandingAim
from semiquad.walk.stance import Stance, joint_torques, stance_coordinates, swing_point

MAX_SPEED = 1e3  # [rad/s, m/s]: a single support whose speeds reach this has diverged
ENDS_OK = frozenset({"switch", "touchdown", "turning"})


class SingleSupportRun(NamedTuple):
    """A finished segment: the end state X, dX (ndof,), samples t (k,), Xs, dXs (k, ndof), how it ended
    ('switch', 'touchdown', 'turning', or what failed), its least stance-force margin [N] and the
    largest |u| the controller applied at the samples [N m]; the samples' torques u (k, n-1) [N m] and
    the feet's reactions F_hind, F_front (k, 2) [N]."""

    X: NDArray[np.float64]
    dX: NDArray[np.float64]
    t: NDArray[np.float64]
    Xs: NDArray[np.float64]
    dXs: NDArray[np.float64]
    end: str
    stance_margin: float
    max_torque: float
    u: NDArray[np.float64]
    F_hind: NDArray[np.float64]
    F_front: NDArray[np.float64]


class _Event:
    """A terminal event of ``solve_ivp``: fires when ``f`` falls through zero; ``name`` says what."""

    terminal = True
    direction = -1

    def __init__(self, f: Callable[[float, NDArray[np.float64]], float], name: str):
        self.f, self.name = f, name

    def __call__(self, t: float, x: NDArray[np.float64]) -> float:
        return self.f(t, x)


def stance_map(stance: Stance, ndof: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(L, o) with q = L X + o, dq = L dX: :func:`~semiquad.walk.stance.stance_coordinates` is affine
    (eq. 29 and the renumbering), so its matrix is read off at X = 0 and the unit vectors."""
    z = np.zeros(ndof)
    o = stance_coordinates(z, z, stance)[0]
    L = np.stack([stance_coordinates(e, z, stance)[0] - o for e in np.eye(ndof)], axis=1)
    return L, o


class SingleSupport:
    """The closed loop of one segment: the controller in stance coordinates, and its events.

    A :class:`TransverseController` runs through a :class:`~semiquad.control.gain_schedule.
    GainSchedule` (the same torque and projection for one state, ~50x cheaper; pass the plan's,
    :meth:`WalkPlan.schedule <semiquad.walk.plan.WalkPlan.schedule>`, else one is built); any other
    controller object through its own ``torque`` and its orbit's ``project``.
    """

    def __init__(
        self, model: FloatingModel, controller: TransverseController, stance: Stance, mu: float,
        schedule: GainSchedule | None = None, tau_max: NDArray[np.float64] | None = None,
        aim: LandingAim | None = None,
    ):
        self.m, self.ctrl, self.stance, self.mu = model, controller, stance, mu
        self._aim = aim  # the step's landing aim (semiquad.walk.landing) for its last segment, or None
        # the motors' limits (n-1,) [N m] in joint order as plain floats (checked at every evaluation), or None
        self._tau = None if tau_max is None else [float(t) for t in np.asarray(tau_max).tolist()]
        self.nd = model.ndof
        self.sw = swing_point(stance, model.n)
        self.lo, self.hi = controller.orbit.theta_range
        fast = schedule
        if fast is None and isinstance(controller, TransverseController):
            fast = GainSchedule(controller)
        self._torque = fast.torque if fast is not None else controller.torque
        self._project = fast.project if fast is not None else controller.orbit.project
        self._L, self._o = stance_map(stance, self.nd)
        self._solve = contact_solve(model)
        self._points_last: tuple[bytes, NDArray[np.float64]] = (b"", np.zeros((model.n + 1, 2)))
        self._theta0 = float(controller.orbit.theta0)
        self._half = 0.5 * float(controller.orbit.period)
        self._orbit = controller.orbit

    def _points(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint points (n+1, 2) at the state x, kept for the next event at the same state."""
        key = x[: self.nd].tobytes()
        last = self._points_last
        if key != last[0]:
            last = self._points_last = (key, self.m.joint_positions(x[: self.nd]))
        return last[1]

    def coords(
        self, X: NDArray[np.float64], dX: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The stance chain's (q, dq), q_1 on the orbit's branch."""
        q = self._L @ X + self._o
        d = q[0] - self._theta0
        q[0] = self._theta0 + (math.remainder(d, 2 * math.pi) if math.isfinite(d) else d)
        return q, self._L @ dX

    def torque(self, X: NDArray[np.float64], dX: NDArray[np.float64]) -> NDArray[np.float64]:
        """Joint torques (n-1,) [N m] of the transverse controller (eq. 73), saturated at ``tau_max``."""
        q, dq = self.coords(X, dX)
        if self._aim is not None:
            q, dq = self._aim.shift(q, dq)
        u = joint_torques(self._torque(0.0, q, dq), self.stance)
        if self._tau is None or all(abs(a) <= t for a, t in zip(u.tolist(), self._tau)):
            return u  # plain floats: this runs at every right-hand-side evaluation
        tau = np.asarray(self._tau)
        return np.clip(u, -tau, tau)

    def phase_left(self, t: float, x: NDArray[np.float64]) -> float:
        """T/2 minus the projected phase (signed, :meth:`~semiquad.vhc.orbit.Orbit.signed_phase`):
        zero on the segment's end surface [s]."""
        q, dq = self.coords(x[: self.nd], x[self.nd :])
        tau = float(self._project(q[0], dq[0])[0])
        return self._half - self._orbit.signed_phase_one(tau)

    def theta_margin(self, t: float, x: NDArray[np.float64]) -> float:
        th = self.coords(x[: self.nd], x[self.nd :])[0][0]
        return min(th - self.lo, self.hi - th)

    def swing_height(self, t: float, x: NDArray[np.float64]) -> float:
        return float(self._points(x)[self.sw, 1])

    def lowest_joint(self, t: float, x: NDArray[np.float64]) -> float:
        return float(self._points(x)[1 : self.m.n, 1].min())

    def swing_normal_force(self, t: float, x: NDArray[np.float64]) -> float:
        X, dX = x[: self.nd], x[self.nd :]
        r = self._solve.solve(X, dX, self.torque(X, dX), "double")  # [ddX, F_hind, F_front]
        return float(r[10] if self.sw == self.m.n else r[8])

    def speed_margin(self, t: float, x: NDArray[np.float64]) -> float:
        return MAX_SPEED - float(abs(x[self.nd :]).max())

    def rhs(
        self, contact: Literal["double", "hind", "front"]
    ) -> Callable[[float, NDArray[np.float64]], NDArray[np.float64]]:
        """d/dt [X, dX] under the controller; frozen (zero) once non-finite or past MAX_SPEED, where
        the speed event has already ended the run."""

        nd, solve = self.nd, self._solve.solve

        def f(t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
            X, dX = x[:nd], x[nd:]
            if not (abs(dX).max() <= MAX_SPEED and math.isfinite(X.sum())):  # nan fails both tests
                return np.zeros(2 * self.nd)
            out = np.empty(2 * nd)
            out[:nd] = dX
            out[nd:] = solve(X, dX, self.torque(X, dX), contact)[:nd]
            return out

        return f

    def events(self, contact: str, until: str) -> list[_Event]:
        end = "switch" if until != "touchdown" else "turning"
        blown = _Event(self.speed_margin, f"the closed loop diverged (a speed reached {MAX_SPEED:g} rad/s or m/s)")
        ev = [
            _Event(self.phase_left, end),
            _Event(self.theta_margin, "theta left the orbit's range"),
            _Event(self.lowest_joint, "a joint hit the ground"),
        ]
        # the last event that fired names the end: the order is part of the diagnosis
        if contact == "double":
            ev += [_Event(self.swing_normal_force, "liftoff"), blown]
        else:
            ev += [blown] + ([_Event(self.swing_height, "touchdown")] if until == "touchdown" else [])
        return ev

    def run(
        self, X0: NDArray[np.float64], dX0: NDArray[np.float64], t0: float, *, until: str,
        nominal_duration: float, sample_dt: float, held: bool = False,
    ) -> SingleSupportRun:
        """Integrate the segment from (X0, dX0) at t0 until its end (module docstring), at most three
        times its nominal duration; samples every ``sample_dt`` [s]."""
        x0 = np.concatenate([X0, dX0])
        nd = self.nd
        if self.phase_left(0, x0) <= 0 or (until == "touchdown" and not held and self.swing_height(0, x0) < -1e-9):
            if until == "touchdown":
                end = "touchdown" if self.swing_height(0, x0) < -1e-9 else "turning"
            else:
                end = "switch"
            u0 = self.torque(x0[:nd], x0[nd:])
            F0 = self.m.solve(x0[None, :nd], x0[None, nd:], u0[None, :], contact=self.stance)
            return SingleSupportRun(
                np.array(X0), np.array(dX0), np.array([t0]), x0[None, :nd], x0[None, nd:], end, np.inf,
                float(np.max(np.abs(u0))), u0[None, :], np.asarray(F0.F_hind).reshape(1, 2),
                np.asarray(F0.F_front).reshape(1, 2),
            )
        pieces, t_off, end = [], 0.0, "timeout"
        contacts: list[Literal["double", "hind", "front"]] = ["double", self.stance] if held else [self.stance]
        for contact in contacts:
            events = self.events(contact, until)
            sol = solve_ivp(
                self.rhs(contact), (t_off, 3.0 * nominal_duration), x0, method="RK45", rtol=1e-7, atol=1e-9,
                events=events, dense_output=True, max_step=0.02,
            )
            end = "timeout"
            for ev, hits in zip(events, sol.t_events):
                if len(hits):
                    end = ev.name
            T = float(sol.t[-1])
            ts = np.append(np.arange(t_off, T, sample_dt), T)
            xs = sol.sol(ts).T
            u = np.array([self.torque(x[:nd], x[nd:]) for x in xs])
            F = self.m.solve(xs[:, :nd], xs[:, nd:], u, contact=contact)
            Fs = F.F_hind if self.stance == "hind" else F.F_front
            pieces.append((ts, xs, float(np.min(cone_margin(Fs, self.mu))), float(np.max(np.abs(u))), u,
                           np.asarray(F.F_hind).reshape(-1, 2), np.asarray(F.F_front).reshape(-1, 2)))
            x0, t_off = sol.y[:, -1], T
            if end != "liftoff":
                break
        ts = np.concatenate([p[0] for p in pieces])
        xs = np.concatenate([p[1] for p in pieces])
        margin = min(p[2] for p in pieces)
        umax = max(p[3] for p in pieces)
        if margin < 0 and end in ENDS_OK:
            end = f"the stance foot left the friction cone (margin {margin:.3g} N)"
        us = np.concatenate([p[4] for p in pieces])
        Fh, Ff = np.concatenate([p[5] for p in pieces]), np.concatenate([p[6] for p in pieces])
        return SingleSupportRun(x0[:nd], x0[nd:], t0 + ts, xs[:, :nd], xs[:, nd:], end, margin, umax, us, Fh, Ff)
