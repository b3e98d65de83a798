"""Stage 3, transverse linearization and control (thesis sections 5 and 6).

- :mod:`~semiquad.control.transverse`: x_perp = [I, y, dy] (eq. 58), the feedback transform (eq. 48),
  the transverse linearization A(t), B(t) (eqs. 59-62).
- :mod:`~semiquad.control.riccati`: the periodic Riccati equation (eqs. 63-67),
  :func:`solve_periodic_riccati` with its methods, the weights; :mod:`~semiquad.control.riccati_flow`:
  the Hamiltonian flows its methods propagate.
- :mod:`~semiquad.control.hybrid_riccati`: the periodic Riccati equation of a cycle of phases joined
  by jump maps.
- :mod:`~semiquad.control.controller`: the controller on the full dynamics (eq. 73);
  :mod:`~semiquad.control.closed_loop`: simulation with an honest status;
  :mod:`~semiquad.control.region`: regions of attraction; :mod:`~semiquad.control.pd`: the PD comparison.
"""

from semiquad.control.closed_loop import ClosedLoopRun, Limits, simulate, simulate_batch, start_state
from semiquad.control.controller import TransverseController, design_controller
from semiquad.control.pd import ConstraintPD
from semiquad.control.region import OffsetLimits, joint_offset_limits, region_of_attraction
from semiquad.control.riccati import (
    DEFAULT_WEIGHTS,
    WALK_WEIGHTS,
    PeriodicRiccatiSolution,
    solve_periodic_riccati,
    transverse_weights,
)
from semiquad.control.transverse import TransverseLinearization, transverse_linearization

__all__ = [
    "DEFAULT_WEIGHTS",
    "WALK_WEIGHTS",
    "ClosedLoopRun",
    "Limits",
    "OffsetLimits",
    "ConstraintPD",
    "PeriodicRiccatiSolution",
    "TransverseController",
    "TransverseLinearization",
    "design_controller",
    "joint_offset_limits",
    "region_of_attraction",
    "simulate",
    "simulate_batch",
    "solve_periodic_riccati",
    "start_state",
    "transverse_linearization",
    "transverse_weights",
]
