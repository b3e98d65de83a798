"""The XML side of the URDF import (:mod:`semiquad.model.urdf_import`): a safe parse, the link/joint
tree, poses, inertials, transmissions and the ``semiquad:model`` element.

The parse refuses, before building any tree: files over :data:`MAX_URDF_BYTES`, non-UTF-8 text, a
DTD (``<!DOCTYPE``) or entity declaration, more than :data:`MAX_ELEMENTS` elements, nesting deeper
than :data:`semiquad.inputs.MAX_DEPTH`. Lengths [m], masses [kg], inertias [kg m^2].
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import xml.parsers.expat
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from semiquad import inputs
from semiquad.errors import ParameterError

MAX_URDF_BYTES = 4 * inputs.MIB
MAX_ELEMENTS = 100_000
#: bounds checked before the motors' values are combined (the robot file's own bounds, which
#: :func:`semiquad.model.params.params_from_dict` checks again on the result)
MAX_N_EXPONENT = 3.0
MAX_GEAR_RATIO = 1e4
MAX_ROTOR_INERTIA = 1.0
SEMIQUAD_NS = "urn:semiquad:robot-file:1"
DRAKE_NS = "http://drake.mit.edu"


#: A URDF cannot be read as a planar chain of the robot file (the message names the joint/link). (the
#: ParameterError stage's class itself)
UrdfError = ParameterError


# --- reading XML safely ---------------------------------------------------------------------------


def parse(data: bytes | str, source: str) -> ET.Element:
    """The document's root element, after a pass that refuses DTDs, entities and huge documents."""
    inputs.check_size(data, limit=MAX_URDF_BYTES, what="URDF file", source=source, error=UrdfError)
    text = inputs.decode_text(data, source=source, error=UrdfError, what="XML")
    count = [0, 0, 0]  # elements, depth, deepest

    def doctype(*_a):
        raise UrdfError(f"{source}: expected URDF without a DTD, found <!DOCTYPE> (DTDs and entities are refused)")

    def entity(*_a):
        raise UrdfError(f"{source}: expected URDF without entities, found an <!ENTITY> declaration")

    def start(*_a):
        count[0] += 1
        count[1] += 1
        count[2] = max(count[2], count[1])
        if count[0] > MAX_ELEMENTS:
            raise UrdfError(f"{source}: expected at most {MAX_ELEMENTS} XML elements, found more")
        if count[1] > inputs.MAX_DEPTH:
            raise UrdfError(f"{source}: elements nested deeper than {inputs.MAX_DEPTH} levels")

    def end(*_a):
        count[1] -= 1

    p = xml.parsers.expat.ParserCreate(namespace_separator=" ")
    p.StartDoctypeDeclHandler = doctype
    p.EntityDeclHandler = entity
    p.StartElementHandler = start
    p.EndElementHandler = end
    try:
        p.Parse(text, True)
        return ET.fromstring(text)
    except (xml.parsers.expat.ExpatError, ET.ParseError) as e:
        raise UrdfError(f"{source}: not well-formed XML ({e})") from None


def _shown(raw: str) -> str:
    return repr(raw) if len(raw) <= 60 else repr(raw[:60]) + f"... ({len(raw)} characters)"


def number(raw: str, where: str, what: str) -> float:
    """One finite decimal number of the file (:func:`semiquad.inputs.parse_number`), else UrdfError."""
    v = inputs.parse_number(raw)
    if v is None:
        raise UrdfError(f"{where}: {what}: expected a finite number, found {_shown(raw)}")
    return v


def floats(el: ET.Element | None, attr: str, default: str, k: int, where: str) -> NDArray[np.float64]:
    raw = default if el is None else el.get(attr, default)
    words = raw.split()
    v = [inputs.parse_number(x) for x in words] if len(words) == k else None
    if v is None or any(x is None for x in v):
        raise UrdfError(f"{where}: '{attr}' expected {k} finite numbers, found {_shown(raw)}")
    return np.array(v, dtype=float)


