"""The floating robot in MuJoCo as a plant: set torques, advance one control period, read sensors.

Nothing of the project's own integrator is used: the plant is the MJCF of
:mod:`semiquad.model.mjcf_floating` stepped by ``mujoco.mj_step``. What the controller may read
(:meth:`MujocoPlant.measure`) is what a robot measures: the state X, dX (eq. 29's coordinates: joint
encoders and an IMU / state estimator for the base) with optional Gaussian noise, and each foot's
ground reaction from MuJoCo's contact forces. The true state (:meth:`MujocoPlant.state`) and the
foot points are for the records and the fall checks only.

Units: t [s], lengths [m], angles [rad], forces [N], torques [N m], impulses [N s].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import EngineError
from semiquad.model.mjcf_floating import QPOS_OF_X, SENSOR_NAMES, ContactSettings, floating_mjcf
from semiquad.model.params import RobotParams


def _mujoco():
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - mujoco is a dependency
        raise EngineError(f"the MuJoCo engine needs the 'mujoco' package: {e}") from None
    return mujoco


class Measurement(NamedTuple):
    """One sample of the sensors: t [s]; X, dX (7,) [m, rad, m/s, rad/s]; F_hind, F_front (2,) [N]:
    the ground reaction on each foot (x forward, y up), zero without contact."""

    t: float
    X: NDArray[np.float64]
    dX: NDArray[np.float64]
    F_hind: NDArray[np.float64]
    F_front: NDArray[np.float64]


class MujocoPlant:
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
        self._foot_sites = np.array([m.site("hind_foot").id, m.site("front_foot").id])
        self._radius = float(self.contact.foot_radius)
        self._platform = m.body("platform").id
        self._badqacc = int(mj.mjtWarning.mjWARN_BADQACC)
        self._tau = None if params.limits.tau_max is None else np.asarray(params.limits.tau_max, dtype=float)
        self._tau_list = None if self._tau is None else self._tau.tolist()
        self._tau_uniform = self._tau_list is not None and len(set(self._tau_list)) == 1
        self._f6 = np.zeros(6)
        # mj_contactForce is then efc_force[adr : adr + dim] (no pyramid to decode, no adhesion to subtract)
        self._direct = (int(m.opt.cone) == int(mj.mjtCone.mjCONE_ELLIPTIC) and not np.any(m.geom_adhesion)
                        and not np.any(m.pair_adhesion))
        adr = [int(m.sensor(name).adr[0]) for name in SENSOR_NAMES]
        if adr != list(range(0, 3 * len(SENSOR_NAMES), 3)):  # the readout's slices below rely on it
            raise EngineError(f"the floating MJCF's sensors: expected {SENSOR_NAMES} of 3 values each in this "
                              f"order, found addresses {adr}")
        at = {name: 3 * i for i, name in enumerate(SENSOR_NAMES)}  # sensordata's slices, from the names
        self._forces = slice(at["hind_contact"], at["front_contact"] + 3)
        self._joints = slice(at["P1"], at["P4"] + 3)
        self._rolling = slice(at["hind_foot_point"], at["front_shin_z"] + 3)

    @property
    def tau_max(self) -> NDArray[np.float64] | None:
        """The motors' torque limits (4,) [N m] (the robot file's), or None."""
        return self._tau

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

    def feet_rolling(self) -> tuple[float, float, float, float]:
        """Each foot's centre x and its body's rotation about +y, (x_hind, beta_hind, x_front, beta_front)
        [m, rad]: a foot sphere of radius r that rolls without sliding moves its centre by r dbeta, so
        dx - r dbeta (beta's change wrapped) is how far it slid. From the sensors (the feet's points,
        the shins' x and z axes: beta = atan2(z_x, x_x), xmat's first row)."""
        s = self.data.sensordata[self._rolling].tolist()  # hind, front foot point; hind shin x, z; front shin x, z
        return (s[0], math.atan2(s[9], s[6]), s[3], math.atan2(s[15], s[12]))

    def slide(self, anchor: tuple[float, float, float, float]) -> tuple[float, float]:
        """How far each foot (hind, front) slid since :meth:`feet_rolling` read ``anchor`` [m]: its
        centre's move less what rolling gives (the spheres roll as the shins turn: 2 mm x 2 rad in a
        double support)."""
        now = self.feet_rolling()
        r = self._radius
        return tuple(  # type: ignore[return-value]
            (now[k] - anchor[k]) - r * math.remainder(now[k + 1] - anchor[k + 1], 2 * math.pi) for k in (0, 2))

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
        """Height of the lowest knee or hip P1..P4 [m] (from the sensors)."""
        s = self.data.sensordata[self._joints].tolist()  # P1..P4, (x, y, z) each
        return min(s[2], s[5], s[8], s[11])

    def contact_forces(self) -> NDArray[np.float64]:
        """Each contact's force on its foot in world axes (x, y, z) (ncon, 3) [N], from MuJoCo's constraint
        forces (``efc_force`` in the contact frame, as ``mj_contactForce`` reads them), turned so that it
        pushes up (the force on geom2 from geom1, negated where that points down). Per contact, for
        diagnostics and as the sensors' cross-check; the loop reads :meth:`foot_forces_floats`."""
        d = self.data
        out = np.zeros((d.ncon, 3))
        for i in range(d.ncon):
            w = np.array(self._contact_force(i, d.contact.efc_address[i], d.contact.dim[i],
                                             d.contact.frame[i].tolist()))
            out[i] = -w if w[2] < 0 else w
        return out

    def _contact_force(self, i: int, adr: int, dim: int, fr: list[float]) -> tuple[float, float, float]:
        """Contact i's force in world axes (frame^T f, the contact frame's rows being its axes), plain floats."""
        if adr < 0:
            return 0.0, 0.0, 0.0
        if self._direct:
            f = self.data.efc_force[adr : adr + min(dim, 3)].tolist() + [0.0, 0.0]
        else:
            self._mj.mj_contactForce(self.model, self.data, i, self._f6)
            f = self._f6[:3].tolist()
        f0, f1, f2 = f[0], f[1], f[2]
        return (fr[0] * f0 + fr[3] * f1 + fr[6] * f2, fr[1] * f0 + fr[4] * f1 + fr[7] * f2,
                fr[2] * f0 + fr[5] * f1 + fr[8] * f2)

    def foot_forces_floats(self) -> tuple[float, float, float, float]:
        """Ground reactions (Fx_hind, Fy_hind, Fx_front, Fy_front) [N] as :meth:`foot_forces`, plain floats:
        MuJoCo's contact sensors (each foot's net contact force, which it reports as the foot's force on
        the ground, hence the sign)."""
        s = self.data.sensordata[self._forces].tolist()  # hind, front foot's force on the ground
        return -s[0] + 0.0, -s[2] + 0.0, -s[3] + 0.0, -s[5] + 0.0  # + 0.0: no -0.0 without contact

    def foot_forces(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Ground reactions on the hind and the front foot [Fx, Fy] (2,) each [N]: MuJoCo's contact
        sensors (:meth:`foot_forces_floats`; equal to the sums of :meth:`contact_forces` over each
        foot's contacts, tested)."""
        f = self.foot_forces_floats()
        return np.array(f[:2]), np.array(f[2:])

    def measure(self, rng: np.random.Generator | None = None, noise: float = 0.0,
                velocity_noise: float = 0.0) -> Measurement:
        """The sensors now: X, dX plus N(0, noise) and N(0, velocity_noise) (with ``rng``), the contacts."""
        d = self.data
        X, dX = d.qpos[QPOS_OF_X], d.qvel[QPOS_OF_X]  # copies (fancy indexing)
        if rng is not None and noise > 0:
            X = X + rng.normal(0.0, noise, 7)
        if rng is not None and velocity_noise > 0:
            dX = dX + rng.normal(0.0, velocity_noise, 7)
        f = self.foot_forces_floats()
        return Measurement(float(d.time), X, dX, np.array(f[:2]), np.array(f[2:]))

    def advance(self, u: npt.ArrayLike, duration: float, push: float = 0.0) -> NDArray[np.float64]:
        """Apply joint torques u (qh1..qh4) (4,) [N m], saturated at the robot file's tau_max, and a
        horizontal force ``push`` [N] on the platform, for ``duration`` [s] (zero-order hold);
        returns the applied (saturated) torques."""
        u = np.array(u, dtype=float)
        tau, lim = self._tau, self._tau_list
        if tau is not None and lim is not None:
            ul = u.tolist()
            if (not -lim[0] <= min(ul) <= max(ul) <= lim[0] if self._tau_uniform
                    else not all(-t <= a <= t for a, t in zip(ul, lim))):
                u = np.clip(u, -tau, tau)  # only where a limit is passed (np.clip keeps a NaN, as this does)
        d = self.data
        d.ctrl[:] = u
        d.xfrc_applied[self._platform, 0] = push
        n = max(1, round(duration / self.model.opt.timestep))
        self._mj.mj_step(self.model, d, n)
        return u

    def unstable(self, max_speed: float = math.inf) -> str | None:
        """Why the simulation is no longer trustworthy (non-finite state, MuJoCo's instability
        warning, a joint or base speed over ``max_speed`` [m/s, rad/s]), or None."""
        d = self.data
        qvel = d.qvel.tolist()
        finite = math.isfinite(sum(d.qpos.tolist()) + sum(qvel))  # a finite sum has finite terms
        if not finite and not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return "the state is not finite"
        if d.warning[self._badqacc].number > 0:
            return "MuJoCo reported an unstable acceleration"
        if max(map(abs, qvel)) > max_speed:
            return f"a speed passed {max_speed:g}"
        return None
