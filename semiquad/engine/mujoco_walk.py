"""The walk in MuJoCo: the library's controllers in the loop of an independent plant.

The plant is :class:`~semiquad.engine.mujoco_plant.MujocoPlant` (compliant contacts, Coulomb
friction, saturating motors). The controller runs at a fixed rate (default 1 kHz) with a
zero-order hold and sees only the measurement (:meth:`MujocoPlant.measure`: X, dX with optional
noise, the feet's contact forces), optionally one sample late. It is the own-model walk's
(:mod:`semiquad.walk.simulate`):

* single support, segment k of the step: :meth:`TransverseController.evaluate` on the stance chain's
  pinned coordinates (:func:`semiquad.walk.stance.stance_coordinates`, eq. 29), torques mapped back
  by :func:`semiquad.walk.stance.joint_torques`. The next segment starts where the projected phase
  reaches T/2 (the moving Poincare section of :mod:`semiquad.walk.single_support`).
* touchdown: in the step's last segment, the swing foot's measured normal force exceeds :data:`F_ON`
  after it has been below :data:`F_OFF` (lift-off seen) in this step: the phase switches from the
  contacts, not the clock. The gait lands at the end of its last segment; a swing foot that brushes
  the ground earlier (after a lift-off from a double support it leaves the ground slowly) is not a
  touchdown. A foot that turns back just above the ground rocks back with the orbit and comes
  again; at its second miss it reaches down (:class:`semiquad.walk.missed_landing.MissedLanding`).
* double support: :class:`semiquad.walk.double_support.DoubleSupportController` on the plan of
  :func:`semiquad.walk.feasible_reference.plan_feasible_reconfiguration` from the measured touchdown pose to
  :func:`semiquad.walk.cycle.holdable_start` of the next step on the measured feet, for
  ``ds_duration + ds_settle`` (the plan's), its first ``lead_in`` seconds (longer while the landed
  foot is off the ground) under :class:`semiquad.walk.lead_in_tracker.LeadIn`; then the next single
  support, its swing foot still down until its contact force vanishes (lift-off, measured).

Statuses: 'fell' (a knee or hip at or below :data:`FALL_HEIGHT`: the ground, as the own model's check;
the links are lines without knee geometry, and the double-support plans keep every joint ``plan.ds_clearance`` (8 mm) up
(:func:`~semiquad.walk.feasible_reference.plan_feasible_reconfiguration`), the stance foot off the ground for
more than :data:`AIRBORNE_TIME`, no touchdown within 3 nominal single-support times, or no double
support plan), 'slipped' (a supporting foot slid more than :data:`SLIP_LIMIT`: its centre's move less what
its sphere's rolling gives, :meth:`MujocoPlant.slide`), 'diverged' (MuJoCo
unstable, or a speed over 1e3), 'cancelled'.

Units: t [s], lengths [m], angles [rad], forces [N], torques [N m], impulses [N s].
"""

from __future__ import annotations

import logging
import math
import threading
import time

import numpy as np
from numpy.typing import NDArray

from semiquad.engine.mujoco_plant import EngineError, Measurement, MujocoPlant
from semiquad.engine.records import PUSH_DURATION, MujocoStep, MujocoWalkResult, Push, Recorder, StepStats
from semiquad.engine.sensing import Sensors
from semiquad.engine.start import start_state
from semiquad.model.floating import Contact
from semiquad.model.mjcf_floating import ContactSettings
from semiquad.model.params import RobotParams
from semiquad.progress import Progress, cancelled, report
from semiquad.walk.closed_chain import DoubleSupportError
from semiquad.walk.cycle import WalkError, holdable_start
from semiquad.walk.disturbance_observer import SupportObserver
from semiquad.walk.double_support import DoubleSupportController
from semiquad.walk.feasible_reference import plan_feasible_reconfiguration
from semiquad.walk.lead_in_tracker import LeadIn
from semiquad.walk.missed_landing import MissedLanding
from semiquad.walk.noisy_speed import theta_speed_variance, unbiased_speed
from semiquad.walk.plan import WalkPlan
from semiquad.walk.stance import joint_torques, stance_floats
from semiquad.walk.state_estimator import StateEstimator

