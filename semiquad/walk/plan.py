"""What a walk is designed from: the gait cycle, one transverse controller per segment, the settings.

:func:`design_walk` builds the :class:`~semiquad.walk.cycle.GaitCycle` of a gait and its
controllers: by default one controller of the whole gait cycle (:mod:`semiquad.walk.
hybrid_controller`: the switching surfaces as jump maps of x_perp, the periodic Riccati problem with
jump conditions); ``controller='segments'`` gives each segment the periodic gain of its own rocking
orbit (section 5.2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from semiquad.blas import single_threaded_blas
from semiquad.control.controller import TransverseController
from semiquad.control.gain_schedule import GainSchedule
from semiquad.control.riccati import WALK_WEIGHTS, solve_periodic_riccati, transverse_weights
from semiquad.errors import SemiQuadError
from semiquad.model.floating import FloatingModel
from semiquad.model.robot import Robot
from semiquad.vhc.gait import GaitResult, compute_gait, thesis_balanced_gait
from semiquad.walk.cycle import GaitCycle, WalkError, gait_cycle
from semiquad.walk.hybrid_controller import HybridGaitController, design_hybrid_controller
from semiquad.walk.impact import ImpactModel
from semiquad.walk.landing import AimDirection, LandingAim, landing_aim
from semiquad.walk.stance import Stance

LANDING_DEPTH = 0.0  # [m]: the default landing aim of design_walk (semiquad.walk.landing)
# [m]: the double-support plans keep every joint this far up. Measured in MuJoCo (docs/mujoco.md,
# "Sensor noise"): at noise 1e-3 rad with the delay 8 mm walks 20 steps on 24 of 24 seeds, 5 mm on 23
# (measured before the lead-in's 5-sample rule: a knee folded to the ground in a double support);
# 15 mm slipped at noise 1e-4 in step 6; 20 mm is not reachable after a hind step (17.8 mm)
DS_CLEARANCE = 0.008


@dataclass(frozen=True, eq=False)
class WalkPlan:
    """Everything designed once for a walk: the gait cycle, one controller per segment, settings.

    Attributes:
        cycle: the gait cycle (gait, models, orbits, steps, stances, start poses).
        controllers: transverse controller of each gait segment.
        riccati_methods: per segment, how its gain was solved ('hybrid' for the hybrid design).
        hybrid: the hybrid design of the whole cycle (``controller='hybrid'``), else None.
        ds_duration: planned double-support duration [s]; ds_settle: its settling time [s];
            ds_margin: the force margin its controller keeps [N]; ds_clearance: how far above the
            ground its plan keeps every joint [m] (:func:`semiquad.walk.double_support.feasible_reference.
            plan_feasible_reconfiguration`); held_liftoff: the swing foot stays
            held until its normal force would turn negative; impact_model: 'rigid' or 'stop'.
        landing_depth: how far below the ground each step's last segment aims its swing foot [m]
            (:mod:`semiquad.walk.landing`; 0: the gait's own grazing touchdown); landing_direction:
            'knee' (the swing knee alone) or 'vertical' (hip and knee, the foot straight down).
        ds_warm_starts: per gait step, lead-in coefficients the double-support plans before it start
            from (:func:`semiquad.walk.double_support.feasible_reference.plan_feasible_reconfiguration`); empty by
            default. Walks copy it and never write it back (``simulate_walk(warm_starts=)``).
    """

    cycle: GaitCycle
    controllers: tuple[TransverseController, ...] = field(repr=False)
    riccati_methods: tuple[str, ...] = ()
    hybrid: HybridGaitController | None = field(default=None, repr=False)
    ds_duration: float = 4.5
    ds_settle: float = 0.4
    ds_margin: float = 0.05
    ds_clearance: float = DS_CLEARANCE
    held_liftoff: bool = True
    impact_model: ImpactModel = "rigid"
    landing_depth: float = 0.0
    landing_direction: AimDirection = "knee"
    _schedules: dict[int, GainSchedule | None] = field(
        init=False, repr=False, compare=False, default_factory=dict
    )
    ds_warm_starts: dict[int, NDArray[np.float64]] = field(
        init=False, repr=False, compare=False, default_factory=dict
    )
    _aims: dict[int, LandingAim | None] = field(init=False, repr=False, compare=False, default_factory=dict)

    def landing(self, k: int) -> LandingAim | None:
        """Segment k's landing aim when it is its step's last and ``landing_depth`` > 0, else None."""
        if k not in self._aims:
            last = any(ks[-1] == k for ks in self.steps)
            self._aims[k] = landing_aim(self.gait.segments[k], self.landing_depth, self.landing_direction) if (
                last and self.landing_depth > 0) else None
        return self._aims[k]

    def schedule(self, k: int) -> GainSchedule | None:
        """The one-state evaluation of segment k's controller (built on first use, kept with the
        plan), or None for a controller that is not a :class:`TransverseController`."""
        if k not in self._schedules:
            c = self.controllers[k]
            self._schedules[k] = GainSchedule(c) if isinstance(c, TransverseController) else None
        return self._schedules[k]

    def nominal_single_support_time(self, step: int) -> float:
        """The gait's single-support time of gait step ``step``: its segments' half-swing durations [s]."""
        return sum(self.gait.segments[k].swing.duration for k in self.steps[step])

    @property
    def tau_max(self) -> NDArray[np.float64] | None:
        """The motors' torque limits (n-1,) [N m] in joint order (the robot file's), or None."""
        lim = self.robot.params.limits.tau_max
        return None if lim is None else np.asarray(lim, dtype=float)

    @property
    def gait(self) -> GaitResult:
        return self.cycle.gait

    @property
    def model(self) -> FloatingModel:
        return self.cycle.model

    @property
    def robot(self) -> Robot:
        return self.cycle.robot

    @property
    def steps(self) -> tuple[tuple[int, ...], ...]:
        return self.cycle.steps

    @property
    def stances(self) -> tuple[Stance, ...]:
        return self.cycle.stances

    @property
    def goals(self) -> tuple[NDArray[np.float64], ...]:
        return self.cycle.goals

    @property
    def mu(self) -> float:
        return self.cycle.mu

    @property
    def f_min(self) -> float:
        return self.cycle.f_min


@single_threaded_blas()
def design_walk(
    robot: Robot | None = None,
    gait: GaitResult | None = None,
    *,
    ds_duration: float = 4.5,
    impact_model: ImpactModel = "rigid",
    w_I: float = WALK_WEIGHTS["w_I"],
    w_y: float = WALK_WEIGHTS["w_y"],
    w_dy: float = WALK_WEIGHTS["w_dy"],
    controller: Literal["hybrid", "segments"] = "hybrid",
    landing_depth: float = LANDING_DEPTH,
    landing_direction: AimDirection = "knee",
    return_gains: bool = True,
) -> WalkPlan:
    """Controllers for every segment of the gait (default: the thesis's balanced gait).

    controller: 'hybrid' (default): one controller for the whole gait cycle from the hybrid
    transverse linearization (:func:`semiquad.walk.hybrid_controller.design_hybrid_controller`);
    'segments': each segment's own rocking-orbit controller (periodic Riccati over its full orbit).

    w_I, w_y, w_dy: the Riccati weights on I, y, dy (:func:`semiquad.control.riccati.transverse_weights`);
    by default :data:`semiquad.control.riccati.WALK_WEIGHTS` (why the walk needs other weights than one
    rocking orbit: there), r as in it.

    landing_depth: each step's last segment aims its swing foot this far below the ground [m]
    (:mod:`semiquad.walk.landing`; 0 keeps the gait's grazing touchdown); landing_direction: by the
    knee ('knee') or straight down ('vertical', hip and knee).

    return_gains: the hybrid controller runs a segment's way back from its turning point (a missed
    landing) on the periodic gain of the segment's whole rocking orbit
    (:class:`semiquad.walk.half_orbit_gain.HalfOrbitGain`); False holds the half orbit's end gains.

    Raises:
        WalkError: an unknown controller or landing direction, a gait the walk cannot run, no hybrid controller.
    """
    if controller not in ("hybrid", "segments"):
        raise WalkError(f"controller: expected 'hybrid' or 'segments', found {controller!r}")
    if landing_direction not in ("knee", "vertical"):
        raise WalkError(f"landing_direction: expected 'knee' or 'vertical', found {landing_direction!r}")
    robot = robot or Robot.load()
    gait = gait or compute_gait(robot, thesis_balanced_gait(), samples=101)
    cycle = gait_cycle(robot, gait)
    settings = dict(ds_duration=float(ds_duration), impact_model=impact_model, landing_depth=float(landing_depth),
                    landing_direction=landing_direction)
    if controller == "segments":
        ctrls, methods = [], []
        Q, R = transverse_weights(robot.n, w_I=w_I, w_y=w_y, w_dy=w_dy, r=WALK_WEIGHTS["r"])
        for orbit, lin in zip(cycle.orbits, cycle.linearizations):
            sol = solve_periodic_riccati(lin, Q, R)  # one-shot, or orthogonal iteration where it fails
            methods.append(sol.method)
            ctrls.append(TransverseController(orbit, lin, sol, "projection"))
        return WalkPlan(cycle=cycle, controllers=tuple(ctrls), riccati_methods=tuple(methods), **settings)  # type: ignore[arg-type]
    try:
        hyb = design_hybrid_controller(cycle, w_I=w_I, w_y=w_y, w_dy=w_dy, return_gains=return_gains)
    except SemiQuadError as e:
        raise WalkError(
            f"no hybrid controller for this gait: {e}; controller='segments' designs each segment on its own"
        ) from e
    return WalkPlan(
        cycle=cycle, controllers=hyb.controllers, riccati_methods=("hybrid",) * len(hyb.controllers),
        hybrid=hyb, **settings,  # type: ignore[arg-type]
    )
