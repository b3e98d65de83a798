"""The hybrid transverse linearization of a whole gait cycle and its one controller (beyond the thesis).

Each gait segment k is the half of its constraint set's rocking orbit from the rest point (phase
tau = 0) to the turning point (tau = T_k / 2); its transverse linearization (eqs. 59-62,
:func:`semiquad.control.transverse.transverse_linearization`) on [0, T_k / 2] is one phase of the cycle. The
switching surfaces are the moving Poincare sections there: on both, the nearest orbit point in the
(theta, dtheta) plane (:meth:`semiquad.vhc.orbit.Orbit.project`) is a turning point, where the orbit's
tangent is vertical, so the surface is dtheta = 0. On it a state is charted by s = (theta, y, dy)
(dq = [0; dy], q = [theta; phi(theta) + y]) and x_perp = [I(theta, 0), y, dy] (eq. 58).

Jump maps of the transverse coordinates, x_perp^+ = c + F x_perp^- to first order:

* constraint switch a -> b in a step (the state does not jump, eqs. 39-40 change):
  I_b = -Y_b*(theta), y_b = y_a + phi_a(theta) - phi_b(theta), dy_b = dy_a (dtheta = 0), so with
  dI/dtheta = -dY*/dtheta (eq. 21),

      F = [[dY_b/dY_a, 0, 0], [(phi_a' - phi_b') / (-dY_a), 1, 0], [0, 0, 1]]   at theta_s,

  and c = [-Y_b*(theta_s), phi_a(theta_s) - phi_b(theta_s), 0] (the lines meet to within a few mrad, thesis
  errata); :func:`switch_jump`.
* step to step (touchdown at the last segment's turning point, the thesis's "motion stops" model,
  then the double support as an ideal reconfiguration): the velocities are lost and the next step
  starts at rest in the pose nearest to its own start with both feet where they landed
  (:func:`semiquad.walk.holdable_start` with ``hold=False``); F by central differences
  (:func:`numerical_jump`). It depends on the landing pose only through the step length, so it has
  rank one: the whole cycle couples through the step length alone.

:func:`design_hybrid_controller` solves the periodic Riccati problem with these jump conditions
(:func:`semiquad.control.hybrid_riccati.solve_hybrid_riccati`) for one controller of the whole cycle. The switch's
jump is large on the shipped gait (max |F| = 108: C1's bowl is shallow, so an error in I moves its
turning point, and each mrad of it is ~15 mrad of y for C2), and I can hardly be steered just
before the switch (b1 ~ dtheta* -> 0): undiscounted, the jump condition drives C1's gains on I
up to 5.5e3 (390 on C1's own rocking orbit) and a start 0.05 rad off in q2 diverges. The cost
after a switch is therefore discounted (``switch_discount``, default 0.01: C1's gains stay under
440, it survives 0.1 rad in q2 like the per-segment gains, and the landing is as accurate as
undiscounted, x_perp at touchdown 2.3e-4 / 3.7e-4; measured on the pinned and the 7-DOF models).
:func:`simulate_cycle` runs it on the pinned model (eq. 4) with the same jumps, to check the
linearization against the nonlinear hybrid system (``tests/test_hybrid_gait.py``).

Units: t [s], angles [rad], I [rad^2/s^2].
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from semiquad.control.closed_loop import closed_loop_rhs
from semiquad.control.controller import TransverseController
from semiquad.control.hybrid_riccati import (
    HybridCycle,
    HybridPhase,
    HybridRiccatiSolution,
    gain_from_function,
    hybrid_monodromy,
    solve_hybrid_riccati,
)
from semiquad.control.riccati import WALK_WEIGHTS, transverse_weights
from semiquad.control.transverse import coordinates
from semiquad.errors import SemiQuadError, WalkError
from semiquad.vhc.orbit import Orbit
from semiquad.walk.cycle import GaitCycle, holdable_start
from semiquad.walk.half_orbit_gain import HalfOrbitGain, return_gain
from semiquad.walk.stance import on_branch, pose_from_stance, stance_coordinates

log = logging.getLogger(__name__)

StateMap = Callable[[NDArray[np.float64], NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.float64]]]


#: The gait's hybrid cycle cannot be built or run (segment order, a failed phase). (the WalkError
#: stage's class itself)
HybridGaitError = WalkError


# --- the switching surfaces and the jump maps ------------------------------------------------------


def surface_state(orbit: Orbit, s: npt.ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The state (q, dq) (n,) at chart point s = (theta, y (n-1), dy (n-1)) of the surface dtheta = 0."""
    s = np.asarray(s, dtype=float)
    n = orbit.cs.n
    q = orbit.cs.q(s[0]).copy()
    q[1:] += s[1:n]
    dq = np.concatenate([[0.0], s[n:]])
    return q, dq


