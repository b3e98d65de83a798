"""The MuJoCo walk loop as it ran before its speed work (issue 15, branch mjspeed): the plant's
per-contact ``mj_contactForce`` loop, numpy per sample, records appended per sample. A frozen copy of
semiquad/engine/mujoco_walk.py and mujoco_plant.py at ba603c8 (docstrings trimmed): the reference that
the optimised loop must reproduce (tests/test_mujoco_speed.py), and the "before" of
``python -m benchmarks mujoco``. Changed from the copy: only the per-phase wall times
(``MujocoWalkResult.timing``, one clock reading per sample, as the optimised loop's)."""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.engine.mujoco_plant import Measurement
from semiquad.engine.mujoco_walk import EngineError, start_state
from semiquad.engine.records import MujocoStep, MujocoWalkResult
from semiquad.model.mjcf_floating import QPOS_OF_X, ContactSettings, floating_mjcf
from semiquad.model.params import RobotParams
from semiquad.progress import Progress, cancelled, report
from semiquad.walk.closed_chain import DoubleSupportError
from semiquad.walk.cycle import WalkError, holdable_start
from semiquad.walk.double_support import DoubleSupportController
from semiquad.walk.feasible_reference import plan_feasible_reconfiguration
from semiquad.walk.plan import WalkPlan
from semiquad.walk.stance import joint_torques, on_branch, stance_coordinates

log = logging.getLogger(__name__)


def _mujoco():
    return mujoco


