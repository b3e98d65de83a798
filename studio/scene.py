"""The robot in 3D: trimesh meshes on a scene tree that follows the chain, and the overlays.

The sagittal plane (x forward, y up in the library) is drawn upright: library (x, y) is world
(x, 0, z), z up. The chain is a scene tree from the hind foot to the front foot,
``/robot/hind_shin/hind_thigh/platform/front_thigh/front_shin`` for SemiQuad (``link1/link2/...``
otherwise): each link's node sits at its first joint and turns by its relative joint angle, so a
pose update only sets one quaternion per link and the root's position. Overlays in world frame:
total COM and its ground projection, stance force arrow and friction cone, the swing foot's path
over the gait, ghost poses at each switching point and touchdown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
import trimesh
import viser
from numpy.typing import NDArray

from semiquad.vhc.gait import GaitResult

SEMIQUAD_LINKS = ("hind_shin", "hind_thigh", "platform", "front_thigh", "front_shin")
class _Shadows(TypedDict):
    cast_shadow: bool
    receive_shadow: bool


NO_SHADOW: _Shadows = {"cast_shadow": False, "receive_shadow": False}  # shadows cost most of a software-WebGL frame
FORCE_SCALE = 0.002  # [m/N] drawn length of the stance force arrow
CONE_LENGTH = 0.15  # [m]


def link_names(n: int) -> tuple[str, ...]:
    """Scene names of the n links from the hind foot to the front foot."""
    return SEMIQUAD_LINKS if n == 5 else tuple(f"link{k + 1}" for k in range(n))


def link_paths(n: int) -> tuple[str, ...]:
    """Scene paths of the links, each the child of the previous one."""
    names = link_names(n)
    return tuple("/robot/" + "/".join(names[: k + 1]) for k in range(n))


def sagittal_wxyz(a: float) -> NDArray[np.float64]:
    """Quaternion (w, x, y, z) turning the local x axis by ``a`` [rad] towards z in the x-z plane."""
    return np.array([math.cos(a / 2), 0.0, -math.sin(a / 2), 0.0])


def to_world(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Library (..., 2) sagittal points to world (..., 3)."""
    p = np.asarray(p, dtype=float)
    return np.stack([p[..., 0], np.zeros(p.shape[:-1]), p[..., 1]], axis=-1)


#: Where the initial camera looks from (world, from the robot's centre; normalised) and how far away
#: it is per metre of the robot's largest extent: the robot stays whole in the gap between the two
#: docked panels at 1280 x 800 (SemiQuad's 0.74 m: about 1 m, the view it always had).
VIEW_DIRECTION = (0.06, -1.0, 0.26)
VIEW_DISTANCE = 1.4
MIN_EXTENT = 0.3  # [m] a smaller robot is framed as this size
#: the view's centre ahead of the robot's, per metre of its extent: the page's canvas is centred
#: under the docked control panel, so the robot is drawn left of it, in the gap between the panels
VIEW_SHIFT = 0.25


def camera_view(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Initial camera (position, look_at) in the world [m] framing sagittal points (k, 2) [m], e.g. the
    robot's joints at the gait's start: it looks from :data:`VIEW_DIRECTION`, :data:`VIEW_DISTANCE`
    times the box's larger side away, at a point :data:`VIEW_SHIFT` of it ahead of the box's centre."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    lo, hi = p.min(axis=0), p.max(axis=0)
    extent = max(float(np.max(hi - lo)), MIN_EXTENT)
    look = to_world(0.5 * (lo + hi)) + (VIEW_SHIFT * extent, 0.0, 0.0)
    d = np.asarray(VIEW_DIRECTION, dtype=float)
    return look + VIEW_DISTANCE * extent * d / np.linalg.norm(d), look


def _colored(mesh: trimesh.Trimesh, rgba: tuple[int, int, int, int]) -> trimesh.Trimesh:
    """A matte, non-metallic colour (lit by the default lights alone: no environment map)."""
    mat = trimesh.visual.material.PBRMaterial(baseColorFactor=list(rgba), metallicFactor=0.0, roughnessFactor=0.7)
    mesh.visual = trimesh.visual.TextureVisuals(material=mat)
    return mesh


def link_mesh(length: float, *, kind: str) -> trimesh.Trimesh:
    """A box along local x from 0 to ``length``: platform wide and deep, thighs and shins thinner."""
    depth, height, rgba = {
        "platform": (0.14, 0.045, (70, 110, 160, 255)),
        "thigh": (0.035, 0.03, (200, 200, 205, 255)),
        "shin": (0.03, 0.022, (160, 160, 168, 255)),
    }[kind]
    m = trimesh.creation.box(extents=(length, depth, height))
    m.apply_translation((length / 2, 0.0, 0.0))
    return _colored(m, rgba)


def motor_mesh(radius: float = 0.024, width: float = 0.06) -> trimesh.Trimesh:
    """A motor: a cylinder whose axis is the joint axis (world y, normal to the sagittal plane)."""
    m = trimesh.creation.cylinder(radius=radius, height=width, sections=24)
    m.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1, 0, 0)))
    return _colored(m, (40, 40, 45, 255))