def switch_jump(orbit_a: Orbit, orbit_b: Orbit, theta_s: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(F, c) of the constraint switch a -> b on the surface dtheta = 0 at theta_s (module docstring).

    F (2n-1, 2n-1), c (2n-1,): x_perp_b = c + F x_perp_a to first order.
    """
    n = orbit_a.cs.n
    m = n - 1
    dYa = float(orbit_a.dY(theta_s))
    dYb = float(orbit_b.dY(theta_s))
    dphi = orbit_a.cs.dq_dtheta(theta_s)[1:] - orbit_b.cs.dq_dtheta(theta_s)[1:]
    F = np.eye(2 * n - 1)
    F[0, 0] = dYb / dYa
    F[1 : 1 + m, 0] = dphi / (-dYa)
    c = np.zeros(2 * n - 1)
    c[0] = -float(orbit_b.Y(theta_s))  # zero when b's rest point is a's turning point
    c[1 : 1 + m] = orbit_a.cs.q(theta_s)[1:] - orbit_b.cs.q(theta_s)[1:]
    return F, c


def numerical_jump(
    orbit_a: Orbit, orbit_b: Orbit, state_map: StateMap, theta_s: float, *, eps: float = 1e-6
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(F, c) of x_perp_b(state_map(state)) against x_perp_a on a's surface dtheta = 0 at theta_s.

    Central differences in the surface chart s = (theta, y, dy): F = D_b D_a^-1 with D = dx_perp/ds.
    """
    n = orbit_a.cs.n
    s0 = np.zeros(2 * n - 1)
    s0[0] = theta_s

    def xa(s):
        return coordinates(orbit_a, *surface_state(orbit_a, s))

    def xb(s):
        return coordinates(orbit_b, *state_map(*surface_state(orbit_a, s)))

    E = np.eye(2 * n - 1) * eps
    Da = np.stack([(xa(s0 + e) - xa(s0 - e)) / (2 * eps) for e in E], axis=1)
    Db = np.stack([(xb(s0 + e) - xb(s0 - e)) / (2 * eps) for e in E], axis=1)
    return Db @ np.linalg.inv(Da), xb(s0)


# --- the controller of the whole cycle -------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HybridGaitController:
    """One controller for the whole gait cycle.

    Attributes:
        orbits: per segment, its rocking orbit from the segment's rest point.
        controllers: per segment, v = -K_k(tau) x_perp with the hybrid gain (eqs. 48, 61).
        solution: the hybrid periodic Riccati solution (multipliers, residuals).
        jumps, offsets: per surface, F and c of x_perp^+ = c + F x_perp^-.
        kinds: per surface, 'switch' or 'step'. Q, R, W: the weights.
    """

    orbits: tuple[Orbit, ...] = field(repr=False)
    controllers: tuple[TransverseController, ...] = field(repr=False)
    solution: HybridRiccatiSolution = field(repr=False)
    jumps: tuple[NDArray[np.float64], ...] = field(repr=False)
    offsets: tuple[NDArray[np.float64], ...] = field(repr=False)
    kinds: tuple[str, ...]
    Q: NDArray[np.float64] = field(repr=False)
    R: NDArray[np.float64] = field(repr=False)
    W: NDArray[np.float64] = field(repr=False)

    @property
    def multipliers(self) -> NDArray[np.complex128]:
        return self.solution.multipliers

    def monodromy_with(self, controllers) -> NDArray[np.float64]:
        """The hybrid monodromy of the same cycle under other per-segment controllers (their gains)."""
        gains = [
            gain_from_function(ph, c.riccati.gain) for ph, c in zip(self.solution.cycle.phases, controllers)
        ]
        return hybrid_monodromy(self.solution.cycle, gains)


def step_reset_map(cycle: GaitCycle, k_from: int, k_to: int) -> StateMap:
    """The step-to-step jump of a gait cycle: motion stops at touchdown, then the next step starts at
    rest in the nearest pose to its own with both feet where they are (module docstring).

    Maps segment ``k_from``'s stance coordinates (q, dq) to segment ``k_to``'s (q, 0)."""
    step_to, step_from = cycle.step_of(k_to), cycle.step_of(k_from)
    st_from, st_to = cycle.stances[step_from], cycle.stances[step_to]
    th0 = cycle.orbits[k_to].theta0

    def reset(q, dq):
        X = pose_from_stance(cycle.robot, np.asarray(q, float), st_from, np.zeros(2))
        P = cycle.model.joint_positions(X)
        feet = np.array([P[0, 0], 0.0, P[-1, 0], 0.0])
        Xn = holdable_start(cycle, step_to, feet, hold=False)
        qn, _ = stance_coordinates(Xn, np.zeros(cycle.model.ndof), st_to)
        return on_branch(qn, th0), np.zeros(len(qn))

    return reset


def design_hybrid_controller(
    cycle: GaitCycle,
    *,
    w_I: float = WALK_WEIGHTS["w_I"],
    w_y: float = WALK_WEIGHTS["w_y"],
    w_dy: float = WALK_WEIGHTS["w_dy"],
    r: float = WALK_WEIGHTS["r"],
    jump_weight: float = 1.0,
    switch_discount: float = 0.01,
    steps: int = 800,
    return_gains: bool = True,
) -> HybridGaitController:
    """The hybrid transverse problem of a gait cycle (one phase per segment, switch and step jumps) and its
    periodic Riccati solution with jump conditions; W = ``jump_weight`` * Q at every surface, and
    the cost after a constraint switch discounted by ``switch_discount`` (module docstring).
    ``return_gains``: each segment's controller runs the way back from its turning point on the
    periodic gain of its whole rocking orbit (:class:`HalfOrbitGain`).

    Raises:
        HybridGaitError: a step jump cannot be computed (no reset pose for the landed feet).
        semiquad.control.riccati.RiccatiError: no stabilising solution.
    """
    segs = cycle.gait.segments
    N = len(segs)
    orbits = cycle.orbits
    n = orbits[0].cs.n
    Q, R = transverse_weights(n, w_I=w_I, w_y=w_y, w_dy=w_dy, r=r)
    W = jump_weight * Q
    step_of = {k: i for i, ks in enumerate(cycle.steps) for k in ks}
    phases, jumps, offsets, kinds = [], [], [], []
    for k, s in enumerate(segs):
        orb = orbits[k]
        lin = cycle.linearizations[k]
        phases.append(HybridPhase(s.label, lin, 0.5 * orb.period, Q, R))
        nk = (k + 1) % N
        theta_end = orb.theta_turn
        if step_of[nk] == step_of[k] and nk > k:
            F, c = switch_jump(orb, orbits[nk], theta_end)
            kinds.append("switch")
        else:
            try:
                F, c = numerical_jump(orb, orbits[nk], step_reset_map(cycle, k, nk), theta_end)
            except SemiQuadError as e:
                raise HybridGaitError(f"the step jump after segment {s.label!r} cannot be computed: {e}") from e
            kinds.append("step")
        jumps.append(F)
        offsets.append(c)
    discounts = tuple(switch_discount if k == "switch" else 1.0 for k in kinds)
    back = [return_gain(lin, Q, R, s.label) if return_gains else None for lin, s in zip(cycle.linearizations, segs)]
    hybrid = HybridCycle(tuple(phases), tuple(jumps), tuple(W for _ in range(N)), discounts)
    sol = solve_hybrid_riccati(hybrid, steps=steps)
    ctrls = tuple(
        TransverseController(orb, ph.system, HalfOrbitGain(g, orb, b), "projection")  # type: ignore[arg-type]
        for orb, ph, g, b in zip(orbits, phases, sol.gains, back)
    )
    return HybridGaitController(orbits, ctrls, sol, tuple(jumps), tuple(offsets), tuple(kinds), Q, R, W)


# --- the nonlinear hybrid cycle on the pinned model -------------------------------------------------


class CycleRun(NamedTuple):
    """x_perp at each surface of a run of the hybrid cycle on the pinned model.

    Attributes:
        starts, ends: x_perp (phases, 2n-1) at each phase's start and end (its own orbit's coordinates).
        durations: each phase's duration [s]. next_start: x_perp after the last jump (phase 0's
            coordinates: the start of the next cycle). status: 'ok' or what stopped the run.
    """

    starts: NDArray[np.float64]
    ends: NDArray[np.float64]
    durations: NDArray[np.float64]
    next_start: NDArray[np.float64]
    status: str


def _run_phase(ctrl: TransverseController, q0, dq0, *, rtol=1e-9, atol=1e-11):
    orb = ctrl.orbit
    n = orb.robot.n
    Tp = orb.period
    rhs = closed_loop_rhs(orb.robot, ctrl, *orb.theta_range, 1)  # frozen outside the range or diverged

    class PhaseEnd:  # a terminal event of solve_ivp: the projected phase reaches T/2
        terminal, direction = True, -1

        def __call__(self, t, x):
            return 0.5 * Tp - float(orb.signed_phase(orb.project(x[0], x[n])[0]))

    phase_end = PhaseEnd()
    sol = solve_ivp(
        rhs, (0.0, 2.0 * Tp), np.concatenate([q0, dq0]), method="DOP853", rtol=rtol, atol=atol,
        events=[phase_end], max_step=0.02,
    )
    x = sol.y[:, -1]
    ok = len(sol.t_events[0]) > 0
    return x[:n], x[n:], float(sol.t[-1]), ok


def simulate_cycle(
    design: HybridGaitController,
    cycle: GaitCycle,
    s0: npt.ArrayLike,
    *,
    cycles: int = 1,
) -> CycleRun:
    """Run the hybrid cycle on the pinned model from chart point s0 = (theta, y, dy) of phase 0's start
    surface (dtheta = 0): each phase under its controller until its section tau = T/2, then the jump
    (the switch keeps the state; a step applies :func:`step_reset_map`)."""
    N = len(design.controllers)
    q, dq = surface_state(design.orbits[0], s0)
    starts, ends, durs = [], [], []
    status = "ok"
    for c in range(cycles):
        for k in range(N):
            ctrl = design.controllers[k]
            starts.append(coordinates(ctrl.orbit, q, dq))
            q, dq, T, ok = _run_phase(ctrl, q, dq)
            ends.append(coordinates(ctrl.orbit, q, dq))
            durs.append(T)
            if not ok:
                status = f"cycle {c}, segment {design.solution.cycle.phases[k].name}: no turning point within 2 periods"
                break
            nk = (k + 1) % N
            if design.kinds[k] == "switch":
                q = np.array(q)
            else:
                q, dq = step_reset_map(cycle, k, nk)(q, dq)
        if status != "ok":
            break
    nxt = coordinates(design.orbits[0], q, dq) if status == "ok" else np.full(len(starts[0]), np.nan)
    return CycleRun(np.array(starts), np.array(ends), np.array(durs), nxt, status)
