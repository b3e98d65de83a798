"""What a plant does for the walk: the :class:`Plant` protocol and what its phases report.

The walk's driver (:mod:`semiquad.walk.driver`) runs the same phases on every plant; a plant runs
each phase its own way. The own 7-DOF model (:class:`semiquad.walk.model_plant.ModelPlant`, rigid
contacts) integrates a segment exactly to its events and maps the impact; MuJoCo
(:class:`semiquad.engine.mujoco_walk.MujocoWalkPlant`, compliant contacts, sensors with noise and
delay) samples its controller at a fixed rate and sees touchdown in its measured foot forces. A
mismatched robot is just another plant's robot: the plant simulates its own robot, while the phases
it is given were designed on the controller's.

The methods of a plant are called in this order per step: :meth:`Plant.begin_step`, then
:meth:`Plant.single_support` once per designed segment, :meth:`Plant.touchdown`,
:meth:`Plant.impact`, :meth:`Plant.double_support`, :meth:`Plant.end_step`. A phase that did not end
as designed returns a :class:`PhaseEnd` whose status is not 'ok': the driver stops the walk there.

Units: t [s], lengths [m], angles [rad], speeds [m/s], forces [N], impulses [N s].
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from semiquad.status import Status
from semiquad.walk.double_support.reconfiguration import ReconfigurationPlan
from semiquad.walk.stance import Stance


class PhaseEnd(NamedTuple):
    """How a phase ended: status ('ok' or why not, :mod:`semiquad.status`), reason (words; '' when
    ok), t: the plant's time at the end [s], kind: what ended it ('switch', 'touchdown', 'turning',
    'contact', 'time', or the failure), completed: the phase ran to its end (a double support whose
    run was judged afterwards is completed even when its status is not 'ok')."""

    status: Status
    reason: str
    t: float
    kind: str
    completed: bool = True


class Landing(NamedTuple):
    """The plant at touchdown, before the impact: t [s]; the pre-impact state X, dX (7,);
    step_length: the swing foot's advance in this step [m]; height, speed: the swing foot's [m, m/s];
    kind: 'ground', 'turning' or 'contact' (:class:`semiquad.walk.records.StepRecord`)."""

    t: float
    X: NDArray[np.float64]
    dX: NDArray[np.float64]
    step_length: float
    height: float
    speed: float
    kind: str


class Impact(NamedTuple):
    """After the impact, what the double support is planned from: X (7,), the state as the
    controller knows it; feet (4,): the feet's points [x_hind, y_hind, x_front, y_front] [m];
    x_perp: |x_perp|_inf at touchdown for the last segment's orbit; impulse margins [N s] and the
    energy lost [J] (nan where the plant has no impulse)."""

    X: NDArray[np.float64]
    feet: NDArray[np.float64]
    x_perp: float
    impulse_margin_hind: float = float("nan")
    impulse_margin_front: float = float("nan")
    energy_loss: float = float("nan")


class Segment(NamedTuple):
    """Segment ``k`` of the gait, the ``j``-th of its step; ``last``: the step's last (it ends at
    touchdown); ``held``: the swing foot starts held on the ground until its normal force vanishes
    (lift-off from a double support); nominal_duration: the design's, half its orbit's period [s]."""

    k: int
    j: int
    label: str
    last: bool
    held: bool
    nominal_duration: float


@dataclass
class StepContext:
    """One step as it runs: which step, and what its phases measured.

    index: the walk's step (0-based); gait_step: which step of the gait cycle; stance: its stance
    foot; segments: the gait's segment indices of its single support; t_start [s]; swing_x0: the
    swing foot's x at the start [m]; segment_ends: each segment's :class:`PhaseEnd`; landing, impact:
    the touchdown's (:class:`~semiquad.walk.plant.Landing`, :class:`~semiquad.walk.plant.Impact`);
    double_support: the double support's plan; ds_end: how it ended; planning_wall: wall time of
    the plan [s].
    """

    index: int
    gait_step: int
    stance: Stance
    segments: tuple[int, ...]
    t_start: float
    swing_x0: float = float("nan")
    segment_ends: list[PhaseEnd] = field(default_factory=list)
    landing: Landing | None = None
    impact: Impact | None = None
    double_support: DoubleSupportPlan | None = None
    ds_end: PhaseEnd | None = None
    planning_wall: float = 0.0

    def segment_times(self) -> tuple[float, ...]:
        """How long each segment run so far lasted [s]."""
        starts = [self.t_start] + [e.t for e in self.segment_ends[:-1]]
        return tuple(e.t - s for s, e in zip(starts, self.segment_ends))


class DoubleSupportPlan(NamedTuple):
    """A planned double support: plan (the closed-chain reference, :class:`ReconfigurationPlan`),
    goal: the next step's nominal start pose on the landed feet (7,) (the lift-off error is taken
    against it), next_step: the gait step it leads to."""

    plan: ReconfigurationPlan
    goal: NDArray[np.float64]
    next_step: int


class Plant(Protocol):
    """A plant the walk's phases run on (module docstring)."""

    name: str
    """'model', 'mujoco', ...: the :attr:`WalkResult.plant <semiquad.walk.records.WalkResult.plant>`."""

    @property
    def time(self) -> float:
        """The plant's time [s]."""
        ...

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The plant's true state X, dX (7,)."""
        ...

    def begin_step(self, step: StepContext) -> float:
        """Start a step's single support; returns the swing foot's x [m] (nan when unknown)."""
        ...

    def single_support(self, segment: Segment, step: StepContext, cancel: threading.Event | None) -> PhaseEnd:
        """Run one designed segment until its end surface (or touchdown, for a step's last segment)."""
        ...

    def touchdown(self, step: StepContext) -> Landing:
        """The state at touchdown, the step's length."""
        ...

    def impact(self, step: StepContext) -> Impact:
        """Resolve the impact; what the double support is planned from."""
        ...

    def double_support(self, step: StepContext, cancel: threading.Event | None) -> PhaseEnd:
        """Run the planned double support (``step.double_support``) to lift-off."""
        ...

    def end_step(self, step: StepContext) -> dict[str, Any]:
        """The step's statistics and plant-specific fields of its :class:`~semiquad.walk.records.StepRecord`."""
        ...

    def arrays(self) -> dict[str, NDArray]:
        """The walk's time series (t, X, dX, u, F_hind, F_front, phase)."""
        ...