def foot_mesh(radius: float = 0.016) -> trimesh.Trimesh:
    return _colored(trimesh.creation.icosphere(subdivisions=2, radius=radius), (30, 30, 30, 255))


def _kind(name: str) -> str:
    return "platform" if name == "platform" else ("thigh" if "thigh" in name else "shin")


@dataclass
class RobotScene:
    """Scene handles of the robot and its overlays, created once and updated in place."""

    server: viser.ViserServer
    lengths: NDArray[np.float64]
    root: viser.FrameHandle = field(init=False, repr=False)  # set by build
    links: list = field(default_factory=list)
    overlays: dict = field(default_factory=dict)
    pose: NDArray[np.float64] | None = None  # last world points (n+1, 2)

    @classmethod
    def build(cls, server: viser.ViserServer, lengths: NDArray[np.float64]) -> RobotScene:
        """Add the ground, the robot's meshes and the overlays to the scene."""
        s = cls(server, np.asarray(lengths, dtype=float))
        sc = server.scene
        sc.set_up_direction("+z")
        sc.configure_default_lights(True, cast_shadow=False)  # shadow maps dominate software-WebGL frames
        sc.configure_environment_map(None)  # 10x faster frames with software WebGL
        sc.add_light_ambient("/lights/ambient", intensity=0.9)
        sc.add_light_directional("/lights/sun", intensity=2.0, wxyz=sagittal_wxyz(-1.0), cast_shadow=False)
        # a ground strip around the walk: the shader grid's cost scales with the pixels it covers
        ground = sc.add_grid("/ground", width=2.0, height=0.8, plane="xy", cell_size=0.1, section_size=0.5,
                             plane_color=(235, 235, 228), plane_opacity=1.0, position=(0.4, 0.0, 0.0),
                             shadow_opacity=0.0)
        n = len(s.lengths)
        names = link_names(n)
        paths = link_paths(n)
        s.root = sc.add_frame("/robot", show_axes=False)
        for k, (name, path) in enumerate(zip(names, paths)):
            h = sc.add_mesh_trimesh(path, link_mesh(float(s.lengths[k]), kind=_kind(name)),
                                    position=(float(s.lengths[k - 1]), 0.0, 0.0) if k else (0.0, 0.0, 0.0),
                                    **NO_SHADOW)
            s.links.append(h)
            if k == 0:
                sc.add_mesh_trimesh(path + "/hind_foot" if n == 5 else path + "/foot0", foot_mesh(), **NO_SHADOW)
            else:
                sc.add_mesh_trimesh(path + f"/motor{k + 1}", motor_mesh(), **NO_SHADOW)
        sc.add_mesh_trimesh(paths[-1] + ("/front_foot" if n == 5 else f"/foot{n}"), foot_mesh(),
                            position=(float(s.lengths[-1]), 0.0, 0.0), **NO_SHADOW)
        ov = s.overlays
        ov["ground"] = ground
        ov["com"] = sc.add_icosphere("/overlays/com", radius=0.018, color=(230, 60, 40), **NO_SHADOW)
        ov["com_ground"] = sc.add_cylinder("/overlays/com_ground", radius=0.02, height=0.002,
                                           color=(230, 60, 40), wxyz=(1.0, 0.0, 0.0, 0.0), **NO_SHADOW)
        ov["com_drop"] = sc.add_line_segments("/overlays/com_drop", np.zeros((1, 2, 3)), (230, 60, 40),
                                              thickness=2.0, thickness_units="screen")
        ov["force"] = sc.add_arrows("/overlays/stance_force", np.array([[[0, 0, 0], [0, 0, 0.1]]], dtype=float),
                                    (30, 150, 60), shaft_radius=0.006, head_radius=0.014, head_length=0.03)
        ov["cone"] = sc.add_line_segments("/overlays/friction_cone", np.zeros((2, 2, 3)), (30, 150, 60),
                                          thickness=2.0, thickness_units="screen")
        ov["swing_path"] = sc.add_line_segments("/overlays/swing_foot_path", np.zeros((1, 2, 3)), (120, 60, 200),
                                                thickness=2.0, thickness_units="screen")
        ov["ghosts"] = sc.add_line_segments("/overlays/ghost_poses", np.zeros((1, 2, 3)), (150, 150, 150),
                                            thickness=3.0, thickness_units="screen")
        return s

    def set_pose(self, points: NDArray[np.float64]) -> None:
        """Move the robot to world points (n+1, 2) from the hind foot to the front foot."""
        P = np.asarray(points, dtype=float)
        d = np.diff(P, axis=0)
        a = np.arctan2(d[:, 1], d[:, 0])
        rel = np.diff(np.r_[0.0, a])
        self.root.position = to_world(P[0])
        for h, r in zip(self.links, rel):
            h.wxyz = sagittal_wxyz(float(r))
        self.pose = P

    def set_overlays(self, com: NDArray[np.float64], stance: NDArray[np.float64], F: NDArray[np.float64],
                     mu: float) -> None:
        """COM (2,), stance foot (2,), stance force (2,) [N] and the friction coefficient."""
        c = to_world(com)
        f = to_world(stance)
        ov = self.overlays
        ov["com"].position = c
        ov["com_ground"].position = (c[0], 0.0, 0.001)
        ov["com_drop"].points = np.array([[c, (c[0], 0.0, 0.0)]])
        ov["force"].points = np.array([[f, f + to_world(np.asarray(F) * FORCE_SCALE)]])
        half = math.atan(mu)
        ov["cone"].points = np.array([[f, f + CONE_LENGTH * np.array([math.sin(s * half), 0.0, math.cos(half)])]
                                      for s in (-1, 1)])

    def show_gait_overlays(self, visible: bool) -> None:
        """Show or hide the gait's own overlays (the swing foot's path, the ghost poses): they belong to
        one period from the first stance foot, not to a walk or a closed-loop run."""
        for key in ("swing_path", "ghosts"):
            h = self.overlays[key]
            if h.visible != visible:
                h.visible = visible

    def set_gait_overlays(self, result: GaitResult) -> None:
        """The swing foot's path over the whole gait and the ghost poses at switches and touchdowns."""
        paths = []
        for seg in result.segments:
            P, _ = result.world_points(seg.t_start + 0.5 * seg.swing.duration)
            stance = P[-1] if seg.segment.mirrored else P[0]
            paths.append(seg.profile.swing_foot + stance)
        W = to_world(np.concatenate(paths)[::2])
        self.overlays["swing_path"].points = np.stack([W[:-1], W[1:]], axis=1)
        segs = []
        for s in result.segments:
            P, _ = result.world_points(s.t_start + s.swing.duration - 1e-9)
            Q = to_world(P)
            segs.append(np.stack([Q[:-1], Q[1:]], axis=1))
        self.overlays["ghosts"].points = np.concatenate(segs, axis=0)


def pose_at(result: GaitResult, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                                     NDArray[np.float64]]:
    """World points (n+1, 2), COM (2,), stance foot (2,) and stance force (2,) at time t [s]."""
    P, k = result.world_points(t)
    seg = result.segments[k]
    p = seg.profile
    tl = float(np.clip(t, p.t[0], p.t[-1]))
    q = np.array([np.interp(tl, p.t, p.q[:, j]) for j in range(p.q.shape[1])])
    stance = P[-1] if seg.segment.mirrored else P[0]
    com = seg.robot.com(q) + [stance[0], stance[1]]
    F = np.array([np.interp(tl, p.t, p.F[:, 0]), np.interp(tl, p.t, p.F[:, 1])])
    return P, com, stance, F