log = logging.getLogger(__name__)

F_ON = 1.0  # [N]: a foot is in contact above this normal force
F_OFF = 0.05  # [N]: and has lifted off below this one
FALL_HEIGHT = 0.0  # [m]: a knee or hip this low has reached the ground
AIRBORNE_TIME = 0.02  # [s]: the stance foot unloaded this long has left the ground
SLIP_LIMIT = 0.005  # [m]: a supporting foot that slides this far has slipped
LEAD_IN = 0.1  # [s]: the first part of each double support run by the lead-in tracker (semiquad.walk.lead_in_tracker)
LEAD_IN_MOST = 1.2  # [s]: and how long it may run while the landed foot is off the ground (LeadIn)
MAX_SPEED = 1e3


class _Stop(Exception):
    def __init__(self, status: str, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


class _Walker:
    """The phase machine of one MuJoCo walk (module docstring)."""

    def __init__(self, plan: WalkPlan, plant: MujocoPlant, dt: float, steps: int,
                 warm_starts: dict[int, NDArray[np.float64]], lead_in: float, velocity_noise: float, unbias: bool,
                 observer: float):
        self.plan, self.plant, self.dt, self.n_steps = plan, plant, dt, steps
        self.observer = SupportObserver(observer, dt)  # semiquad.walk.disturbance_observer
        self.since = np.zeros(4)  # the joint torques applied from the previous measurement to this one
        self.velocity_noise, self.unbias = velocity_noise, unbias
        self.lead_in = float(lead_in)
        self.lead: LeadIn | None = None
        self.warm = warm_starts
        self.steps: list[MujocoStep] = []
        self.n = 0
        self.touchdowns = 0  # touchdowns reached (a step whose double support failed counts too)
        self.rec = Recorder()
        self.plan_wall = 0.0  # [s] wall time of the double-support plans (SLSQP), part of the DS samples' time

    # --- phases -----------------------------------------------------------------------------------

    def start_single(self, t: float, meas: Measurement) -> None:
        p = self.plan
        self.gs = self.n % len(p.steps)
        self.stance = p.stances[self.gs]
        self.segs = p.steps[self.gs]
        self.j = 0
        self.phase = "SS"
        self.t_start = t
        feet = self.plant.feet()
        self.si, self.wi = (0, 1) if self.stance == "hind" else (1, 0)
        self.swing_x0 = float(feet[self.wi, 0])
        self.anchor = self.plant.feet_rolling()
        F = (meas.F_hind, meas.F_front)
        self.lifted = F[self.wi][1] < F_OFF
        self.unloaded_since: float | None = None
        self.switches: list[float] = []
        self.stats = StepStats(self.plant.tau_max, F_ON)
        self.t_limit = t + 3.0 * p.nominal_single_support_time(self.gs)
        self.x_perp = np.zeros(2 * p.robot.n - 1)
        self.speed_var = theta_speed_variance(self.stance, self.velocity_noise) if self.unbias else 0.0
        self.miss: MissedLanding | None = None
        self.observer.start()

    def start_double(self, t: float, meas: Measurement) -> None:
        p, m = self.plan, self.plan.model
        P = m.joint_positions(meas.X)
        feet = np.concatenate([P[0], P[-1]])
        nxt = (self.gs + 1) % len(p.steps)
        t0 = time.perf_counter()
        try:
            goal = holdable_start(p.cycle, nxt, feet)
            fr = plan_feasible_reconfiguration(
                m, meas.X, goal, duration=p.ds_duration, mu=p.mu, clearance=p.ds_clearance,
                warm_start=self.warm.get(nxt)
            )
            self.warm[nxt] = fr.coefficients
            ds_plan = fr.plan
        except (DoubleSupportError, WalkError) as e:
            raise _Stop("fell", f"step {self.n}: no double support plan from the touchdown pose ({e})") from None
        if self.lead_in > 0:
            robot = p.gait.segments[self.segs[-1]].robot  # the stance chain the step ran on
            self.lead = LeadIn(robot, self.stance, ds_plan, self.lead_in, most=max(LEAD_IN_MOST, self.lead_in),
                               off=F_OFF)
        self.plan_wall += time.perf_counter() - t0
        self.ds = DoubleSupportController(m, ds_plan, mu=p.mu, margin=p.ds_margin, tau_max=p.tau_max)
        self.phase = "DS"
        self.t_td = t
        self.t_ds_end = t + p.ds_duration + p.ds_settle
        self.anchor = self.plant.feet_rolling()

    def contact_mode(self) -> Contact:
        """The feet the plant stands on now, as the controller sees it."""
        return self.stance if self.phase == "SS" and self.lifted else "double"

    # --- one control sample -----------------------------------------------------------------------

    def torque(self, t: float, meas: Measurement) -> NDArray[np.float64]:
        """The controller's torque at sample time t from the measurement; switches phases."""
        if self.phase == "DS":
            if t >= self.t_ds_end - 1e-12:
                self.end_step(t)
                self.n += 1
                if self.n >= self.n_steps:
                    raise _Stop("ok", f"{self.n_steps} steps walked")
                self.start_single(t, meas)
            else:
                s, lead, F = t - self.t_td, self.lead, (meas.F_hind, meas.F_front)[self.wi]  # the landed foot's
                u = None if lead is None else lead.torque(s, meas.X, meas.dX, float(F[1]))  # force: how long it runs
                return self.ds.command(s, meas.X, meas.dX).u if u is None else u
        p = self.plan
        k = self.segs[self.j]
        ctrl = p.controllers[k]
        orb = ctrl.orbit
        q, dq = stance_floats(meas.X.tolist(), meas.dX.tolist(), self.stance, float(orb.theta0))
        dqf = unbiased_speed(dq, self.speed_var, orb.cs.dq_dtheta(q[0])) if self.speed_var else dq  # noisy_speed
        aim = p.landing(k)
        qa, dqa = (np.array(q), np.array(dqf)) if aim is None else aim.shift(q, dqf)
        Fy = (float(meas.F_hind[1]), float(meas.F_front[1]))
        if self.lifted and self.j == len(self.segs) - 1:  # semiquad.walk.missed_landing
            self.miss = self.miss or MissedLanding(p.gait.segments[k], orb)
            qa, dqa = self.miss.shift(t, q, dq, qa, dqa, touching=Fy[self.wi] > F_OFF)
        u, _, x, tau = (p.schedule(k) or ctrl).evaluate(0.0, qa, dqa)  # compiled, one state
        self.x_perp = x
        if self.miss is not None and self.miss.reach is not None:
            u = np.asarray(u) + self.miss.reach.servo(x)
        if self.lifted and self.observer.bandwidth > 0:  # off: nothing on the hot path
            comp = self.observer.torque(t, orb.robot, orb.cs, q, dq, joint_torques(self.since, self.stance))
            u = np.asarray(u) + (0.0 if comp is None else comp)
        if orb.signed_phase_one(tau) >= 0.5 * orb.period and self.j < len(self.segs) - 1:
            self.j += 1
            self.switches.append(t)
            return self.torque(t, meas)
        if not self.lifted and Fy[self.wi] < F_OFF:
            self.lifted = True
        if Fy[self.si] < F_OFF:
            self.unloaded_since = t if self.unloaded_since is None else self.unloaded_since
            if t - self.unloaded_since > AIRBORNE_TIME:
                raise _Stop("fell",
                            f"step {self.n}: the stance foot left the ground at t = {self.unloaded_since:.3f} s")
        else:
            self.unloaded_since = None
        if self.lifted and Fy[self.wi] > F_ON and self.j == len(self.segs) - 1:
            self.touchdown(t, meas)
            return self.torque(t, meas)
        if t > self.t_limit:
            raise _Stop("fell", f"step {self.n}: no touchdown within 3 nominal single-support times (t = {t:.2f} s)")
        return joint_torques(np.asarray(u), self.stance)

    def touchdown(self, t: float, meas: Measurement) -> None:
        self.touchdowns += 1
        feet = self.plant.feet()
        v = self.plant.feet_velocity()
        self.pending = dict(
            index=self.n, stance=self.stance, t_start=self.t_start, t_touchdown=t,
            step_length=float(feet[self.wi, 0]) - self.swing_x0,
            nominal_step_length=float(self.plan.gait.step_lengths[self.gs]),
            impact_speed=float(np.linalg.norm(v[self.wi])),
            x_perp_touchdown=float(np.max(np.abs(self.x_perp))), segment_switches=tuple(self.switches),
            missed_landings=0 if self.miss is None else self.miss.misses,
            reached=self.miss is not None and self.miss.reach is not None,
        )
        self.start_double(t, meas)

    def observe(self, t: float, meas: Measurement, u: NDArray[np.float64]) -> None:
        """Per-sample checks on the true state and the step's statistics; u: the applied torques."""
        pl = self.plant
        why = pl.unstable(MAX_SPEED)
        if why is not None:
            raise _Stop("diverged", f"step {self.n}, t = {t:.3f} s: {why}")
        if pl.lowest_joint() < FALL_HEIGHT:
            raise _Stop("fell", f"step {self.n}, t = {t:.3f} s: a knee or hip reached the ground")
        sl = pl.slide(self.anchor)  # rolling of the foot spheres excluded
        drift = abs(sl[self.si]) if self.phase == "SS" else max(abs(sl[0]), abs(sl[1]))
        if drift > SLIP_LIMIT:
            raise _Stop("slipped", f"step {self.n}, t = {t:.3f} s: a supporting foot slid {1e3 * drift:.1f} mm")
        self.stats.add(drift, meas.F_hind, meas.F_front, u)

    def end_step(self, t: float) -> None:
        """Close the pending step's record at the end of its double support (time t)."""
        self.steps.append(MujocoStep(
            **self.pending, **self.stats.fields(),  # type: ignore[arg-type]  # the fields by name
            t_end=t,
            lead_in=0.0 if self.lead is None else (t - self.t_td if self.lead.handed_over is None
                                                   else self.lead.handed_over),
        ))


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
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
) -> MujocoWalkResult:
    """Walk ``steps`` steps of ``plan`` in MuJoCo from the gait's first pose (hind foot at the origin).

    Args:
        plan: the walk's design (:func:`semiquad.walk.design_walk`), on the controller's robot.
        rate: control rate [Hz]; the plant's timestep must divide its period.
        noise: std of the Gaussian noise on each measured X entry [rad, m]; velocity_noise: on dX
            [rad/s, m/s] (None: 10 * noise, what differentiating filtered encoders would give).
        delay: the controller sees the previous sample's measurement (one-sample delay).
        unbias_speed: the single-support controller takes the velocity noise's variance off dtheta^2
            (:mod:`semiquad.walk.noisy_speed`); None: unless it reads the state estimate or the plan
            aims its landings (with the aim it made the walk slip at noise 3e-4, docs/mujoco.md).
        estimate: feed the controller the :class:`~semiquad.walk.state_estimator.StateEstimator`'s
            estimate of X, dX (told the noise levels; the delay compensated) instead of the
            measurement; None: when the sensors are noisy (noise or velocity_noise > 0).
        observer: bandwidth [1/s] of the single supports' disturbance observer
            (:mod:`semiquad.walk.disturbance_observer`: the torque that cancels the y'' the model
            leaves on a mismatched robot, estimated from the velocities the controller reads); 0: none.
        seed: seeds the noise.
        robot_mismatch: the plant's robot when it is not the controller's (``plan.robot.params``).
        push: a horizontal impulse on the platform; terrain: ground tiles (x0, x1, height) [m].
        contact: MuJoCo contact settings; record_dt: spacing of the time series [s].
        warm_starts: per gait step, the double support plans' lead-in coefficients to start from
            (:func:`~semiquad.walk.feasible_reference.plan_feasible_reconfiguration`), updated in place;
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
    w = _Walker(plan, plant, dt, int(steps), dict(plan.ds_warm_starts) if warm_starts is None else warm_starts,
                lead_in, vnoise, unbias_speed, float(observer))
    settings = dict(steps=int(steps), rate=float(rate), noise=float(noise), velocity_noise=vnoise, delay=bool(delay),
                    seed=int(seed), lead_in=float(lead_in), unbias_speed=bool(unbias_speed),
                    observer=float(observer), estimate=bool(estimate),
                    mismatch=robot_mismatch is not None, terrain=terrain is not None,
                    push=None if push is None else [push.t, push.impulse], timestep=plant.timestep)
    every = max(1, round(record_dt / dt))
    status, reason = "ok", ""
    wall = time.perf_counter()
    meas = plant.measure(rng, noise, vnoise)
    w.start_single(0.0, meas)
    est = StateEstimator(plan.model, dt, noise=max(noise, 1e-6), velocity_noise=max(vnoise, 1e-5)) if estimate else None
    sensors = Sensors(plant, rng, noise, vnoise, delay, est, meas)
    i = 0
    report(progress, 0.0, f"step 1 of {steps}")
    clock = time.perf_counter
    spent = [0.0, 0.0]  # wall time of the single- and the double-support samples [s]
    count = [0, 0]
    last = clock()
    try:
        while True:
            t = i * dt
            now, seen = sensors.sample(w.contact_mode())
            w.since = sensors.since()
            n_before = w.n
            u = w.torque(t, seen)
            if w.n != n_before:
                report(progress, w.n / steps, f"step {w.n + 1} of {steps}")
            f = push.impulse / PUSH_DURATION if push is not None and push.t <= t < push.t + PUSH_DURATION else 0.0
            u = plant.advance(u, dt, f)
            sensors.applied(u)
            w.observe(t, now, u)
            if i % every == 0:
                w.rec.add(t, plant.state()[0], u, now.F_hind, now.F_front,
                          "DS" if w.phase == "DS" else f"SS {plan.gait.segments[w.segs[w.j]].label}")
            i += 1
            ds = w.phase == "DS"
            now_wall = clock()
            spent[ds] += now_wall - last
            count[ds] += 1
            last = now_wall
            if i % 100 == 0 and cancelled(cancel):
                raise _Stop("cancelled", f"cancelled at t = {t:.2f} s")
    except _Stop as stop:
        status, reason = stop.status, stop.reason
    wall = time.perf_counter() - wall
    if status == "ok":
        report(progress, 1.0, reason)
    log.info("MuJoCo walk: %s (%s), %d steps, %.1f s simulated in %.1f s", status, reason, len(w.steps), i * dt, wall)
    return MujocoWalkResult(
        steps=tuple(w.steps), status=status, reason=reason,  # type: ignore[arg-type]
        **w.rec.arrays(), sim_time=i * dt, wall_time=wall, settings=settings,
        touchdowns=w.touchdowns, timing={
            "single_support_sim": count[0] * dt, "single_support_wall": spent[0],
            "double_support_sim": count[1] * dt, "double_support_wall": spent[1] - w.plan_wall,
            "double_support_planning_wall": w.plan_wall},
    )