class ReferencePlant:
    """The MuJoCo model and data of one robot (possibly not the controller's), on given ground.

    Args:
        params: the plant's robot (5 links). mu: friction coefficient.
        contact: contact settings (:class:`~semiquad.model.mjcf_floating.ContactSettings`).
        terrain: ground tiles (x_start, x_end, height) [m], None for flat ground at height 0.
    """

    def __init__(
        self,
        params: RobotParams,
        *,
        mu: float = 0.6,
        contact: ContactSettings | None = None,
        terrain: list[tuple[float, float, float]] | None = None,
    ):
        mj = _mujoco()
        self._mj = mj
        self.contact = contact or ContactSettings()
        self.xml = floating_mjcf(params, mu=mu, contact=self.contact, terrain=terrain)
        self.model = mj.MjModel.from_xml_string(self.xml)
        self.data = mj.MjData(self.model)
        self.params = params
        m = self.model
        self._feet = (m.geom("hind_foot").id, m.geom("front_foot").id)
        self._foot_sites = np.array([m.site("hind_foot").id, m.site("front_foot").id])
        # joint points P1..P4 (knees and hips) are the origins of these bodies
        self._joint_bodies = np.array([m.body(b).id for b in ("hind_shin", "hind_thigh", "front_thigh", "front_shin")])
        self._platform = m.body("platform").id
        self._f6 = np.zeros(6)
        self.tau_max = params.limits.tau_max

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, X: npt.ArrayLike, dX: npt.ArrayLike) -> None:
        """Put the plant at state (X, dX) (7,) at t = 0."""
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        self.data.qpos[:] = np.asarray(X, dtype=float)[QPOS_OF_X]
        self.data.qvel[:] = np.asarray(dX, dtype=float)[QPOS_OF_X]
        mj.mj_forward(self.model, self.data)

    def state(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The true state X, dX (7,)."""
        return self.data.qpos[QPOS_OF_X].copy(), self.data.qvel[QPOS_OF_X].copy()

    def feet(self) -> NDArray[np.float64]:
        """True foot points [[x, y] hind, [x, y] front] (2, 2) [m]."""
        return self.data.site_xpos[self._foot_sites][:, [0, 2]].copy()

    def feet_velocity(self) -> NDArray[np.float64]:
        """True foot point velocities (2, 2) [m/s]."""
        mj = self._mj
        out = np.zeros((2, 2))
        v = np.zeros(6)
        for i, s in enumerate(self._foot_sites):
            mj.mj_objectVelocity(self.model, self.data, mj.mjtObj.mjOBJ_SITE, int(s), v, 0)
            out[i] = v[[3, 5]]
        return out

    def lowest_joint(self) -> float:
        """Height of the lowest knee or hip P1..P4 [m]."""
        return float(np.min(self.data.xpos[self._joint_bodies, 2]))

    def foot_forces(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Ground reactions on the hind and the front foot [Fx, Fy] (2,) each [N], from MuJoCo's contacts."""
        mj, d = self._mj, self.data
        F = [np.zeros(2), np.zeros(2)]
        for i in range(d.ncon):
            c = d.contact[i]
            for k, g in enumerate(self._feet):
                if c.geom1 == g or c.geom2 == g:
                    mj.mj_contactForce(self.model, d, i, self._f6)
                    w = c.frame.reshape(3, 3).T @ self._f6[:3]  # the force in world axes
                    # the force on geom2 from geom1; the ground pushes the foot up
                    if w[2] < 0:
                        w = -w
                    F[k] += w[[0, 2]]
        return F[0], F[1]

    def measure(self, rng: np.random.Generator | None = None, noise: float = 0.0,
                velocity_noise: float = 0.0) -> Measurement:
        """The sensors now: X, dX plus N(0, noise) and N(0, velocity_noise) (with ``rng``), the contacts."""
        X, dX = self.state()
        if rng is not None and noise > 0:
            X = X + rng.normal(0.0, noise, 7)
        if rng is not None and velocity_noise > 0:
            dX = dX + rng.normal(0.0, velocity_noise, 7)
        Fh, Ff = self.foot_forces()
        return Measurement(self.time, X, dX, Fh, Ff)

    def advance(self, u: npt.ArrayLike, duration: float, push: float = 0.0) -> NDArray[np.float64]:
        """Apply joint torques u (qh1..qh4) (4,) [N m], saturated at the robot file's tau_max, and a
        horizontal force ``push`` [N] on the platform, for ``duration`` [s] (zero-order hold);
        returns the applied (saturated) torques."""
        u = np.asarray(u, dtype=float)
        if self.tau_max is not None:
            u = np.clip(u, -self.tau_max, self.tau_max)
        self.data.ctrl[:] = u
        self.data.xfrc_applied[self._platform, 0] = push
        n = max(1, round(duration / self.timestep))
        self._mj.mj_step(self.model, self.data, n)
        return u

    def unstable(self) -> str | None:
        """Why the simulation is no longer trustworthy (non-finite state, MuJoCo's instability
        warning), or None."""
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "the state is not finite"
        if d.warning[self._mj.mjtWarning.mjWARN_BADQACC].number > 0:
            return "MuJoCo reported an unstable acceleration"
        return None


F_ON = 1.0  # [N]: a foot is in contact above this normal force
F_OFF = 0.05  # [N]: and has lifted off below this one
FALL_HEIGHT = 0.0  # [m]: a knee or hip this low has reached the ground
AIRBORNE_TIME = 0.02  # [s]: the stance foot unloaded this long has left the ground
SLIP_LIMIT = 0.005  # [m]: a supporting foot that drifts this far has slipped
PUSH_DURATION = 0.05  # [s]: a push's impulse is spread over this long
MAX_SPEED = 1e3


@dataclass(frozen=True)
class Push:
    """A horizontal impulse [N s] on the platform, starting at time t [s] (over PUSH_DURATION)."""

    t: float
    impulse: float


class _Stop(Exception):
    def __init__(self, status: str, reason: str):
        super().__init__(reason)
        self.status, self.reason = status, reason


class _Walker:
    """The phase machine of one MuJoCo walk (module docstring)."""

    def __init__(self, plan: WalkPlan, plant: ReferencePlant, dt: float, steps: int,
                 warm_starts: dict[int, NDArray[np.float64]]):
        self.plan, self.plant, self.dt, self.n_steps = plan, plant, dt, steps
        self.warm = warm_starts
        self.steps: list[MujocoStep] = []
        self.n = 0
        self.touchdowns = 0  # touchdowns reached (a step whose double support failed counts too)
        self.rec: dict[str, list] = {k: [] for k in ("t", "X", "u", "Fh", "Ff", "ph")}
        self.plan_wall = 0.0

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
        self.anchor = feet.copy()
        F = (meas.F_hind, meas.F_front)
        self.lifted = F[self.wi][1] < F_OFF
        self.unloaded_since: float | None = None
        self.switches: list[float] = []
        self.stats = dict(slip=0.0, fr=0.0, umax=0.0, sat=0, k=0)
        self.t_limit = t + 3.0 * p.nominal_single_support_time(self.gs)
        self.x_perp = np.zeros(2 * p.robot.n - 1)

    def start_double(self, t: float, meas: Measurement) -> None:
        p, m = self.plan, self.plan.model
        P = m.joint_positions(meas.X)
        feet = np.concatenate([P[0], P[-1]])
        nxt = (self.gs + 1) % len(p.steps)
        t0 = time.perf_counter()
        try:
            goal = holdable_start(p.cycle, nxt, feet)
            fr = plan_feasible_reconfiguration(
                m, meas.X, goal, duration=p.ds_duration, mu=p.mu, warm_start=self.warm.get(nxt)
            )
            self.warm[nxt] = fr.coefficients
            ds_plan = fr.plan
        except (DoubleSupportError, WalkError) as e:
            raise _Stop("fell", f"step {self.n}: no double support plan from the touchdown pose ({e})") from None
        self.plan_wall += time.perf_counter() - t0
        self.ds = DoubleSupportController(m, ds_plan, mu=p.mu, margin=p.ds_margin, tau_max=p.tau_max)
        self.phase = "DS"
        self.t_td = t
        self.t_ds_end = t + p.ds_duration + p.ds_settle
        self.anchor = self.plant.feet()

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
                return self.ds.command(t - self.t_td, meas.X, meas.dX).u
        p = self.plan
        k = self.segs[self.j]
        ctrl = p.controllers[k]
        orb = ctrl.orbit
        q, dq = stance_coordinates(meas.X, meas.dX, self.stance)
        q = on_branch(q, orb.theta0)
        u, _, x, tau = (p.schedule(k) or ctrl).evaluate(0.0, q, dq)  # the compiled one-state path
        self.x_perp = x
        if float(orb.signed_phase(tau)) >= 0.5 * orb.period and self.j < len(self.segs) - 1:
            self.j += 1
            self.switches.append(t)
            return self.torque(t, meas)
        F = (meas.F_hind, meas.F_front)
        if not self.lifted and F[self.wi][1] < F_OFF:
            self.lifted = True
        if F[self.si][1] < F_OFF:
            self.unloaded_since = t if self.unloaded_since is None else self.unloaded_since
            if t - self.unloaded_since > AIRBORNE_TIME:
                raise _Stop("fell",
                            f"step {self.n}: the stance foot left the ground at t = {self.unloaded_since:.3f} s")
        else:
            self.unloaded_since = None
        if self.lifted and F[self.wi][1] > F_ON and self.j == len(self.segs) - 1:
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
        )
        self.start_double(t, meas)

    def observe(self, t: float, meas: Measurement, u: NDArray[np.float64], tau_max) -> None:
        """Per-sample checks on the true state and the step's statistics."""
        pl = self.plant
        why = pl.unstable()
        if why is not None or np.max(np.abs(pl.data.qvel)) > MAX_SPEED:
            raise _Stop("diverged", f"step {self.n}, t = {t:.3f} s: {why or 'a speed passed 1e3'}")
        if pl.lowest_joint() < FALL_HEIGHT:
            raise _Stop("fell", f"step {self.n}, t = {t:.3f} s: a knee or hip reached the ground")
        feet = pl.feet()
        held = (self.si,) if self.phase == "SS" else (0, 1)
        drift = max(abs(float(feet[i, 0] - self.anchor[i, 0])) for i in held)
        if drift > SLIP_LIMIT:
            raise _Stop("slipped", f"step {self.n}, t = {t:.3f} s: a supporting foot slid {1e3 * drift:.1f} mm")
        s = self.stats
        s["slip"] = max(s["slip"], drift)
        for F in (meas.F_hind, meas.F_front):
            if F[1] > F_ON:
                s["fr"] = max(s["fr"], abs(F[0]) / F[1])
        s["umax"] = max(s["umax"], float(np.max(np.abs(u))))
        s["k"] += 1
        if tau_max is not None and np.any(np.abs(u) >= tau_max - 1e-12):
            s["sat"] += 1

    def end_step(self, t: float) -> None:
        """Close the pending step's record at the end of its double support (time t)."""
        s = self.stats
        self.steps.append(MujocoStep(
            **self.pending,  # type: ignore[arg-type]  # the fields recorded at touchdown, by name
            t_end=t, stance_slip=s["slip"], max_friction_ratio=s["fr"], max_torque=s["umax"],
            saturated=s["sat"] / max(s["k"], 1),
        ))


