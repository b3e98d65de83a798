"""A hybrid gait segment's gain over its whole rocking orbit: the half it runs, and the way back.

:func:`semiquad.walk.hybrid_controller.design_hybrid_controller` solves the hybrid periodic Riccati
problem over each segment's half orbit, tau in [0, T/2], from its rest point to its turning point.
A swing foot that misses its landing rocks back with the orbit, over tau in (T/2, T):
:class:`HalfOrbitGain` runs that on the periodic gain of the segment's whole rocking orbit
(eq. 64, :func:`return_gain`), blended in and out so that K(tau) is continuous.

Units: tau, T [s]; K [N m per unit of x_perp = (I [rad^2/s^2], y [rad], dy [rad/s])].
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.control.hybrid_riccati import PhaseGain
from semiquad.control.riccati import PeriodicRiccatiSolution, RiccatiError, solve_periodic_riccati
from semiquad.control.transverse import TransverseLinearization
from semiquad.vhc.orbit import Orbit

log = logging.getLogger(__name__)

RETURN_BLEND = 0.05  # of the period: the hybrid gain blends into the return gain (and back) over this much phase


def _smoothstep(u: NDArray[np.float64]) -> NDArray[np.float64]:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True, eq=False)
class HalfOrbitGain:
    """A phase's gain K(tau) for the projected phase tau in [0, T) of its full orbit.

    On the half orbit the segment runs, tau in [0, T/2], the hybrid gain K_h; tau past 3T/4 counts
    as before the rest point (negative). Off it, on the way back from the turning point to the rest
    point (a swing foot that missed its landing and rocks back with the orbit, or a start the
    projection puts on the return branch), the periodic gain K_r of the segment's whole rocking
    orbit, ``return_gain`` (eq. 64 with the same weights), which stabilises that motion too. With
    m = RETURN_BLEND T and s(u) = 3u^2 - 2u^3, K is continuous in tau (a jump of the gain at a phase
    makes the closed loop chatter there: the projection of the state moves with the torque):

        K_h(T/2) + s((tau - T/2) / m) (K_r(T/2 + m) - K_h(T/2))   on [T/2, T/2 + m],
        K_r(tau)                                                 on [T/2 + m, T - 2m],
        K_r(T - 2m) + s((tau - T + 2m) / m) (K_h(0) - K_r(T - 2m)) on [T - 2m, T - m],
        K_h(0)                                                   on [T - m, T),

    each a cubic in tau on its interval (:class:`~semiquad.control.gain_schedule.GainSchedule`
    refits it exactly). Without it (None) the whole return ran on K_h(T/2) and K_h(0): a foot that
    missed on C2 in MuJoCo (noise 1e-3 rad) rocked back with I growing from 1e-3 to 0.14 until the
    robot tipped over backwards (docs/walking.md, "Landing with noise")."""

    phase_gain: PhaseGain = field(repr=False)
    orbit: Orbit = field(repr=False)
    return_gain: PeriodicRiccatiSolution | None = field(default=None, repr=False)

    def gain(self, tau: npt.ArrayLike) -> NDArray[np.float64]:
        s = self.orbit.signed_phase(tau)
        K = self.phase_gain.gain(s)
        if self.return_gain is None:
            return K
        T = self.orbit.period
        m = RETURN_BLEND * T
        t = np.mod(np.asarray(tau, dtype=float), T)
        Kh_end, Kh_0 = self.phase_gain.gain(0.5 * T), self.phase_gain.gain(0.0)
        Kr_a, Kr_b = self.return_gain.gain(0.5 * T + m), self.return_gain.gain(T - 2 * m)
        w1 = _smoothstep((t - 0.5 * T) / m)[..., None, None]
        w2 = _smoothstep((t - (T - 2 * m)) / m)[..., None, None]
        out = np.where((t < 0.5 * T + m)[..., None, None], Kh_end + w1 * (Kr_a - Kh_end),
                       np.where((t < T - 2 * m)[..., None, None], self.return_gain.gain(t), Kr_b + w2 * (Kh_0 - Kr_b)))
        fwd = ((s >= 0) & (s <= 0.5 * T))[..., None, None]
        return np.where(fwd, K, out)

    @property
    def knots(self) -> NDArray[np.float64]:
        """Where K(tau) changes its cubic [s]: the phase gain's grid, 3T/4 (where tau turns negative)
        and T, and with a return gain the ends of the blends and its grid between them
        (:class:`semiquad.control.gain_schedule.GainSchedule` refits it between them)."""
        T = self.orbit.period
        if self.return_gain is None:
            return np.concatenate([self.phase_gain.t, [0.75 * T, T]])
        m = RETURN_BLEND * T
        lo, hi = 0.5 * T + m, T - 2 * m
        t = np.asarray(self.return_gain.t, dtype=float)
        return np.unique(np.concatenate([self.phase_gain.t, [0.5 * T, lo, hi, T - m, T], t[(t > lo) & (t < hi)]]))


def return_gain(
    lin: TransverseLinearization, Q: NDArray[np.float64], R: NDArray[np.float64], label: str
) -> PeriodicRiccatiSolution | None:
    """A segment's full-orbit periodic gain for its way back (:class:`HalfOrbitGain`), or None (with a
    warning) where the periodic Riccati equation has no stabilising solution: the return then holds the
    hybrid gain's ends, as before the return gains."""
    try:
        return solve_periodic_riccati(lin, Q, R)
    except RiccatiError as e:
        log.warning("segment %s: no periodic gain for the way back (%s); its return holds the hybrid gain", label, e)
        return None
