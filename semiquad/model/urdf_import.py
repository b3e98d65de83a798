"""Import a URDF planar chain as a robot file (the inverse of :func:`semiquad.model.export.to_urdf`).

What is read: a serial chain of ``revolute``/``continuous`` joints whose axes are all parallel (either
sign) and horizontal (the plane of motion holds gravity, URDF's -z), pinned to the ground by its
first joint, which is the model's unactuated joint (eq. 4, B = [0; I]). ``fixed`` joints are folded
into their parent (masses, COMs and inertias merged); a massless leaf on the last body (the
exporter's ``swing_foot``) gives the last link's length. Everything else is refused with a
:class:`UrdfError` naming the joint or link: prismatic, floating, planar or mimic joints, branched
trees, non-parallel or vertical axes, a COM off its link's line, a DTD or entity.

Conventions (the robot file's, :mod:`semiquad.model.params`): the plane's normal is joint 1's axis a;
x forward = up x a, y up; q1 is link 1's absolute angle from x, q_k = a_{k-1} - a_k (eq. 25). A URDF
joint angle maps to the model by q = sign * q_urdf + offset (the offsets are the link angles of the
URDF's zero pose), reported in :attr:`UrdfImport.sign` and :attr:`UrdfImport.offset`. Link k's line
runs from joint k to joint k+1 (lengths and COMs projected on the plane; offsets along the axis do
not enter planar dynamics); Iy is the inertia about the axis through the COM [kg m^2].

Motors: ``<transmission>`` with ``<mechanicalReduction>`` (or ``drake:gear_ratio``) N and
``drake:rotor_inertia`` I_r (Drake's convention: joint-space inertia I_r N^2) give Ia N^N_exponent =
I_r N^2. One gear ratio for the robot file: a joint with another ratio gets Ia scaled so its
joint-space inertia is kept. The exporter also writes a ``semiquad:model`` element (namespace
:data:`SEMIQUAD_NS`) with what URDF has no place for (g, N_exponent, the ``s`` convention,
provenance); without it: g = 9.81, N_exponent = 2, ``s`` measured from each link's first joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad import inputs
from semiquad.model.params import (
    MAX_JOINT_ANGLE,
    MAX_JOINT_SPEED,
    MAX_TORQUE,
    RobotParams,
    params_from_dict,
)
from semiquad.model.urdf_xml import (
    DRAKE_NS,
    MAX_GEAR_RATIO,
    MAX_ROTOR_INERTIA,
    MAX_URDF_BYTES,
    SEMIQUAD_NS,
    Joint,
    UrdfError,
    floats,
    inertial,
    mass,
    merge,
    parse,
    semiquad_meta,
    transmissions,
    tree,
)

__all__ = ["DRAKE_NS", "SEMIQUAD_NS", "UrdfError", "UrdfImport", "import_header", "loads_urdf", "read_urdf"]

#: tolerances: parallel axes (|a x b|), COM on the line and a horizontal axis [m, -]
AXIS_TOL = 1e-9
LINE_TOL = 1e-9
MOVING = ("revolute", "continuous")


@dataclass(frozen=True)
class UrdfImport:
    """An imported chain: the parameters and how URDF joint angles map to the model's q.

    Attributes:
        params: the robot file's parameters.
        joints: URDF joint names in chain order (joint 1 = the passive pin), shape (n,).
        links: per model link, the URDF links folded into it (the first one names it).
        sign, offset: q = sign * q_urdf + offset, each (n,) [-, rad].
        notes: what the import assumed or changed (defaults, clipped limits, merged links).
    """

    params: RobotParams
    joints: tuple[str, ...]
    links: tuple[tuple[str, ...], ...]
    sign: NDArray[np.float64]
    offset: NDArray[np.float64]
    notes: tuple[str, ...] = ()

    def to_model(self, q_urdf: npt.ArrayLike) -> NDArray[np.float64]:
        """URDF joint angles (..., n) -> the model's q (..., n) [rad]."""
        return self.sign * np.asarray(q_urdf, dtype=float) + self.offset

    def from_model(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """The model's q (..., n) -> URDF joint angles (..., n) [rad]."""
        return (np.asarray(q, dtype=float) - self.offset) * self.sign


# --- the chain ------------------------------------------------------------------------------------


def loads_urdf(
    data: bytes | str,
    source: str = "<urdf>",
    *,
    passive: str | None = None,
    tip_link: str | None = None,
    tip_length: float | None = None,
) -> UrdfImport:
    """Read URDF text as a planar chain (see the module docstring for what is accepted).

    Args:
        passive: the URDF joint that is the model's unactuated pin (default: the first moving joint
            from the root); the joints between the root and it are held at zero, part of the ground.
        tip_link: the link whose origin is the end of the last link (default: the single massless
            leaf folded into the last body, e.g. the exporter's ``swing_foot``).
        tip_length: the last link's length [m] instead of a tip link.

    Raises:
        UrdfError: naming the joint or link that the robot file cannot represent.
    """
    root_el = parse(data, source)
    root, links, joints = tree(root_el, source)
    children: dict[str, list[Joint]] = {n: [] for n in links}
    for j in joints.values():
        children[j.parent].append(j)
    for j in joints.values():
        if j.type not in MOVING + ("fixed",):
            raise UrdfError(f"{source}: joint {j.name!r}: type {j.type!r} is refused (expected revolute, continuous "
                            "or fixed: the robot file is a chain of hinges about one axis, pinned to the ground)")
    locked: set[str] = set()
    if passive is not None:
        if passive not in joints:
            raise UrdfError(f"{source}: --passive: {inputs.unknown_key_message(passive, joints, 'joint')}")
        if joints[passive].type not in MOVING:
            raise UrdfError(f"{source}: joint {passive!r}: the passive joint must be revolute or continuous, "
                            f"found {joints[passive].type!r}")
        parent_of = {j.child: j for j in joints.values()}
        ln = joints[passive].parent
        while ln in parent_of:
            locked.add(parent_of[ln].name)
            ln = parent_of[ln].parent
    notes: list[str] = []
    if locked:
        notes.append(f"joints held at zero (ground side of {passive!r}): {sorted(locked)}")
    # world poses at the zero configuration
    pose: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {root: (np.zeros(3), np.eye(3))}
    order = [root]
    for ln in order:
        p, R = pose[ln]
        for j in children[ln]:
            pose[j.child] = (p + R @ j.xyz, R @ j.R)
            order.append(j.child)

    def body(start: str, folded_by: set[str]) -> tuple[list[str], list[Joint]]:
        """Links reachable from ``start`` over joints in ``folded_by`` or fixed; the other joints leaving."""
        members, out, todo = [], [], [start]
        while todo:
            ln = todo.pop()
            members.append(ln)
            for j in children[ln]:
                (todo.append(j.child) if j.type == "fixed" or j.name in folded_by else out.append(j))
        return members, out

    _, leaving = body(root, locked)
    chain: list[Joint] = []
    bodies: list[list[str]] = []
    while leaving:
        if len(leaving) > 1:
            where = "the ground" if not chain else f"link {bodies[-1][0]!r}"
            raise UrdfError(f"{source}: joints {[j.name for j in leaving]} all leave {where}: a branched tree is "
                            "refused (expected a serial chain, one moving joint per link)")
        j = leaving[0]
        chain.append(j)
        members, leaving = body(j.child, set())
        bodies.append(members)
    n = len(chain)
    if n < 2:
        raise UrdfError(f"{source}: expected a chain of at least 2 revolute joints, found {n}")
    if passive is not None and chain[0].name != passive:
        raise UrdfError(f"{source}: joint {passive!r} is not where the chain leaves the ground")
    # the common axis and the plane
    axes = []
    for j in chain:
        a = pose[j.child][1] @ j.axis
        if np.linalg.norm(a) < 1e-12:
            raise UrdfError(f"{source}: joint {j.name!r}: axis {j.axis.tolist()} has zero length")
        axes.append(a / np.linalg.norm(a))
    a1 = axes[0]
    if abs(a1[2]) > AXIS_TOL:
        raise UrdfError(f"{source}: joint {chain[0].name!r}: axis {a1.round(12).tolist()} (world) is not horizontal; "
                        "expected the plane of motion to hold gravity (world -z)")
    sigma = np.empty(n)
    for k, (j, a) in enumerate(zip(chain, axes)):
        if np.linalg.norm(np.cross(a, a1)) > AXIS_TOL:
            raise UrdfError(f"{source}: joint {j.name!r}: axis {a.round(12).tolist()} (world) is not parallel to "
                            f"joint {chain[0].name!r}'s {a1.round(12).tolist()} (expected one common axis)")
        sigma[k] = float(np.sign(a @ a1))
    up = np.array([0.0, 0.0, 1.0])
    fwd = np.cross(up, a1)

    def plane(v: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([v @ fwd, v @ up])

    # joint points in the plane; the tip
    P = [plane(pose[j.child][0]) for j in chain]
    last = bodies[-1]
    tip = _tip(source, last, links, pose, tip_link, tip_length, chain[-1].child)
    if tip_length is not None:
        l_last = float(tip_length)
    else:
        l_last = float(np.linalg.norm(plane(tip) - P[-1]))
    l = np.array([np.linalg.norm(P[k + 1] - P[k]) for k in range(n - 1)] + [l_last])
    # link directions: by the next joint; the last by the tip (or link n's x axis if it has no tip)
    dirs = [(P[k + 1] - P[k]) / l[k] if l[k] > 0 else None for k in range(n - 1)]
    if tip_length is not None or l_last <= 0:
        ex = plane(pose[chain[-1].child][1] @ np.array([1.0, 0.0, 0.0]))
        dirs.append(ex / np.linalg.norm(ex) if np.linalg.norm(ex) > 1e-12 else None)
    else:
        dirs.append((plane(tip) - P[-1]) / l_last)
    for k, d in enumerate(dirs):
        if d is None or not l[k] > 0:
            raise UrdfError(f"{source}: link {bodies[k][0]!r}: expected a length > 0 (joint {chain[k].name!r} to "
                            f"{'the next joint' if k < n - 1 else 'the tip'}), found {l[k]!r}")
    unit = [d for d in dirs if d is not None]  # every one, after the check above
    phi0 = np.array([math.atan2(d[1], d[0]) for d in unit])  # link angles at the URDF zero pose
    sign = np.r_[sigma[0], -sigma[1:]]
    offset = np.angle(np.exp(1j * np.r_[phi0[0], phi0[:-1] - phi0[1:]]))  # wrapped to (-pi, pi]
    # masses, COMs, inertias
    m = np.empty(n)
    c = np.empty(n)
    Iy = np.empty(n)
    for k, members in enumerate(bodies):
        parts = [x for x in (inertial(links[ln], pose[ln], f"{source}: link {ln!r}") for ln in members) if x]
        mk, ck, Ik = merge(parts)
        if mk <= 0:
            raise UrdfError(f"{source}: link {members[0]!r}: expected a mass > 0 (the links folded into it: "
                            f"{members}), found {mk!r}")
        rel = plane(ck) - P[k]
        along = float(rel @ unit[k])
        off = float(rel[0] * unit[k][1] - rel[1] * unit[k][0])
        if abs(off) > LINE_TOL * max(1.0, l[k]):
            raise UrdfError(f"{source}: link {members[0]!r}: its COM is {off:.3g} m off the line from joint "
                            f"{chain[k].name!r} to the next joint (the robot file holds each COM on its link's line)")
        m[k], c[k], Iy[k] = mk, along, float(a1 @ Ik @ a1)
    if len(bodies[0]) > 1 or any(len(b) > 1 for b in bodies[1:]):
        folded = {b[0]: b[1:] for b in bodies if len(b) > 1}
        notes.append(f"fixed links folded into their parents: {folded}")
    meta = semiquad_meta(root_el, source)
    N, Ia, kexp = _motors(source, chain, transmissions(root_el, source), meta, notes)
    sfe = meta.get("s_from_end", [False] * n)
    if len(sfe) != n:  # written for another chain (--passive took a part of it)
        notes.append(f"semiquad:model s_from_end has {len(sfe)} entries for {n} links: ignored")
        sfe = [False] * n
    s = np.where(np.array(sfe), l - c, c)
    doc = {
        "robot": {"name": meta.get("name", root_el.get("name", "robot")), "provenance": meta.get(
            "provenance", f"imported from URDF {Path(source).name} by semiquad import urdf"),
            "g": meta.get("g", 9.81), "N": N, "N_exponent": kexp},
        "links": {"l": l.tolist(), "s": s.tolist(), "s_from_end": list(sfe), "m": m.tolist(), "Iy": Iy.tolist()},
        "motors": {"Ia": Ia.tolist()},
    }
    if "g" not in meta:
        notes.append("g = 9.81 m/s^2 (URDF has no gravity)")
    limits = _limits(source, chain, sign, offset, notes)
    if limits:
        doc["limits"] = limits
    params = params_from_dict(doc, source=source)
    return UrdfImport(params, tuple(j.name for j in chain), tuple(tuple(b) for b in bodies), sign, offset,
                      tuple(notes))


def _tip(source, last, links, pose, tip_link, tip_length, child) -> NDArray[np.float64]:
    if tip_length is not None:
        if not (math.isfinite(tip_length) and tip_length > 0):
            raise UrdfError(f"{source}: tip length: expected a length > 0 m, found {tip_length!r}")
        return np.zeros(3)
    if tip_link is not None:
        if tip_link not in last:
            raise UrdfError(f"{source}: tip link {tip_link!r}: expected one of the links fixed to the last link "
                            f"{last}")
        return pose[tip_link][0]
    leaves = [ln for ln in last if ln != child and mass(links[ln]) == 0.0]
    if len(leaves) != 1:
        raise UrdfError(f"{source}: the last link {child!r}: expected one massless link fixed to it as its tip "
                        f"(e.g. 'swing_foot'), found {leaves}; name it with --tip-link or give --tip-length")
    return pose[leaves[0]][0]


def _motors(source, chain, trans, meta, notes):
    """(N, Ia (n-1,), N_exponent) from the transmissions of joints 2..n."""
    n = len(chain)
    kexp = float(meta.get("N_exponent", 2.0))
    if chain[0].name in trans:
        notes.append(f"transmission of the passive joint {chain[0].name!r} ignored (the model's joint 1 is unactuated)")
    got = [trans.get(j.name, (None, None)) for j in chain[1:]]
    ratios = [r for r, _ in got if r is not None]
    for j, (r, ri) in zip(chain[1:], got):
        for what, v, top in (("gear ratio", r, MAX_GEAR_RATIO), ("rotor inertia", ri, MAX_ROTOR_INERTIA)):
            if v is not None and not (math.isfinite(v) and 0 <= v <= top and (v > 0 or what == "rotor inertia")):
                raise UrdfError(f"{source}: transmission of joint {j.name!r}: expected a {what} "
                                f"{'0 <' if what == 'gear ratio' else '0 <='} x <= {top:g}, found {v!r}")
    N = float(ratios[0]) if ratios else 1.0
    Ia = np.zeros(n - 1)
    for k, (r, ri) in enumerate(got):
        if ri is not None:
            Ia[k] = ri * (r if r is not None else 1.0) ** 2 / N**kexp  # keep the joint-space inertia I_r r^2
    if not any(ri is not None for _, ri in got):
        notes.append("no rotor inertia in the transmissions: Ia = 0")
    if len(set(ratios)) > 1:
        notes.append(f"gear ratios differ ({sorted(set(ratios))}): N = {N:g}, Ia scaled to keep each joint's inertia")
    if "N_exponent" not in meta:
        notes.append("N_exponent = 2 (reflected rotor inertia Ia N^2, Drake's convention)")
    return N, Ia, kexp


def _limits(source, chain, sign, offset, notes) -> dict:
    n = len(chain)
    lo = np.full(n, np.nan)
    hi = np.full(n, np.nan)
    vel = np.full(n, np.nan)
    eff = np.full(n, np.nan)
    for k, j in enumerate(chain):
        el = j.el.find("limit")
        if el is None:
            continue
        where = f"{source}: joint {j.name!r} <limit>"
        vals = {a: float(floats(el, a, "nan", 1, where)[0]) if el.get(a) is not None else math.nan
                for a in ("lower", "upper", "velocity", "effort")}
        if j.type == "revolute" and math.isfinite(vals["lower"]) and math.isfinite(vals["upper"]):
            a, b = sorted((sign[k] * vals["lower"] + offset[k], sign[k] * vals["upper"] + offset[k]))
            lo[k], hi[k] = a, b
        if vals["velocity"] > 0:
            vel[k] = vals["velocity"]
        if vals["effort"] > 0:
            eff[k] = vals["effort"]
    out: dict = {}
    if np.isfinite(lo).any():
        clipped = ~np.isfinite(lo) | (np.abs(lo) > MAX_JOINT_ANGLE) | (np.abs(hi) > MAX_JOINT_ANGLE)
        top = MAX_JOINT_ANGLE
        out["q_min"] = np.clip(np.where(np.isfinite(lo), lo, -top), -top, top).tolist()
        out["q_max"] = np.clip(np.where(np.isfinite(hi), hi, top), -top, top).tolist()
        if clipped.any():
            notes.append(f"joint ranges of {[chain[k].name for k in np.flatnonzero(clipped)]} set or clipped to +-4 pi")
    for key, v, top, sl in (("dq_max", vel, MAX_JOINT_SPEED, slice(0, n)), ("tau_max", eff, MAX_TORQUE, slice(1, n))):
        part = v[sl]
        if np.isfinite(part).any():
            if not np.isfinite(part).all() or (part > top).any():
                notes.append(f"{key}: joints without a limit (or above {top:g}) set to {top:g}")
            out[key] = np.minimum(np.where(np.isfinite(part), part, top), top).tolist()
    return out


def read_urdf(path: str | Path, **kwargs) -> UrdfImport:
    """Read a URDF file (at most :data:`MAX_URDF_BYTES`); keyword arguments as :func:`loads_urdf`."""
    data = inputs.read_bytes(path, limit=MAX_URDF_BYTES, what="URDF file", error=UrdfError)
    return loads_urdf(data, str(path), **kwargs)


def import_header(imp: UrdfImport) -> str:
    """Comment lines for the robot file written from an import: the joint map and the notes."""
    lines = [f"{imp.params.name}: imported from {imp.params.source} by semiquad import urdf",
             "model q_k = sign_k * q_urdf_k + offset_k [rad]:"]
    for k, j in enumerate(imp.joints):
        lines.append(f"  q{k + 1} <- {j}: sign {imp.sign[k]:+.0f}, offset {imp.offset[k]:+.12g}; "
                     f"link {imp.links[k][0]}")
    lines += [f"note: {x}" for x in imp.notes]
    lines.append("Units: m, kg, kg m^2, m/s^2, rad, N m.")
    return "\n".join(lines)
