"""The floating 7-DOF robot (section 2.2) as MJCF: planar base, five links, point-like feet in contact.

Coordinates. MuJoCo's x-z plane is the sagittal plane (x forward, z up). The root body is the
platform (link 3), placed at the torso centre (midpoint of the hips) by two slide joints ``base_x``,
``base_z`` and turned by a hinge ``base_pitch`` about -Y, so that its qpos is alpha of eq. (29) (a
positive angle turns +x towards +z). The legs hang from the hips: the hind thigh (link 2) at
(-l_3/2, 0, 0), turned by ``qh2`` about -Y; the hind shin (link 1) at its end, turned by pi and
``qh1`` about -Y; the front thigh (link 4) at (+l_3/2, 0, 0), turned by pi and ``qh3`` about +Y; the
front shin (link 5) by pi and ``qh4`` about +Y. Depth-first joint order makes qpos =
[x, z, alpha, qh2, qh1, qh3, qh4]: :data:`QPOS_OF_X` maps it to X = [x, y, alpha, qh1..qh4]
(``X = qpos[QPOS_OF_X]``, and ``qpos = X[QPOS_OF_X]``: the permutation is its own inverse).

Inertia. Each link's mass and Iy at its COM (c_k from the link's first joint, chain order: the hind
leg's bodies point the other way, so their COMs sit at l_k - c_k), Iy on all three axes (only Y
acts in the plane). The motors' reflected inertia Ia N^k (eq. 27's rotor term on dq_k) is each
actuated joint's ``armature``.

Contact. Each foot is a sphere of radius ``foot_radius`` centred on the foot point P_0 / P_5; the
ground plane (or the terrain tiles) lies ``foot_radius`` lower, so a foot point at y = 0 touches.
The feet collide with the ground only (contype/conaffinity bits); the links do not collide.
Friction: ``condim=3`` (sliding friction, no torsional or rolling), elliptic cone, coefficient mu
(the gait's). solref = (timeconst, 1) with timeconst 4 ms (at least twice the 0.5 ms
timestep, MuJoCo's rule for a stable contact spring), critically damped: a 62 N robot standing on
two feet sinks ~ 0.1 mm. solimp = (0.95, 0.99, 0.001): the impedance reaches 0.99 within 1 mm of
penetration, so the contact is stiff from the start. Integrator: implicitfast, timestep 0.5 ms.

Sensors. The contact forces, the knees', hips' and feet's points and the shins' axes, for the plant's
readout (:data:`SENSOR_NAMES`).

Limits. ``ctrlrange`` and ``actuatorfrcrange`` = +-tau_max (robot file), joint ranges
q_min + pi .. q_max + pi on qh (q_{k+1} = qh_k - pi), when the file gives them.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import escape

import numpy as np

from semiquad.errors import ModelError
from semiquad.model.params import RobotParams

#: X = qpos[QPOS_OF_X] and qpos = X[QPOS_OF_X] (qh1 and qh2 swap places).
QPOS_OF_X = np.array([0, 1, 2, 4, 3, 5, 6])
#: The actuated joints' names in the order of X[3:] (qh1..qh4); the motors are listed in this order.
JOINTS = ("qh1", "qh2", "qh3", "qh4")


@dataclass(frozen=True)
class ContactSettings:
    """The contact and integration parameters of the floating MJCF (module docstring).

    timestep [s]; foot_radius [m]; solref (timeconst [s], dampratio); solimp (dmin, dmax, width [m]);
    mu: sliding friction coefficient (None: the caller's, e.g. the gait's); integrator name.
    """

    timestep: float = 5e-4
    foot_radius: float = 0.002
    solref: tuple[float, float] = (0.004, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    integrator: str = "implicitfast"


#: What the plant reads each control sample, computed by MuJoCo in its forward pass (so, like
#: ``xpos`` and ``efc_force``, at the start of the last substep): each foot's net contact force
#: (the force of the foot on the ground, world axes), the knees' and hips' points (P1..P4: the
#: shin and thigh bodies' origins: objtype 'xbody', the body frame, where 'body' is the inertial
#: one), the feet's points and the shins' x and z axes (the foot spheres' rotation).
#: :data:`SENSOR_NAMES` lists them in ``sensordata``'s order, 3 values each.
SENSOR_NAMES = ("hind_contact", "front_contact", "P1", "P2", "P3", "P4", "hind_foot_point", "front_foot_point",
                "hind_shin_x", "hind_shin_z", "front_shin_x", "front_shin_z")
_SENSORS = [
    *(f'    <contact name="{f}_contact" geom1="{f}_foot" data="force" reduce="netforce" num="1"/>'
      for f in ("hind", "front")),
    *(f'    <framepos name="P{k + 1}" objtype="xbody" objname="{b}"/>'
      for k, b in enumerate(("hind_shin", "hind_thigh", "front_thigh", "front_shin"))),
    *(f'    <framepos name="{f}_foot_point" objtype="site" objname="{f}_foot"/>' for f in ("hind", "front")),
    *(f'    <frame{a}axis name="{f}_shin_{a}" objtype="xbody" objname="{f}_shin"/>'
      for f in ("hind", "front") for a in ("x", "z")),
]


def _f(x: float) -> str:
    return repr(float(x))


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


def floating_mjcf(
    params: RobotParams,
    *,
    mu: float = 0.6,
    contact: ContactSettings | None = None,
    terrain: list[tuple[float, float, float]] | None = None,
) -> str:
    """MJCF text of the floating robot (module docstring).

    Args:
        params: the robot (5 links).
        mu: sliding friction coefficient of the feet on the ground [-].
        contact: contact and integration settings (default :class:`ContactSettings`).
        terrain: optional ground tiles (x_start, x_end, height) [m]: boxes whose tops lie at
            ``height`` (the foot point's contact height); without tiles, a plane at height 0.

    Raises:
        ModelError: not a 5-link robot, mu <= 0.
    """
    if params.n != 5:
        raise ModelError(f"the floating MJCF is SemiQuad's: expected 5 links, found {params.n}")
    if not mu > 0:
        raise ModelError(f"mu: expected a friction coefficient > 0, found {mu!r}")
    cs = contact or ContactSettings()
    l, c, m, Iy, r = params.l, params.com_distance, params.m, params.Iy, params.rotor_inertia
    I = [max(float(v), 1e-12) for v in Iy]
    rad = cs.foot_radius
    lim = params.limits
    tau = lim.tau_max

    def inertial(k: int, x: float) -> str:
        return (f'<inertial pos="{_f(x)} 0 0" mass="{_f(m[k])}" '
                f'diaginertia="{_f(I[k])} {_f(I[k])} {_f(I[k])}"/>')

    def joint(name: str, k: int, axis: str) -> str:
        rng = ""
        if lim.q_min is not None and lim.q_max is not None:
            rng = f' limited="true" range="{_f(lim.q_min[k] + np.pi)} {_f(lim.q_max[k] + np.pi)}"'
        frc = (f' actuatorfrclimited="true" actuatorfrcrange="{_f(-tau[k - 1])} {_f(tau[k - 1])}"'
               if tau is not None else "")
        return (f'<joint name="{name}" type="hinge" axis="{axis}" armature="{_f(r[k - 1])}" '
                f'damping="0"{rng}{frc}/>')

    flip = 'quat="0 0 1 0"'  # a half turn about Y
    foot_geom = (f'type="sphere" size="{_f(rad)}" contype="1" conaffinity="0" condim="3" '
                 f'friction="{_f(mu)} 0 0" solref="{_v(cs.solref)}" solimp="{_v(cs.solimp)}"')
    link_geom = 'contype="0" conaffinity="0" size="0.008" rgba="0.6 0.6 0.7 1"'
    ground = []
    if terrain:
        for i, (x0, x1, h) in enumerate(terrain):
            ground.append(
                f'    <geom name="tile{i}" type="box" pos="{_f((x0 + x1) / 2)} 0 {_f(h - rad - 0.05)}" '
                f'size="{_f((x1 - x0) / 2)} 0.5 0.05" contype="0" conaffinity="1" condim="3" '
                f'friction="{_f(mu)} 0 0" solref="{_v(cs.solref)}" solimp="{_v(cs.solimp)}"/>'
            )
    else:
        ground.append(
            f'    <geom name="ground" type="plane" size="10 2 0.1" pos="0 0 {_f(-rad)}" contype="0" '
            f'conaffinity="1" condim="3" friction="{_f(mu)} 0 0" solref="{_v(cs.solref)}" '
            f'solimp="{_v(cs.solimp)}"/>'
        )
    L = [
        f'<mujoco model="{escape(params.name)} floating">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option gravity="0 0 {_f(-params.g)}" timestep="{_f(cs.timestep)}" '
        f'integrator="{cs.integrator}" cone="elliptic"/>',
        "  <worldbody>",
        *ground,
        '    <body name="platform" pos="0 0 0">',
        '      <joint name="base_x" type="slide" axis="1 0 0" damping="0"/>',
        '      <joint name="base_z" type="slide" axis="0 0 1" damping="0"/>',
        '      <joint name="base_pitch" type="hinge" axis="0 -1 0" damping="0"/>',
        f"      {inertial(2, c[2] - l[2] / 2)}",
        f'      <geom type="capsule" fromto="{_f(-l[2] / 2)} 0 0 {_f(l[2] / 2)} 0 0" {link_geom}/>',
        '      <site name="imu" pos="0 0 0"/>',
        # hind leg: thigh (link 2, from the hip P_2 towards the knee P_1), shin (link 1, to P_0)
        f'      <body name="hind_thigh" pos="{_f(-l[2] / 2)} 0 0">',
        f"        {joint('qh2', 2, '0 -1 0')}",
        f"        {inertial(1, l[1] - c[1])}",
        f'        <geom type="capsule" fromto="0 0 0 {_f(l[1])} 0 0" {link_geom}/>',
        f'        <body name="hind_shin" pos="{_f(l[1])} 0 0" {flip}>',
        f"          {joint('qh1', 1, '0 -1 0')}",
        f"          {inertial(0, l[0] - c[0])}",
        f'          <geom type="capsule" fromto="0 0 0 {_f(l[0])} 0 0" {link_geom}/>',
        f'          <geom name="hind_foot" pos="{_f(l[0])} 0 0" {foot_geom}/>',
        f'          <site name="hind_foot" pos="{_f(l[0])} 0 0"/>',
        "        </body>",
        "      </body>",
        # front leg: thigh (link 4, from P_3 to P_4), shin (link 5, to P_5)
        f'      <body name="front_thigh" pos="{_f(l[2] / 2)} 0 0" {flip}>',
        f"        {joint('qh3', 3, '0 1 0')}",
        f"        {inertial(3, c[3])}",
        f'        <geom type="capsule" fromto="0 0 0 {_f(l[3])} 0 0" {link_geom}/>',
        f'        <body name="front_shin" pos="{_f(l[3])} 0 0" {flip}>',
        f"          {joint('qh4', 4, '0 1 0')}",
        f"          {inertial(4, c[4])}",
        f'          <geom type="capsule" fromto="0 0 0 {_f(l[4])} 0 0" {link_geom}/>',
        f'          <geom name="front_foot" pos="{_f(l[4])} 0 0" {foot_geom}/>',
        f'          <site name="front_foot" pos="{_f(l[4])} 0 0"/>',
        "        </body>",
        "      </body>",
        "    </body>",
        "  </worldbody>",
        "  <actuator>",
    ]
    for k, name in enumerate(JOINTS):
        rng = f' ctrllimited="true" ctrlrange="{_f(-tau[k])} {_f(tau[k])}"' if tau is not None else ""
        L.append(f'    <motor name="u_{name}" joint="{name}" gear="1"{rng}/>')
    L += ["  </actuator>", "  <sensor>", *_SENSORS, "  </sensor>", "</mujoco>"]
    return "\n".join(L) + "\n"
