"""Periodic Riccati equation of a hybrid cycle: continuous phases joined by jump maps.

The thesis stabilises each constraint set's periodic motion on its own (section 5.2) and leaves the
switching surfaces out (section 6, last paragraph; 8.1). A gait is one hybrid cycle instead: phases
i = 0..N-1, each a linear system on [0, T_i] (eq. 62),

    x_i' = A_i(t) x_i + B_i(t) v_i,

joined by jumps at the switching surfaces, x_{i+1}(0) = F_i x_i(T_i) (the last jump closes the cycle
into phase 0). The cost is eq. (65) over the cycle with a weight W_i on the state arriving at each
surface and a discount 0 < g_i <= 1 on the cost after it (how much phase i cares about what it hands
over; 1 by default). Dynamic programming gives eq. (64) on every phase with the jump conditions

    P_i(T_i) = g_i F_i' P_{i+1}(0) F_i + W_i,

and the stabilising cycle-periodic solution is the limit of backward sweeps over the cycle from
P_0(0) = 0 (the Riccati analogue of the thesis's backward integration; the one-shot method of
section 5.2 needs invertible jumps, which a step-to-step reset is not). The closed loop
v_i = -K_i(t) x_i, K_i = R_i^-1 B_i' P_i, has the hybrid monodromy

    Psi = F_{N-1} Phi_{N-1} ... F_0 Phi_0,   Phi_i: closed-loop transition over phase i,

whose eigenvalues (multipliers) must lie inside the unit circle: then the cycle is stable.
Dimensions may change from phase to phase (F_i is m_{i+1} x m_i).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from semiquad.control.riccati import RiccatiError, riccati_residual, riccati_rhs
from semiquad.control.riccati_flow import closed_loop_transition


class LinearSystem(Protocol):
    """A(t) (k, m, m), B(t) (k, m, p) for times t of shape (k,)."""

    def A(self, t: npt.ArrayLike) -> NDArray[np.float64]: ...

    def B(self, t: npt.ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True, eq=False)
class HybridPhase:
    """One continuous phase of a hybrid cycle.

    Attributes:
        name: a label (the gait segment's). system: A(t), B(t) valid on [0, duration].
        duration: T_i [s]. Q (m, m) >= 0, R (p, p) > 0: eq. (65)'s weights on the phase.
    """

    name: str
    system: LinearSystem = field(repr=False)
    duration: float
    Q: NDArray[np.float64] = field(repr=False)
    R: NDArray[np.float64] = field(repr=False)

    @property
    def n_states(self) -> int:
        return int(self.Q.shape[0])


@dataclass(frozen=True, eq=False)
class HybridCycle:
    """Phases joined by jumps: ``jumps[i]`` (m_{i+1}, m_i) maps the end of phase i to the start of
    phase i + 1 (the last one to phase 0); ``jump_weights[i]`` (m_i, m_i) >= 0 weighs the state
    arriving at surface i; ``discounts[i]`` in (0, 1] scales the cost after it (default all 1)."""

    phases: tuple[HybridPhase, ...]
    jumps: tuple[NDArray[np.float64], ...] = field(repr=False)
    jump_weights: tuple[NDArray[np.float64], ...] = field(repr=False)
    discounts: tuple[float, ...] | None = None

    def __post_init__(self):
        N = len(self.phases)
        if N == 0 or len(self.jumps) != N or len(self.jump_weights) != N:
            raise RiccatiError(
                f"a hybrid cycle needs one jump and one jump weight per phase: found {N} phases, "
                f"{len(self.jumps)} jumps, {len(self.jump_weights)} weights"
            )
        for i, ph in enumerate(self.phases):
            m = ph.n_states
            nxt = self.phases[(i + 1) % N].n_states
            if np.shape(self.jumps[i]) != (nxt, m):
                raise RiccatiError(
                    f"jump {i} ({ph.name} -> {self.phases[(i + 1) % N].name}): expected shape "
                    f"({nxt}, {m}), found {np.shape(self.jumps[i])}"
                )
            if np.shape(self.jump_weights[i]) != (m, m):
                raise RiccatiError(f"jump weight {i}: expected shape ({m}, {m}), found {np.shape(self.jump_weights[i])}")
            if ph.duration <= 0:
                raise RiccatiError(f"phase {ph.name!r}: expected a positive duration, found {ph.duration}")
        if self.discounts is not None and (
            len(self.discounts) != N or not all(0 < g <= 1 for g in self.discounts)
        ):
            raise RiccatiError(f"discounts: expected {N} values in (0, 1], found {tuple(self.discounts)}")

    def discount(self, i: int) -> float:
        return 1.0 if self.discounts is None else float(self.discounts[i])


@dataclass(frozen=True, eq=False)
class PhaseGain:
    """P_i(t), K_i(t) of one phase on a uniform grid t (k,) over [0, T_i]; :meth:`gain` clips t to it."""

    t: NDArray[np.float64] = field(repr=False)
    P: NDArray[np.float64] = field(repr=False)
    K: NDArray[np.float64] = field(repr=False)
    _K: CubicSpline = field(repr=False)
    _P: CubicSpline | None = field(repr=False)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def gain(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """K(t), shape t.shape + (p, m); t clipped to [0, T_i]."""
        return self._K(np.clip(np.asarray(t, dtype=float), 0.0, self.duration))

    def cost_matrix(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """P(t), shape t.shape + (m, m); t clipped to [0, T_i].

        Raises:
            RiccatiError: the gain came from outside (:func:`gain_from_function`): no P is known.
        """
        if self._P is None:
            raise RiccatiError("this gain was sampled from an outside K(t): it has no Riccati solution P(t)")
        return self._P(np.clip(np.asarray(t, dtype=float), 0.0, self.duration))


@dataclass(frozen=True, eq=False)
class HybridRiccatiSolution:
    """The cycle-periodic solution of eq. (64) with jump conditions.

    Attributes:
        cycle: the problem. gains: one :class:`PhaseGain` per phase.
        residuals: per phase, eq. (64)'s relative residual (:func:`semiquad.control.riccati.riccati_residual`).
        jump_residual: max_i ||P_i(T_i) - g_i F_i' P_{i+1}(0) F_i - W_i||_F / ||P_i(T_i)||_F.
        periodicity: relative change of P_0(0) over the last sweep. sweeps: sweeps made.
        monodromy: the closed loop's hybrid monodromy Psi (m_0, m_0); multipliers: its eigenvalues,
            largest modulus first. solve_time [s] (without the diagnostics).
    """

    cycle: HybridCycle = field(repr=False)
    gains: tuple[PhaseGain, ...] = field(repr=False)
    residuals: tuple[float, ...]
    jump_residual: float
    periodicity: float
    sweeps: int
    monodromy: NDArray[np.float64] = field(repr=False)
    multipliers: NDArray[np.complex128]
    solve_time: float


def _backward(phase: HybridPhase, P_end: NDArray[np.float64], t: NDArray[np.float64], rtol: float, atol: float):
    m = phase.n_states
    rhs = riccati_rhs(phase.system, phase.Q, phase.R)
    sol = solve_ivp(rhs, (t[-1], 0.0), P_end.ravel(), method="DOP853", rtol=rtol, atol=atol, t_eval=t[::-1])
    if sol.status != 0 or not np.all(np.isfinite(sol.y)):
        raise RiccatiError(f"backward integration of eq. (64) on phase {phase.name!r} failed: {sol.message}")
    P = sol.y.T[::-1].reshape(len(t), m, m)
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def phase_transition(phase: HybridPhase, gain: PhaseGain, *, steps: int = 400) -> NDArray[np.float64]:
    """Phi_i: the transition of x' = (A - B K) x over [0, T_i] (fourth-order Magnus), (m, m)."""
    return closed_loop_transition(phase.system, gain.gain, np.linspace(0.0, phase.duration, steps + 1))


def hybrid_monodromy(
    cycle: HybridCycle, gains: Sequence[PhaseGain], *, steps: int = 400
) -> NDArray[np.float64]:
    """Psi = F_{N-1} Phi_{N-1} ... F_0 Phi_0 under the gains ``gains`` (any gains: used to compare)."""
    Psi = np.eye(cycle.phases[0].n_states)
    for ph, g, F in zip(cycle.phases, gains, cycle.jumps):
        Psi = F @ phase_transition(ph, g, steps=steps) @ Psi
    return Psi


def gain_from_function(phase: HybridPhase, K, *, steps: int = 200) -> PhaseGain:
    """A :class:`PhaseGain` sampling an outside gain K(t) (k, p, m) (e.g. a per-orbit periodic one);
    its P is unknown (NaN, and :meth:`PhaseGain.cost_matrix` refuses)."""
    t = np.linspace(0.0, phase.duration, steps + 1)
    Kt = np.asarray(K(t), dtype=float)
    m = phase.n_states
    return PhaseGain(t, np.full((len(t), m, m), np.nan), Kt, CubicSpline(t, Kt, axis=0), None)


def solve_hybrid_riccati(
    cycle: HybridCycle,
    *,
    steps: int = 200,
    tol: float = 1e-9,
    max_sweeps: int = 60,
    rtol: float = 1e-9,
    atol: float = 1e-12,
) -> HybridRiccatiSolution:
    """The stabilising cycle-periodic solution by backward sweeps (module docstring).

    Each sweep integrates eq. (64) backwards over every phase (DOP853, ``rtol``, ``atol``, sampled on
    ``steps`` + 1 uniform points per phase), from the last phase's jump condition to phase 0's start,
    until ||P_0(0) - previous|| <= tol ||P_0(0)||.

    Raises:
        RiccatiError: no convergence, a failed integration, or a closed loop whose hybrid monodromy
            has a multiplier on or outside the unit circle.
    """
    tic = time.perf_counter()
    N = len(cycle.phases)
    grids = [np.linspace(0.0, ph.duration, steps + 1) for ph in cycle.phases]
    P_start = np.zeros((cycle.phases[0].n_states,) * 2)
    prev = None
    Ps: list = [None] * N
    change = np.inf
    for sweep in range(1, max_sweeps + 1):
        nxt = P_start
        for i in range(N - 1, -1, -1):
            F, W = cycle.jumps[i], cycle.jump_weights[i]
            Ps[i] = _backward(cycle.phases[i], cycle.discount(i) * F.T @ nxt @ F + W, grids[i], rtol, atol)
            nxt = Ps[i][0]
        P_start = Ps[0][0]
        if prev is not None:
            change = float(np.linalg.norm(P_start - prev) / max(np.linalg.norm(P_start), 1e-300))
            if change <= tol:
                break
        prev = P_start
    else:
        raise RiccatiError(
            f"the hybrid Riccati sweeps did not converge in {max_sweeps} sweeps (last relative change "
            f"{change:.3g}, expected <= {tol:g})"
        )
    gains = []
    for ph, t, P in zip(cycle.phases, grids, Ps):
        B = ph.system.B(t)
        K = np.linalg.solve(ph.R, np.swapaxes(B, -1, -2)) @ P
        gains.append(PhaseGain(t, P, K, CubicSpline(t, K, axis=0), CubicSpline(t, P, axis=0)))
    solve_time = time.perf_counter() - tic
    jres = 0.0
    for i in range(N):
        F, W = cycle.jumps[i], cycle.jump_weights[i]
        target = cycle.discount(i) * F.T @ Ps[(i + 1) % N][0] @ F + W
        jres = max(jres, float(np.linalg.norm(Ps[i][-1] - target) / max(np.linalg.norm(Ps[i][-1]), 1e-300)))
    residuals = tuple(
        riccati_residual(ph.system, t, P, ph.Q, ph.R)  # type: ignore[arg-type]  # reads A(t), B(t) only
        for ph, t, P in zip(cycle.phases, grids, Ps)
    )
    Psi = hybrid_monodromy(cycle, gains)
    mu = np.linalg.eigvals(Psi).astype(np.complex128)
    mu = mu[np.argsort(-np.abs(mu))]
    if np.max(np.abs(mu)) >= 1.0:
        raise RiccatiError(
            f"the hybrid Riccati solution does not stabilise the cycle: closed-loop multipliers up to "
            f"{np.max(np.abs(mu)):.3g} (expected all inside the unit circle)"
        )
    for g in gains:
        for a in (g.t, g.P, g.K):
            a.setflags(write=False)
    return HybridRiccatiSolution(cycle, tuple(gains), residuals, jres, change, sweep, Psi, mu, solve_time)