def walk_mujoco_reference(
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
        EngineError: a rate the timestep does not divide, steps < 1.
    """
    if int(steps) != steps or steps < 1:
        raise EngineError(f"steps: expected a whole number >= 1, found {steps!r}")
    params = robot_mismatch or plan.robot.params
    plant = ReferencePlant(params, mu=plan.mu, contact=contact, terrain=terrain)
    dt = 1.0 / float(rate)
    sub = dt / plant.timestep
    if not (rate > 0 and abs(sub - round(sub)) < 1e-9 and round(sub) >= 1):
        raise EngineError(f"rate: expected a rate whose period is a multiple of the {plant.timestep:g} s "
                          f"timestep, found {rate!r} Hz")
    vnoise = 10.0 * noise if velocity_noise is None else float(velocity_noise)
    rng = np.random.default_rng(seed)
    X0, dX0 = start_state(plan, params)
    plant.reset(X0, dX0)
    w = _Walker(plan, plant, dt, int(steps), dict(plan.ds_warm_starts) if warm_starts is None else warm_starts)
    settings = dict(steps=int(steps), rate=float(rate), noise=float(noise), velocity_noise=vnoise, delay=bool(delay),
                    seed=int(seed), mismatch=robot_mismatch is not None, terrain=terrain is not None,
                    push=None if push is None else [push.t, push.impulse], timestep=plant.timestep)
    every = max(1, round(record_dt / dt))
    status, reason = "ok", ""
    wall = time.perf_counter()
    meas = plant.measure(rng, noise, vnoise)
    w.start_single(0.0, meas)
    prev = meas
    i = 0
    report(progress, 0.0, f"step 1 of {steps}")
    clock = time.perf_counter
    spent = [0.0, 0.0]
    count = [0, 0]
    last = clock()
    try:
        while True:
            t = i * dt
            now = plant.measure(rng, noise, vnoise)
            seen = prev if delay else now
            prev = now
            n_before = w.n
            u = w.torque(t, seen)
            if w.n != n_before:
                report(progress, w.n / steps, f"step {w.n + 1} of {steps}")
            f = push.impulse / PUSH_DURATION if push is not None and push.t <= t < push.t + PUSH_DURATION else 0.0
            u = plant.advance(u, dt, f)
            w.observe(t, now, u, plant.tau_max)
            if i % every == 0:
                r = w.rec
                r["t"].append(t)
                r["X"].append(plant.state()[0])
                r["u"].append(u)
                r["Fh"].append(now.F_hind)
                r["Ff"].append(now.F_front)
                r["ph"].append("DS" if w.phase == "DS" else f"SS {plan.gait.segments[w.segs[w.j]].label}")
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
    r = w.rec
    return MujocoWalkResult(
        steps=tuple(w.steps), status=status, reason=reason,  # type: ignore[arg-type]
        t=np.array(r["t"]), X=np.array(r["X"]).reshape(-1, 7), u=np.array(r["u"]).reshape(-1, 4),
        F_hind=np.array(r["Fh"]).reshape(-1, 2), F_front=np.array(r["Ff"]).reshape(-1, 2),
        phase=np.array(r["ph"], dtype=str), sim_time=i * dt, wall_time=wall, settings=settings,
        touchdowns=w.touchdowns, timing={
            "single_support_sim": count[0] * dt, "single_support_wall": spent[0],
            "double_support_sim": count[1] * dt, "double_support_wall": spent[1] - w.plan_wall,
            "double_support_planning_wall": w.plan_wall},
    )