def rpy(rpy: NDArray[np.float64]) -> NDArray[np.float64]:
    """URDF rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def origin(el: ET.Element, where: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    o = el.find("origin")
    return floats(o, "xyz", "0 0 0", 3, where), rpy(floats(o, "rpy", "0 0 0", 3, where))


@dataclass
class Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: NDArray[np.float64]
    R: NDArray[np.float64]
    axis: NDArray[np.float64]
    el: ET.Element


def tree(root: ET.Element, source: str) -> tuple[str, dict[str, ET.Element], dict[str, Joint]]:
    if root.tag != "robot":
        raise UrdfError(f"{source}: expected a <robot> root element, found <{root.tag}>")
    links: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise UrdfError(f"{source}: a <link> without a name")
        if name in links:
            raise UrdfError(f"{source}: link {name!r} defined twice")
        links[name] = el
    joints: dict[str, Joint] = {}
    child_of: dict[str, str] = {}
    for el in root.findall("joint"):
        name = el.get("name") or ""
        where = f"{source}: joint {name!r}"
        if not name or name in joints:
            raise UrdfError(f"{where}: expected a unique joint name")
        p_el, c_el = el.find("parent"), el.find("child")
        parent = p_el.get("link") if p_el is not None else None
        child = c_el.get("link") if c_el is not None else None
        for role, ln in (("parent", parent), ("child", child)):
            if ln not in links:
                raise UrdfError(f"{where}: {role} link {ln!r} is not a <link> of the file")
        assert parent is not None and child is not None  # both are links of the file (checked above)
        if child in child_of:
            raise UrdfError(f"{where}: link {child!r} is already the child of joint {child_of[child]!r} (not a tree)")
        child_of[child] = name
        xyz, R = origin(el, where)
        axis = floats(el.find("axis"), "xyz", "1 0 0", 3, where)
        if el.find("mimic") is not None:
            raise UrdfError(f"{where}: mimic joints are refused (expected independent revolute joints)")
        joints[name] = Joint(name, el.get("type", ""), parent, child, xyz, R, axis, el)
    roots = [n for n in links if n not in child_of]
    if len(roots) != 1:
        raise UrdfError(f"{source}: expected one root link, found {len(roots)}: {roots[:5]}")
    children: dict[str, list[str]] = {}
    for j in joints.values():
        children.setdefault(j.parent, []).append(j.child)
    reached, todo = {roots[0]}, [roots[0]]
    while todo:
        for c in children.get(todo.pop(), ()):
            if c not in reached:
                reached.add(c)
                todo.append(c)
    detached = [n for n in links if n not in reached]
    if detached:  # every link is some joint's child, so these form a loop of their own
        raise UrdfError(f"{source}: links {detached[:5]} are not connected to the root link {roots[0]!r} (a "
                        "detached loop): expected one tree")
    return roots[0], links, joints


def inertial(el: ET.Element, T: tuple[NDArray[np.float64], NDArray[np.float64]], where: str):
    """(mass, world COM, world inertia about the COM) of one link, or None without <inertial>."""
    inn = el.find("inertial")
    if inn is None:
        return None
    p, R = T
    xyz, Ri = origin(inn, where)
    mel = inn.find("mass")
    m = float(floats(mel, "value", "0", 1, where)[0])
    iel = inn.find("inertia")
    vals = {k: float(floats(iel, k, "0", 1, where)[0]) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    I = np.array([[vals["ixx"], vals["ixy"], vals["ixz"]], [vals["ixy"], vals["iyy"], vals["iyz"]],
                  [vals["ixz"], vals["iyz"], vals["izz"]]])
    if m < 0:
        raise UrdfError(f"{where}: expected a mass >= 0, found {m!r}")
    Rw = R @ Ri
    return m, p + R @ xyz, Rw @ I @ Rw.T


def merge(parts) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    m = float(sum(p[0] for p in parts))
    if m <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = np.asarray(sum(p[0] * p[1] for p in parts), dtype=float) / m
    I = np.zeros((3, 3))
    for mi, ci, Ii in parts:
        d = ci - c
        I += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, I


def transmissions(root: ET.Element, source: str = "<urdf>") -> dict[str, tuple[float | None, float | None]]:
    """joint name -> (gear ratio, rotor inertia) from <transmission> elements."""
    out: dict[str, tuple[float | None, float | None]] = {}
    for tr in root.findall("transmission"):
        act = tr.find("actuator")
        jel = tr.find("joint")
        if jel is None or act is None:
            continue
        where = f"{source}: transmission {tr.get('name', '')!r}"
        ratio = rotor = None
        red = act.find("mechanicalReduction")
        if red is None:
            red = tr.find("mechanicalReduction")
        if red is not None and red.text and red.text.strip():
            ratio = number(red.text, where, "mechanicalReduction")
        for el in act:
            tag = el.tag.split("}")[-1]
            value = el.get("value")
            if tag == "gear_ratio" and value:
                ratio = number(value, where, "gear_ratio")
            elif tag == "rotor_inertia" and value:
                rotor = number(value, where, "rotor_inertia")
        out[jel.get("name", "")] = (ratio, rotor)
    return out


def mass(el: ET.Element) -> float:
    mel = el.find("inertial/mass")
    if mel is None:
        return 0.0
    v = inputs.parse_number(mel.get("value", "0"))
    return float("nan") if v is None else v


def semiquad_meta(root: ET.Element, source: str) -> dict:
    el = root.find(f"{{{SEMIQUAD_NS}}}model")
    if el is None:
        return {}
    out: dict = {}
    for key in ("g", "N_exponent"):
        value = el.get(key)
        if value is not None:
            out[key] = number(value, f"{source}: semiquad:model", key)
    if not 0.0 <= out.get("N_exponent", 2.0) <= MAX_N_EXPONENT:  # before N ** N_exponent can overflow
        raise UrdfError(f"{source}: semiquad:model: N_exponent: expected 0 <= N_exponent <= {MAX_N_EXPONENT:g}, "
                        f"found {out['N_exponent']!r}")
    s_from_end = el.get("s_from_end")
    if s_from_end is not None:
        words = s_from_end.split()
        if any(w not in ("true", "false") for w in words):
            raise UrdfError(f"{source}: semiquad:model s_from_end: expected 'true'/'false' words, found {words}")
        out["s_from_end"] = [w == "true" for w in words]
    for key in ("name", "provenance"):
        if el.get(key) is not None:
            out[key] = el.get(key)
    return out
