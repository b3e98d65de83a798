"""What a simulated walk returns: per-step numbers and the time series of the whole motion.

Units: t [s], lengths [m], angles [rad], forces [N], impulses [N s], energy [J].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from semiquad.walk.stance import Stance


class StepRecord(NamedTuple):
    """Per-step numbers of a walk (one single support, its touchdown, impact and double support).

    index; stance foot; t_start, t_touchdown, t_end [s] (single support start, touchdown, lift-off
    that ends the double support); single_support_time and its nominal value [s]; step_length (the
    swing foot's advance) and its nominal value [m]; touchdown ('ground' or 'turning'), its foot height
    [m] and speed [m/s]; impulse_margin_hind/front [N s] (mu Lambda_y - |Lambda_x|; nan for no
    impulse); energy_loss [J]; ds_margin_hind/front: least double-support force margins [N];
    stance_margin: least single-support stance-force margin mu F_y - |F_x| [N]; x_perp_touchdown:
    |x_perp|_inf at touchdown for the last segment's orbit; liftoff_error: |X - goal|_inf at lift-off;
    max_torque: the largest |u| applied at the step's samples [N m] (at most the robot file's
    tau_max unless the walk's motors are unlimited, ``simulate_walk(saturate=False)``). Build it
    with keywords.
    """

    index: int  # type: ignore[assignment]  # shadows tuple.index: the step table's first column
    stance: Stance
    t_start: float
    t_touchdown: float
    t_end: float
    single_support_time: float
    nominal_single_support_time: float
    step_length: float
    nominal_step_length: float
    touchdown: str
    touchdown_height: float
    touchdown_speed: float
    impulse_margin_hind: float
    impulse_margin_front: float
    energy_loss: float
    ds_margin_hind: float
    ds_margin_front: float
    stance_margin: float
    x_perp_touchdown: float
    liftoff_error: float
    max_torque: float = float("nan")


@dataclass(frozen=True, eq=False)
class WalkResult:
    """A simulated walk: per-step records and samples of the whole motion.

    Attributes:
        steps: one :class:`StepRecord` per completed step.
        t (k,), X (k, ndof), dX (k, ndof): samples [s, m, rad]; points (k, n+1, 2): world joint
            positions, hind foot P_0 to front foot P_n [m]; phase (k,): the segment label or 'DS'.
        status: 'ok', 'cancelled', or why the walk stopped (a fall, a slip, a failed double support).
        touchdowns: the pre-impact states (X, dX) of each completed step, (s, 2 ndof).
    """

    steps: tuple[StepRecord, ...]
    t: NDArray[np.float64] = field(repr=False)
    X: NDArray[np.float64] = field(repr=False)
    dX: NDArray[np.float64] = field(repr=False)
    points: NDArray[np.float64] = field(repr=False)
    phase: NDArray[np.str_] = field(repr=False)
    status: str = "ok"
    touchdowns: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 14)), repr=False)

    def table(self) -> list[dict[str, Any]]:
        """Per-step numbers as dicts (for a UI table or JSON)."""
        return [r._asdict() for r in self.steps]
