"""The own 7-DOF model as a walk plant: rigid contacts, exact events, the impact as a map.

Each phase runs the model (eqs. 23-24) the way it is exact:

* single support: :class:`semiquad.walk.single_support.SingleSupport` integrates the segment under
  its transverse controller to its end surface (the projected phase reaching T/2), to the swing foot
  crossing the ground, or to a failure event;
* touchdown and impact: the pose projected onto the closed chain with both feet on the ground (where
  the segment set the foot down a little above it), then the rigid impact map
  (:func:`semiquad.walk.impact.impact`);
* double support: :func:`semiquad.walk.double_support.controller.simulate_double_support` at a 4 ms control
  period; a foot's reaction that leaves its friction cone there (margin below
  :data:`CONE_TOLERANCE`) ends the walk as 'slipped', since a real foot would slide.

The sensors are exact and undelayed: the controller reads the plant's state.

Units: t [s], lengths [m], angles [rad], forces [N], impulses [N s].
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semiquad.control.transverse import coordinates
from semiquad.status import Status
from semiquad.walk.double_support.closed_chain import DoubleSupportError, project_to_chain
from semiquad.walk.double_support.controller import DoubleSupportController, simulate_double_support
from semiquad.walk.impact import impact
from semiquad.walk.plan import WalkPlan
from semiquad.walk.plant import Impact, Landing, PhaseEnd, Segment, StepContext
from semiquad.walk.records import StepStats, Trace
from semiquad.walk.single_support import ENDS_OK, SingleSupport
from semiquad.walk.stance import on_branch, stance_coordinates, swing_point

CONE_TOLERANCE = 1e-6  # [N] a double support whose least cone margin mu F_y - |F_x| is below -this slips
LOADED = 1.0  # [N]: a foot carries load above this normal force (its friction ratio is counted)
DS_PERIOD = 4e-3  # [s]: the double support's control period


def failure_status(end: str) -> Status:
    """The status of a single support or double support that ended with ``end`` (what failed)."""
    if "diverged" in end:
        return "diverged"
    if "hit the ground" in end:
        return "fell"
    if "friction cone" in end:
        return "slipped"
    return "failed"


class ModelPlant:
    """The own 7-DOF model of ``plan.model`` (module docstring), at state (X, dX) at time t0.

    Args:
        sample_dt: spacing of the single-support samples in the time series [s] (the double support
            is sampled at its control period, 4 ms).
        saturate: the motors are limited to the robot file's tau_max, as MuJoCo's are.
    """

    name = "model"

    def __init__(self, plan: WalkPlan, X: NDArray[np.float64], dX: NDArray[np.float64], *, t0: float = 0.0,
                 sample_dt: float = 0.02, saturate: bool = True):
        self.plan, self.m = plan, plan.model
        self.X, self.dX, self.t = np.array(X, float), np.array(dX, float), float(t0)
        self.sample_dt = sample_dt
        self.tau_max = plan.tau_max if saturate else None
        self.trace = Trace(self.m.ndof, self.m.n - 1)
        self.stats = StepStats(self.tau_max, LOADED, plan.mu)
        self._dX_plus: NDArray[np.float64] | None = None
        self._liftoff_error = float("nan")

    @property
    def time(self) -> float:
        return self.t

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.X.copy(), self.dX.copy()

    def begin_step(self, step: StepContext) -> float:
        self.stats = StepStats(self.tau_max, LOADED, self.plan.mu)
        sw = swing_point(step.stance, self.m.n)
        return float(self.m.joint_positions(self.X)[sw, 0])

    def single_support(self, phase: Segment, step: StepContext, cancel: threading.Event | None) -> PhaseEnd:
        p = self.plan
        k = phase.k
        ss = SingleSupport(self.m, p.controllers[k], step.stance, p.mu, p.schedule(k), tau_max=self.tau_max,
                           aim=p.landing(k))
        until = "touchdown" if phase.last else "switch"
        r = ss.run(self.X, self.dX, self.t, until=until, nominal_duration=phase.nominal_duration,
                   sample_dt=self.sample_dt, held=phase.held)
        self.trace.add(r.t, r.Xs, r.dXs, r.u, r.F_hind, r.F_front, phase.label)
        self.stats.add_batch(r.F_hind, r.F_front, r.u, stance=step.stance)  # its margins are r.stance_margin's
        self.X, self.dX, self.t = r.X, r.dX, float(r.t[-1])
        if r.end not in ENDS_OK or (until == "switch" and r.end != "switch"):
            return PhaseEnd(failure_status(r.end), r.end, self.t, r.end)
        return PhaseEnd("ok", "", self.t, r.end)

    def touchdown(self, step: StepContext) -> Landing:
        m = self.m
        sw = swing_point(step.stance, m.n)
        P = m.joint_positions(self.X)
        kind = step.segment_ends[-1].kind if step.segment_ends else "ground"
        return Landing(
            self.t, self.X.copy(), self.dX.copy(), float(P[sw, 0]) - step.swing_x0, float(P[sw, 1]),
            float(np.linalg.norm(m.joint_jacobians(self.X)[sw] @ self.dX)),
            "ground" if kind == "touchdown" else kind,
        )

    def impact(self, step: StepContext) -> Impact:
        m, p = self.m, self.plan
        P = m.joint_positions(self.X)
        feet = np.concatenate([P[0], P[-1]])
        feet[1] = feet[3] = 0.0
        sw = swing_point(step.stance, m.n)
        if abs(float(P[sw, 1])) > 1e-9:
            self.X = project_to_chain(m, self.X, feet)
        orb = p.controllers[p.steps[step.gait_step][-1]].orbit
        q, dq = stance_coordinates(self.X, self.dX, step.stance)
        xp = float(np.max(np.abs(coordinates(orb, on_branch(q, orb.theta0), dq))))
        imp = impact(m, self.X, self.dX, model_kind=p.impact_model, mu=p.mu)
        self._dX_plus = imp.dX_plus
        return Impact(self.X.copy(), feet, xp, imp.margin_hind, imp.margin_front, imp.energy_loss)

    def double_support(self, step: StepContext, cancel: threading.Event | None) -> PhaseEnd:
        p, m = self.plan, self.m
        ds_plan = step.double_support
        assert ds_plan is not None and self._dX_plus is not None  # planned after the impact
        try:
            ctrl = DoubleSupportController(m, ds_plan.plan, mu=p.mu, margin=p.ds_margin, tau_max=self.tau_max)
            ds = simulate_double_support(ctrl, self.X, self._dX_plus, dt=DS_PERIOD, settle=p.ds_settle, lifting=None)
        except DoubleSupportError as e:
            return PhaseEnd("failed", f"the double support could not be run ({e})", self.t, "failed", completed=False)
        self.trace.add(self.t + ds.t, ds.X, ds.dX, ds.u, ds.F_hind, ds.F_front, "DS")
        self.stats.add_batch(ds.F_hind, ds.F_front, ds.u, stance=None)
        e = ds.X[-1] - ds_plan.goal
        e[2:] = np.angle(np.exp(1j * e[2:]))
        self._liftoff_error = float(np.max(np.abs(e)))
        t_end = self.t + float(ds.t[-1])
        if ds.status != "ok":
            return PhaseEnd(failure_status(ds.status), f"double support: {ds.status}", t_end, ds.status)
        least = float(min(ds.margin_hind.min(), ds.margin_front.min()))
        if least < -CONE_TOLERANCE:  # the own model holds the feet; a real foot would slide
            i = int(np.argmin(np.minimum(ds.margin_hind, ds.margin_front)))
            return PhaseEnd("slipped", f"double support: a foot's reaction left its friction cone at t = "
                            f"{self.t + float(ds.t[i]):.3f} s (cone margin {least:.3g} N, expected >= 0): "
                            "it would slip", t_end, "cone")
        self.t = t_end
        self.X, self.dX = ds.X[-1], ds.dX[-1]
        return PhaseEnd("ok", "", self.t, "time")

    def end_step(self, step: StepContext) -> dict[str, Any]:
        f = self.stats.fields()
        f["stance_slip"] = 0.0  # rigid feet
        f["liftoff_error"] = self._liftoff_error
        return f

    def arrays(self) -> dict[str, NDArray]:
        return self.trace.arrays()
