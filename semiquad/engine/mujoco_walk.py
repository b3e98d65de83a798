"""The walk in MuJoCo: the walk's phases on an independent plant, the library's controllers in its loop.

:class:`MujocoWalkPlant` is the :class:`~semiquad.walk.plant.Plant` that the one walk loop
(:func:`semiquad.walk.driver.run_walk`) runs the plan's phases on, the same loop as the own-model
walk's. Under it is :class:`~semiquad.engine.mujoco_plant.MujocoPlant` (compliant contacts, Coulomb
friction, saturating motors). The controller runs at a fixed rate (default 1 kHz) with a
zero-order hold and sees only the measurement (:meth:`MujocoPlant.measure`: X, dX with optional
noise, the feet's contact forces), optionally one sample late. Per phase:

* single support, segment k of the step: :meth:`TransverseController.evaluate` on the stance chain's
  pinned coordinates (:func:`semiquad.walk.stance.stance_coordinates`, eq. 29), torques mapped back
  by :func:`semiquad.walk.stance.joint_torques`. The next segment starts at the plant's own turning
  point, measured: once theta has gone :data:`ARM_FRACTION` of the designed swing in the design's
  direction from where the segment started (or the segment has run that share of its designed
  duration), where its measured speed falls to zero
  (``switch_on='turning'``, the default). ``switch_on='phase'`` waits for the model's projected phase
  to reach T/2 (the moving Poincare section of :mod:`semiquad.walk.single_support`), which after a
  double support can read T/2 already at the start on the 15 mrad C1 orbit: the segment is skipped,
  and the walk ends 'skipped' (:data:`semiquad.walk.phases.SKIP_FRACTION`).
* touchdown: in the step's last segment, the swing foot's measured normal force exceeds :data:`F_ON`
  after it has been below :data:`F_OFF` (lift-off seen) in this step: the phase switches from the
  contacts, not the clock. The gait lands at the end of its last segment; a swing foot that brushes
  the ground earlier (after a lift-off from a double support it leaves the ground slowly) is not a
  touchdown. A foot that turns back just above the ground rocks back with the orbit and comes
  again; at its second miss it reaches down (:class:`semiquad.estimation.missed_landing.MissedLanding`).
* double support: :class:`semiquad.walk.double_support.controller.DoubleSupportController` on the plan that
  :func:`semiquad.walk.phases.plan_double_support` makes for every plant from the measured touchdown
  pose to :func:`semiquad.walk.cycle.holdable_start` of the next step on the measured feet, for
  ``ds_duration + ds_settle`` (the plan's), its first ``lead_in`` seconds (longer while the landed
  foot is off the ground) under :class:`semiquad.walk.double_support.lead_in_tracker.LeadIn`; then the next single
  support, its swing foot still down until its contact force vanishes (lift-off, measured).

Statuses: 'fell' (a knee or hip at or below :data:`FALL_HEIGHT`: the ground, as the own model's check;
the links are lines without knee geometry, and the double-support plans keep every joint
``plan.ds_clearance`` (8 mm) up, :mod:`semiquad.walk.double_support.feasible_reference`), the stance
foot off the ground for more than :data:`AIRBORNE_TIME`, or no touchdown within 3 nominal
single-support times), 'slipped' (a supporting foot slid more than :data:`SLIP_LIMIT`: its centre's
move less what its sphere's rolling gives, :meth:`MujocoPlant.slide`), 'diverged' (MuJoCo unstable, or
a speed over 1e3), 'failed' (no double-support plan from the touchdown pose), 'cancelled'
(:mod:`semiquad.status`).

Units: t [s], lengths [m], angles [rad], forces [N], torques [N m], impulses [N s].
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from semiquad.engine.mujoco_plant import EngineError, Measurement, MujocoPlant
from semiquad.engine.records import PUSH_DURATION, Push
from semiquad.engine.sensing import Sensors
from semiquad.engine.start import start_state
from semiquad.estimation.disturbance_observer import SupportObserver
from semiquad.estimation.missed_landing import MissedLanding
from semiquad.estimation.noisy_speed import theta_speed_variance, unbiased_speed
from semiquad.estimation.state_estimator import StateEstimator
from semiquad.model.floating import Contact
from semiquad.model.mjcf_floating import ContactSettings
from semiquad.model.params import RobotParams
from semiquad.progress import Progress, cancelled
from semiquad.walk.double_support.controller import DoubleSupportController
from semiquad.walk.double_support.lead_in_tracker import LeadIn
from semiquad.walk.driver import run_walk
from semiquad.walk.plan import WalkPlan
from semiquad.walk.plant import Impact, Landing, PhaseEnd, Segment, StepContext
from semiquad.walk.records import StepStats, Trace, WalkResult
from semiquad.walk.stance import joint_torques, stance_floats

log = logging.getLogger(__name__)

F_ON = 1.0  # [N]: a foot is in contact above this normal force
F_OFF = 0.05  # [N]: and has lifted off below this one
FALL_HEIGHT = 0.0  # [m]: a knee or hip this low has reached the ground
AIRBORNE_TIME = 0.02  # [s]: the stance foot unloaded this long has left the ground
SLIP_LIMIT = 0.005  # [m]: a supporting foot that slides this far has slipped
# [s]: the first part of each double support run by the lead-in tracker (semiquad.walk.double_support.lead_in_tracker)
LEAD_IN = 0.1
LEAD_IN_MOST = 1.2  # [s]: and how long it may run while the landed foot is off the ground (LeadIn)
MAX_SPEED = 1e3
# a segment that ends at a constraint switch ends at the plant's own turning point: once its measured theta
# has gone this share of the designed swing (theta0 to the turning point) from where the segment started,
# or once it has run this share of its designed duration (a plant that starts near its turning point
# swings less), where its measured dtheta falls to zero (a distance and a time, not a speed threshold:
# the speed is noisy, and C1's largest is only 0.023 rad/s)
ARM_FRACTION = 0.5


class MujocoWalkPlant:
    """MuJoCo as the walk's plant (module docstring): a :class:`MujocoPlant` sampled at ``rate``
    through :class:`~semiquad.engine.sensing.Sensors`, the plan's controllers in its loop.

    A phase ends at a control sample without advancing the plant past it: the next phase's
    controller acts at that same sample, on the same measurement.

    Args:
        plan: the walk's design; plant: the MuJoCo plant, reset to its start state.
        dt: the control period [s]; rng: the sensors' noise; noise, velocity_noise: their std;
        delay: one-sample delay; estimate: feed the controller the state estimate; lead_in: seconds of
        each double support under the lead-in tracker (0: none); unbias: take the velocity noise's
        variance off dtheta^2; observer: the disturbance observer's bandwidth [1/s];
        push: a push on the platform; record_dt: spacing of the time series [s].
    """

    name = "mujoco"

    def __init__(self, plan: WalkPlan, plant: MujocoPlant, *, dt: float, rng: np.random.Generator, noise: float,
                 velocity_noise: float, delay: bool, estimate: bool, lead_in: float, unbias: bool, observer: float,
                 push: Push | None, record_dt: float, switch_on: str = "turning"):
        self.plan, self.plant, self.dt = plan, plant, dt
        self.switch_on = switch_on
        self.observer = SupportObserver(observer, dt)  # semiquad.estimation.disturbance_observer
        self.velocity_noise, self.unbias = velocity_noise, unbias
        self.lead_in = float(lead_in)
        self.push = push
        self.every = max(1, round(record_dt / dt))
        self.first = plant.measure(rng, noise, velocity_noise)  # what the first step starts from
        est = StateEstimator(plan.model, dt, noise=max(noise, 1e-6),
                             velocity_noise=max(velocity_noise, 1e-5)) if estimate else None
        self.sensors = Sensors(plant, rng, noise, velocity_noise, delay, est, self.first)
        self.since = np.zeros(4)  # the joint torques applied from the previous measurement to this one
        self.i = 0  # the control sample
        self._pending: tuple[float, Measurement, Measurement] | None = None  # sample i, not yet advanced
        self.phase = "SS"
        self.lifted = False
        self.lead: LeadIn | None = None
        self.trace = Trace()
        self.stats = StepStats(plant.tau_max, F_ON, plan.mu)

    # --- the plant's clock and state -------------------------------------------------------------

    @property
    def time(self) -> float:
        return self.i * self.dt

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self.plant.state()

    def _seen(self) -> Measurement:
        return self.first if self._pending is None and self.i == 0 else self._sample()[2]

    def _contact_mode(self) -> Contact:
        """The feet the plant stands on now, as the controller sees it."""
        return self.stance if self.phase == "SS" and self.lifted else "double"

    def _sample(self) -> tuple[float, Measurement, Measurement]:
        """(t, now, seen) of the current control sample, measured once."""
        if self._pending is None:
            now, seen = self.sensors.sample(self._contact_mode())
            self.since = self.sensors.since()
            self._pending = (self.i * self.dt, now, seen)
        return self._pending

    def _advance(self, t: float, now: Measurement, u: NDArray[np.float64], label: str,
                 cancel: threading.Event | None) -> PhaseEnd | None:
        """Apply u over one control period, check the true state; a PhaseEnd when the walk must stop."""
        pl, push = self.plant, self.push
        f = push.impulse / PUSH_DURATION if push is not None and push.t <= t < push.t + PUSH_DURATION else 0.0
        u = pl.advance(u, self.dt, f)
        self.sensors.applied(u)
        why = pl.unstable(MAX_SPEED)
        if why is not None:
            return PhaseEnd("diverged", why, t, "diverged", completed=False)
        if pl.lowest_joint() < FALL_HEIGHT:
            return PhaseEnd("fell", "a knee or hip reached the ground", t, "fell", completed=False)
        sl = pl.slide(self.anchor)  # rolling of the foot spheres excluded
        drift = abs(sl[self.si]) if self.phase == "SS" else max(abs(sl[0]), abs(sl[1]))
        if drift > SLIP_LIMIT:
            return PhaseEnd("slipped", f"a supporting foot slid {1e3 * drift:.1f} mm", t, "slipped", completed=False)
        self.stats.add(drift, now.F_hind, now.F_front, u)
        self.stats.add_margins(now.F_hind, now.F_front, self.stance if self.phase == "SS" else None)
        if self.i % self.every == 0:
            X, dX = pl.state()
            self.trace.add_row(t, X, dX, u, now.F_hind, now.F_front, label)
        self.i += 1
        self._pending = None
        if self.i % 100 == 0 and cancelled(cancel):
            return PhaseEnd("cancelled", f"cancelled at t = {t:.2f} s", t, "cancelled", completed=False)
        return None

    # --- the phases ------------------------------------------------------------------------------

    def begin_step(self, step: StepContext) -> float:
        p = self.plan
        meas = self._seen()
        self.stance = step.stance
        self.phase = "SS"
        feet = self.plant.feet()
        self.si, self.wi = (0, 1) if self.stance == "hind" else (1, 0)
        self.anchor = self.plant.feet_rolling()
        F = (meas.F_hind, meas.F_front)
        self.lifted = bool(F[self.wi][1] < F_OFF)
        self.unloaded_since: float | None = None
        self.stats = StepStats(self.plant.tau_max, F_ON, p.mu)
        self.t_limit = self.time + 3.0 * p.nominal_single_support_time(step.gait_step)
        self.x_perp = np.zeros(2 * p.robot.n - 1)
        self.speed_var = theta_speed_variance(self.stance, self.velocity_noise) if self.unbias else 0.0
        self.miss: MissedLanding | None = None
        self.observer.start()
        self.lead = None
        return float(feet[self.wi, 0])

    def single_support(self, phase: Segment, step: StepContext, cancel: threading.Event | None) -> PhaseEnd:
        p = self.plan
        k = phase.k
        ctrl = p.controllers[k]
        orb = ctrl.orbit
        aim = p.landing(k)
        law = p.schedule(k) or ctrl
        label = f"SS {phase.label}"
        half = 0.5 * orb.period
        swing = p.gait.segments[k].swing
        direction = float(swing.direction)
        travel = ARM_FRACTION * abs(float(swing.theta_end) - float(swing.theta0))  # [rad]
        armed_at: float | None = None  # [rad]: set at the segment's first sample, from where it starts
        armed = False
        t_armed = math.inf  # [s]: and half its designed duration after that sample at the latest
        while True:
            t, now, meas = self._sample()
            q, dq = stance_floats(meas.X.tolist(), meas.dX.tolist(), self.stance, float(orb.theta0))
            dqf = unbiased_speed(dq, self.speed_var, orb.cs.dq_dtheta(q[0])) if self.speed_var else dq  # noisy_speed
            qa, dqa = (np.array(q), np.array(dqf)) if aim is None else aim.shift(q, dqf)
            Fy = (float(meas.F_hind[1]), float(meas.F_front[1]))
            if self.lifted and phase.last:  # semiquad.estimation.missed_landing
                self.miss = self.miss or MissedLanding(p.gait.segments[k], orb)
                qa, dqa = self.miss.shift(t, q, dq, qa, dqa, touching=Fy[self.wi] > F_OFF)
            u, _, x, tau = law.evaluate(0.0, qa, dqa)  # compiled, one state
            self.x_perp = x
            if self.miss is not None and self.miss.reach is not None:
                u = np.asarray(u) + self.miss.reach.servo(x)
            if self.lifted and self.observer.bandwidth > 0:  # off: nothing on the hot path
                comp = self.observer.torque(t, orb.robot, orb.cs, q, dq, joint_torques(self.since, self.stance))
                u = np.asarray(u) + (0.0 if comp is None else comp)
            if not phase.last:
                if self.switch_on == "phase":
                    if orb.signed_phase_one(tau) >= half:
                        return PhaseEnd("ok", "", t, "switch")
                else:  # the plant's own turning point: theta went part of the way, then stopped
                    if armed_at is None:
                        armed_at, t_armed = q[0] + direction * travel, t + ARM_FRACTION * phase.nominal_duration
                    armed = armed or (q[0] - armed_at) * direction >= 0.0 or t >= t_armed
                    if armed and dq[0] * direction <= 0.0:
                        return PhaseEnd("ok", "", t, "switch")
            if not self.lifted and Fy[self.wi] < F_OFF:
                self.lifted = True
            if Fy[self.si] < F_OFF:
                self.unloaded_since = t if self.unloaded_since is None else self.unloaded_since
                if t - self.unloaded_since > AIRBORNE_TIME:
                    return PhaseEnd("fell", f"the stance foot left the ground at t = {self.unloaded_since:.3f} s",
                                    t, "airborne", completed=False)
            else:
                self.unloaded_since = None
            if self.lifted and Fy[self.wi] > F_ON and phase.last:
                return PhaseEnd("ok", "", t, "contact")
            if t > self.t_limit:
                return PhaseEnd("fell", f"no touchdown within 3 nominal single-support times (t = {t:.2f} s)", t,
                                "no touchdown", completed=False)
            end = self._advance(t, now, joint_torques(np.asarray(u), self.stance), label, cancel)
            if end is not None:
                return end

    def touchdown(self, step: StepContext) -> Landing:
        pl = self.plant
        feet = pl.feet()
        v = pl.feet_velocity()
        X, dX = pl.state()
        return Landing(self.time, X, dX, float(feet[self.wi, 0]) - step.swing_x0, float(feet[self.wi, 1]),
                       float(np.linalg.norm(v[self.wi])), "contact")

    def impact(self, step: StepContext) -> Impact:
        meas = self._sample()[2]
        P = self.plan.model.joint_positions(meas.X)
        return Impact(np.array(meas.X, float), np.concatenate([P[0], P[-1]]), float(np.max(np.abs(self.x_perp))))

    def double_support(self, step: StepContext, cancel: threading.Event | None) -> PhaseEnd:
        p, m = self.plan, self.plan.model
        ds_plan = step.double_support
        assert ds_plan is not None  # planned after the impact
        if self.lead_in > 0:
            robot = p.gait.segments[step.segments[-1]].robot  # the stance chain the step ran on
            self.lead = LeadIn(robot, self.stance, ds_plan.plan, self.lead_in,
                               most=max(LEAD_IN_MOST, self.lead_in), off=F_OFF)
        ds = DoubleSupportController(m, ds_plan.plan, mu=p.mu, margin=p.ds_margin, tau_max=p.tau_max)
        self.phase = "DS"
        t_td = self.time
        t_end = t_td + p.ds_duration + p.ds_settle
        self.anchor = self.plant.feet_rolling()
        lead = self.lead
        while True:
            t, now, meas = self._sample()
            if t >= t_end - 1e-12:
                self.lead_time = 0.0 if lead is None else (t - t_td if lead.handed_over is None else lead.handed_over)
                X = self.plant.state()[0]
                e = X - ds_plan.goal
                e[2:] = np.angle(np.exp(1j * e[2:]))
                self.liftoff_error = float(np.max(np.abs(e)))
                return PhaseEnd("ok", "", t, "time")
            s, F = t - t_td, (meas.F_hind, meas.F_front)[self.wi]  # the landed foot's force: how long it runs
            u = None if lead is None else lead.torque(s, meas.X, meas.dX, float(F[1]))
            end = self._advance(t, now, ds.command(s, meas.X, meas.dX).u if u is None else u, "DS", cancel)
            if end is not None:
                return end

    def end_step(self, step: StepContext) -> dict[str, object]:
        return dict(**self.stats.fields(), liftoff_error=self.liftoff_error,
                    missed_landings=0 if self.miss is None else self.miss.misses,
                    reached=self.miss is not None and self.miss.reach is not None, lead_in=self.lead_time)

    def arrays(self) -> dict[str, NDArray]:
        return self.trace.arrays()


def walk_mujoco(
    plan: WalkPlan,
    steps: int = 10,
    *,
    rate: float = 1000.0,
    noise: float = 0.0,
    velocity_noise: float | None = None,
    delay: bool = False,
    seed: int = 0,
    robot_mismatch: RobotParams | None = None,
    push: Push | None = None,
    terrain: list[tuple[float, float, float]] | None = None,
    contact: ContactSettings | None = None,
    record_dt: float = 0.01,
    warm_starts: dict[int, NDArray[np.float64]] | None = None,
    lead_in: float = LEAD_IN,
    unbias_speed: bool | None = None,
    observer: float = 0.0,
    estimate: bool | None = None,
    switch_on: Literal["turning", "phase"] = "turning",
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> WalkResult:
    """Walk ``steps`` steps of ``plan`` in MuJoCo from the gait's first pose (hind foot at the origin).

    Args:
        plan: the walk's design (:func:`semiquad.walk.design_walk`), on the controller's robot.
        rate: control rate [Hz]; the plant's timestep must divide its period.
        noise: std of the Gaussian noise on each measured X entry [rad, m]; velocity_noise: on dX
            [rad/s, m/s] (None: 10 * noise, what differentiating filtered encoders would give).
        delay: the controller sees the previous sample's measurement (one-sample delay).
        unbias_speed: the single-support controller takes the velocity noise's variance off dtheta^2
            (:mod:`semiquad.estimation.noisy_speed`); None: unless it reads the state estimate or the plan
            aims its landings (with the aim it made the walk slip at noise 3e-4, docs/mujoco.md).
        switch_on: where a segment that ends at a constraint switch ends: 'turning' (the plant's measured
            turning point, default) or 'phase' (the model's projected phase at T/2; module docstring).
        estimate: feed the controller the :class:`~semiquad.estimation.state_estimator.StateEstimator`'s
            estimate of X, dX (told the noise levels; the delay compensated) instead of the
            measurement; None: when the sensors are noisy (noise or velocity_noise > 0).
        observer: bandwidth [1/s] of the single supports' disturbance observer
            (:mod:`semiquad.estimation.disturbance_observer`: the torque that cancels the y'' the model
            leaves on a mismatched robot, estimated from the velocities the controller reads); 0: none.
        seed: seeds the noise.
        robot_mismatch: the plant's robot when it is not the controller's (``plan.robot.params``).
        push: a horizontal impulse on the platform; terrain: ground tiles (x0, x1, height) [m].
        contact: MuJoCo contact settings; record_dt: spacing of the time series [s].
        warm_starts: per gait step, the double support plans' lead-in coefficients to start from
            (:func:`~semiquad.walk.phases.plan_double_support`), updated in place;
            None: a copy of ``plan.ds_warm_starts``, left as it was, so that the walk depends only on
            its arguments (SLSQP's result depends on its start: a walk that wrote its plans back
            into the plan would change every later walk of that plan, e.g. a robustness sample's
            result would depend on the samples its worker ran before).
        progress: ``progress(fraction, message)`` once per step; cancel: looked at every 0.1 s of
            simulated time: the walk ends with status 'cancelled' and the steps so far.

    Raises:
        EngineError: a rate the timestep does not divide, steps < 1, observer < 0.
    """
    if int(steps) != steps or steps < 1:
        raise EngineError(f"steps: expected a whole number >= 1, found {steps!r}")
    if switch_on not in ("turning", "phase"):
        raise EngineError(f"switch_on: expected 'turning' or 'phase', found {switch_on!r}")
    if not (observer >= 0 and math.isfinite(observer)):
        raise EngineError(f"observer: expected a bandwidth >= 0 [1/s] (0: none), found {observer!r}")
    params = robot_mismatch or plan.robot.params
    plant = MujocoPlant(params, mu=plan.mu, contact=contact, terrain=terrain)
    if not (rate > 0 and math.isfinite(rate)) or not (noise >= 0 and math.isfinite(noise)):
        raise EngineError(f"rate, noise: expected a rate > 0 [Hz] and a noise std >= 0, found {rate!r}, {noise!r}")
    dt = 1.0 / float(rate)
    sub = dt / plant.timestep
    if not (abs(sub - round(sub)) < 1e-9 and round(sub) >= 1):
        raise EngineError(f"rate: expected a rate whose period is a multiple of the {plant.timestep:g} s "
                          f"timestep, found {rate!r} Hz")
    vnoise = 10.0 * noise if velocity_noise is None else float(velocity_noise)
    estimate = (noise > 0 or vnoise > 0) if estimate is None else bool(estimate)
    unbias_speed = plan.landing_depth == 0 and not estimate if unbias_speed is None else bool(unbias_speed)
    rng = np.random.default_rng(seed)
    X0, dX0 = start_state(plan, params)
    plant.reset(X0, dX0)
    walker = MujocoWalkPlant(plan, plant, dt=dt, rng=rng, noise=noise, velocity_noise=vnoise, delay=delay,
                             estimate=estimate, lead_in=lead_in, unbias=unbias_speed, observer=float(observer),
                             push=push, record_dt=record_dt, switch_on=switch_on)
    settings = dict(steps=int(steps), rate=float(rate), noise=float(noise), velocity_noise=vnoise, delay=bool(delay),
                    seed=int(seed), lead_in=float(lead_in), unbias_speed=bool(unbias_speed),
                    observer=float(observer), estimate=bool(estimate),
                    mismatch=robot_mismatch is not None, terrain=terrain is not None,
                    push=None if push is None else [push.t, push.impulse], timestep=plant.timestep)
    return run_walk(plan, walker, int(steps), warm_starts=warm_starts, settings=settings, progress=progress,
                    cancel=cancel)
