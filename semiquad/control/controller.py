"""The transverse-linearization controller (thesis sections 5.3 and 6): v = -K(tau) x_perp, u = N^-1 (v - R).

At a state (q, dq) the controller computes x_perp = [I, y, dy] (eq. 58), picks the gain at the current
phase tau, v = -K(tau) x_perp (eqs. 61, 73), and u = N^-1 (v - R) by the feedback transform (eq. 48).
Two phase schedules:

* ``"time"``: tau = t mod T, as the thesis does (section 5.3). The robot's phase drifts from the clock
  while I != 0 (another orbit of the family has another period), so the gain is taken at the wrong
  point of the orbit after a large disturbance.
* ``"projection"``: tau is the phase of the orbit point nearest to (theta, dtheta) in the scaled plane
  (:meth:`semiquad.vhc.orbit.Orbit.project`), well defined at the turning points (dtheta = 0) too.

:func:`design_controller` defaults to the projection, the better of the two on the shipped C1 orbit
(docs/control.md has the numbers; ``tests/test_thesis_claims.py`` checks them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.control.riccati import PeriodicRiccatiSolution, solve_periodic_riccati
from semiquad.control.transverse import (
    TransverseLinearization,
    coordinates,
    feedback_transform,
    transverse_linearization,
)
from semiquad.errors import ControlError
from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet
from semiquad.vhc.orbit import Orbit, periodic_orbit

Schedule = Literal["time", "projection"]


#: A closed-loop simulation could not be set up or run. (the ControlError stage's class itself)
ClosedLoopError = ControlError


class Controller(Protocol):
    """u(t, q, dq) for batched states q, dq (b, n) and times t (b,) -> (b, n-1) [N m]."""

    @property
    def name(self) -> str: ...

    def torque(
        self, t: NDArray[np.float64], q: NDArray[np.float64], dq: NDArray[np.float64]
    ) -> NDArray[np.float64]: ...


@dataclass(frozen=True, eq=False)
class TransverseController:
    """v = -K(tau) x_perp, u = N^-1 (v - R) (eqs. 48, 61, 73).

    Attributes:
        orbit, linearization, riccati: the nominal orbit, its transverse linearization, the gain.
        schedule: 'projection' (default) or 'time'.
    """

    orbit: Orbit
    linearization: TransverseLinearization = field(repr=False)
    riccati: PeriodicRiccatiSolution = field(repr=False)
    schedule: Schedule = "projection"

    @property
    def name(self) -> str:
        return f"transverse ({self.schedule})"

    def with_schedule(self, schedule: Schedule) -> TransverseController:
        return TransverseController(self.orbit, self.linearization, self.riccati, check_schedule(schedule))

    def phase(self, t: npt.ArrayLike, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """tau [s] in [0, T): t mod T ('time') or the projection of (theta, dtheta) ('projection')."""
        if self.schedule == "time":
            return self.orbit.wrap(t)
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        return self.orbit.project(q[..., 0], dq[..., 0])[0]

    def torque(self, t, q, dq) -> NDArray[np.float64]:
        return self.evaluate(t, q, dq)[0]

    def closed_loop(self, t, q, dq) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(u, ddq): the torque and eq. (45)'s acceleration from the same M, C dq, G (one model call)."""
        u, _, _, _, ft = self._evaluate(t, q, dq)
        return u, ft.acceleration(u)

    def evaluate(self, t, q, dq):
        """(u (..., n-1), v (..., n-1), x_perp (..., 2n-1), tau (...)) at states (q, dq)."""
        return self._evaluate(t, q, dq)[:4]

    def _evaluate(self, t, q, dq):
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        x = coordinates(self.orbit, q, dq)
        tau = self.phase(np.broadcast_to(np.asarray(t, float), q.shape[:-1]), q, dq)
        v = -np.einsum("...ij,...j->...i", self.riccati.gain(tau), x)
        ft = feedback_transform(self.orbit.robot, self.orbit.cs, q, dq)
        return ft.torque(v), v, x, tau, ft


def check_schedule(s: str) -> Schedule:
    if s not in ("time", "projection"):
        raise ClosedLoopError(f"schedule: expected 'time' or 'projection', found {s!r}")
    return s  # type: ignore[return-value]


def design_controller(
    robot: Robot,
    cs: ConstraintSet,
    theta0: float,
    *,
    Q: npt.ArrayLike | None = None,
    R: npt.ArrayLike | None = None,
    steps: int | None = None,
    schedule: Schedule = "projection",
    samples: int = 800,
) -> TransverseController:
    """Orbit from rest at ``theta0``, its transverse linearization, the periodic Riccati gain (one-shot,
    or backward orthogonal iteration where the monodromy is too ill-conditioned for it).

    Q, R default to :func:`semiquad.control.riccati.transverse_weights` (n); ``steps`` None lets the
    one-shot method choose the grid for an accuracy of 1e-10 relative over the period
    (:data:`semiquad.control.riccati.DEFAULT_RTOL`).
    """
    orbit = periodic_orbit(robot, cs, theta0)
    lin = transverse_linearization(orbit, samples=samples)
    sol = solve_periodic_riccati(lin, Q, R, steps=steps)
    return TransverseController(orbit, lin, sol, check_schedule(schedule))


__all__ = ["ClosedLoopError", "Controller", "Schedule", "TransverseController", "check_schedule", "design_controller"]
