"""The constraint-set / gait file format (JSON), schema version 1.

Example (the shipped ``assets/gaits/thesis_balanced.json``)::

    {
      "schema": "semiquad.gait", "schema_version": 1,
      "name": "thesis balanced gait", "phase_variable": "q1",
      "units": {"angle": "rad", "time": "s", "length": "m"},
      "robot": {"file": "../robots/semiquad.toml", "sha256": "...", "links": 5},
      "mu": 0.6,
      "sets": [{"name": "C1", "kind": "linear", "theta0": 2.895, "phi0": [...], "thetap": 2.86,
                "phip": [...], "coefficients": [[1.0, 0.0], ...]}, ...],
      "segments": [{"set": "C1", "mirrored": false, "until": "turning", "theta_switch": null,
                    "start_theta": 2.895, "start_dtheta": 0.0}, ...],
      "notes": "free text"
    }

``step`` (optional, default "balanced") is the step kind of :class:`~semiquad.vhc.gait.Gait`: "leap"
for a step that lands with speed on purpose (its touchdown check only reports the speed).

A set is ``kind: "linear"`` (eq. 36 from an initial and a midpoint configuration; ``coefficients``
holds the derived lines and must agree with the definition) or ``kind: "polynomial"`` (``phase``
"q1" or "general", ``coefficients`` of every q_i highest power first). The robot path is relative to
the gait file. Loading validates everything and either returns a complete :class:`GaitDocument` or
raises one :class:`GaitFileError`; a file of a newer schema version is refused. Round trip is exact
(floats are written with ``repr``, which Python reads back bit for bit).

Limits and units (anything else is refused with a :class:`GaitFileError` naming the field):
the file at most 2 MiB (:data:`semiquad.inputs.MAX_GAIT_BYTES`), nesting <= 32, no duplicate keys
(JSON readers disagree on which value wins); at most :data:`MAX_SETS` sets and
:data:`MAX_SEGMENTS` segments; ``units`` must be ``{"angle": "rad", "time": "s", "length": "m"}``
(values are read in these units, so another unit is refused rather than misread);
``phase_variable`` is "q1" or "general" (and "q1" only if every set's phase is q1); 0 < mu <= 10;
angles (theta0, phi0, thetap, phip, theta_switch, start_theta) within +-4 pi rad;
|start_dtheta| <= 100 rad/s; coefficients |c| <= 1e12 with at most 25 per row (order 24).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semiquad import inputs
from semiquad.atomic_write import atomic_write
from semiquad.errors import ConstraintError
from semiquad.model.params import ASSETS, MAX_LINKS
from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet, linear_constraints
from semiquad.vhc.gait import STEP_KINDS, Gait, GaitError, Segment

SCHEMA = "semiquad.gait"
SCHEMA_VERSION = 1
DEFAULT_GAIT = ASSETS / "gaits" / "thesis_balanced.json"
SHIPPED_ROBOTS = ASSETS / "robots"
_TOP = {"schema", "schema_version", "name", "phase_variable", "units", "robot", "mu", "sets", "segments", "notes",
        "step"}
_SEG = {"set", "mirrored", "until", "theta_switch", "start_theta", "start_dtheta"}
_LINEAR = {"name", "kind", "theta0", "phi0", "thetap", "phip", "coefficients"}
_POLY = {"name", "kind", "phase", "coefficients"}
UNITS = {"angle": "rad", "time": "s", "length": "m"}
MAX_SETS = 32
MAX_SEGMENTS = 64
MAX_ORDER = 24
MAX_COEFFICIENT = 1e12
MAX_ANGLE = 4 * math.pi  # [rad]
MAX_DTHETA = 100.0  # [rad/s]
MAX_MU = 10.0


#: A gait file is not valid JSON, of an unknown or newer schema, or inconsistent. (the ConstraintError
#: stage's class itself)
GaitFileError = ConstraintError


@dataclass(frozen=True)
class GaitDocument:
    """A gait and the robot it was tuned for: its file (relative to the gait file, or absolute; None for
    a shipped robot found by its hash), that file's SHA-256, and the robot's name (for messages)."""

    gait: Gait
    robot_file: str | None = None
    robot_sha256: str | None = None
    robot_name: str | None = None


def file_sha256(path: str | Path) -> str:
    import hashlib

    data = inputs.read_bytes(path, limit=inputs.MAX_ROBOT_BYTES, what="robot file", error=GaitFileError)
    return hashlib.sha256(data).hexdigest()


def _set_to_json(cs: ConstraintSet) -> dict[str, Any]:
    d = cs.definition or {}
    out: dict[str, Any] = {"name": cs.name}
    if d.get("kind") == "linear":
        out.update(kind="linear", theta0=d["theta0"], phi0=list(d["phi0"]), thetap=d["thetap"], phip=list(d["phip"]))
    else:
        out.update(kind="polynomial", phase=cs.phase)
    out["coefficients"] = cs.coeffs.tolist()
    return out


def to_json_dict(doc: GaitDocument) -> dict[str, Any]:
    g = doc.gait
    return {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "name": g.name,
        "phase_variable": "q1" if all(cs.phase == "q1" for cs in g.sets.values()) else "general",
        "units": {"angle": "rad", "time": "s", "length": "m"},
        "robot": {"file": doc.robot_file, "sha256": doc.robot_sha256,
                  "links": next(iter(g.sets.values())).n,
                  **({"name": doc.robot_name} if doc.robot_name is not None else {})},
        "mu": g.mu,
        "sets": [_set_to_json(cs) for cs in g.sets.values()],
        "segments": [
            {"set": s.set, "mirrored": s.mirrored, "until": s.until, "theta_switch": s.theta_switch,
             "start_theta": s.start_theta, "start_dtheta": s.start_dtheta}
            for s in g.segments
        ],
        "notes": g.notes,
        **({"step": g.step} if g.step != "balanced" else {}),  # optional; absent means 'balanced'
    }


def dumps_gait(doc: GaitDocument) -> str:
    """The document as JSON text (indented, keys in schema order)."""
    return json.dumps(to_json_dict(doc), indent=2, allow_nan=False) + "\n"


def _err(where: str, msg: str) -> GaitFileError:
    return GaitFileError(f"{where}: {msg}")


def _num(d, key, where, *, optional=False, bound: float | None = MAX_ANGLE, unit: str = "rad"):
    v = d.get(key)
    if v is None and optional:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(where, f"'{key}' expected a finite number, found {v!r}")
    if bound is not None and abs(v) > bound:
        raise _err(where, f"'{key}' expected a value within +-{bound:.4g} {unit}, found {v!r}")
    return float(v)


def _angles(d, key, where) -> list[float]:
    v = d.get(key)
    if not isinstance(v, list) or not v or len(v) > MAX_LINKS:
        raise _err(where, f"'{key}' expected a list of 1..{MAX_LINKS} angles [rad], found {v!r}")
    return [_num({key: x}, key, f"{where}: {key}[{i}]") for i, x in enumerate(v)]


def _coefficients(coeffs: Any, where: str) -> np.ndarray:
    rows_ok = isinstance(coeffs, list) and coeffs and all(isinstance(r, list) for r in coeffs)
    if not rows_ok:
        raise _err(where, f"'coefficients' expected a matrix (a list of rows) of numbers, found {coeffs!r}")
    if len(coeffs) > MAX_LINKS or any(len(r) > MAX_ORDER + 1 for r in coeffs):
        raise _err(where, f"'coefficients' expected at most {MAX_LINKS} rows of at most {MAX_ORDER + 1} "
                          f"numbers (order {MAX_ORDER}), found {len(coeffs)} rows of up to "
                          f"{max(len(r) for r in coeffs)}")
    for i, r in enumerate(coeffs):
        for j, x in enumerate(r):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise _err(where, f"'coefficients[{i}][{j}]' expected a finite number, found {x!r}")
            if abs(x) > MAX_COEFFICIENT:
                raise _err(where, f"'coefficients[{i}][{j}]' expected |c| <= {MAX_COEFFICIENT:g}, found {x!r}")
    if len({len(r) for r in coeffs}) != 1:
        raise _err(where, f"'coefficients' expected rows of equal length, found lengths {[len(r) for r in coeffs]}")
    return np.array(coeffs, dtype=float)


def _set_from_json(d: Any, where: str, n_links: int | None) -> ConstraintSet:
    if not isinstance(d, dict):
        raise _err(where, f"expected an object, found {type(d).__name__}")
    name = d.get("name")
    if not isinstance(name, str) or not name:
        raise _err(where, f"'name' expected a non-empty string, found {name!r}")
    where = f"{where} ({name})"
    kind = d.get("kind")
    c = _coefficients(d.get("coefficients"), where)
    try:
        if kind == "linear":
            inputs.check_keys(d, _LINEAR, where=where, error=GaitFileError)
            cs = linear_constraints(_num(d, "theta0", where), _angles(d, "phi0", where), _num(d, "thetap", where),
                                    _angles(d, "phip", where), name=name)
            if cs.coeffs.shape != c.shape or not np.allclose(cs.coeffs, c, rtol=1e-12, atol=1e-12):
                raise _err(where, "the stored coefficients do not match the initial/midpoint definition (eq. 36)")
        elif kind == "polynomial":
            inputs.check_keys(d, _POLY, where=where, error=GaitFileError)
            phase = d.get("phase", "q1")
            cs = ConstraintSet(c, phase, {"kind": "polynomial"}, name)
        else:
            raise _err(where, f"'kind' expected 'linear' or 'polynomial', found {kind!r}")
    except ConstraintError as e:
        raise _err(where, str(e)) from None
    if n_links is not None and cs.n != n_links:
        raise _err(where, f"expected {n_links} coordinates (robot.links), found {cs.n}")
    return cs


def loads_gait(text: str | bytes, source: str = "<gait>") -> GaitDocument:
    """Parse and validate gait JSON; raises :class:`GaitFileError` naming the source and the field."""
    inputs.check_size(text, limit=inputs.MAX_GAIT_BYTES, what="gait file", source=source, error=GaitFileError)
    data = inputs.loads_json(text, source=source, error=GaitFileError)
    if not isinstance(data, dict):
        raise _err(source, f"expected a JSON object, found {type(data).__name__}")
    if data.get("schema") != SCHEMA:
        raise _err(source, f"'schema' expected {SCHEMA!r}, found {data.get('schema')!r}")
    ver = data.get("schema_version")
    if isinstance(ver, bool) or not isinstance(ver, int):
        raise _err(source, f"'schema_version' expected an integer, found {ver!r}")
    if ver > SCHEMA_VERSION:
        raise _err(source, f"written by a newer schema (version {ver}); this semiquad reads up to {SCHEMA_VERSION}: upgrade semiquad")
    if ver < 1:
        raise _err(source, f"'schema_version' expected >= 1, found {ver}")
    inputs.check_keys(data, _TOP, where=source, error=GaitFileError)
    units = data.get("units", UNITS)
    if not isinstance(units, dict):
        raise _err(source, f"'units' expected an object like {UNITS}, found {units!r}")
    inputs.check_keys(units, UNITS, where=f"{source}: units", error=GaitFileError)
    for k, v in units.items():
        if v != UNITS[k]:
            raise _err(source, f"'units.{k}' expected {UNITS[k]!r} (values are read in {UNITS[k]}; convert the "
                               f"file), found {v!r}")
    phase_variable = data.get("phase_variable", "q1")
    if phase_variable not in ("q1", "general"):
        raise _err(source, f"'phase_variable' expected 'q1' or 'general', found {phase_variable!r}")
    robot = data.get("robot") or {}
    if not isinstance(robot, dict):
        raise _err(source, f"'robot' expected an object, found {robot!r}")
    inputs.check_keys(robot, ("file", "sha256", "links", "name"), where=f"{source}: robot", error=GaitFileError)
    n_links = robot.get("links")
    if n_links is not None and (isinstance(n_links, bool) or not isinstance(n_links, int)
                                or not 2 <= n_links <= MAX_LINKS):
        raise _err(source, f"'robot.links' expected an integer 2..{MAX_LINKS}, found {n_links!r}")
    for key in ("file", "sha256", "name"):
        if robot.get(key) is not None and not isinstance(robot[key], str):
            raise _err(source, f"'robot.{key}' expected a string, found {robot[key]!r}")
    sets_json = data.get("sets")
    if not isinstance(sets_json, list) or not sets_json:
        raise _err(source, "'sets' expected a non-empty list of constraint sets")
    if len(sets_json) > MAX_SETS:
        raise _err(source, f"'sets' expected at most {MAX_SETS} constraint sets, found {len(sets_json)}")
    sets: dict[str, ConstraintSet] = {}
    for i, sj in enumerate(sets_json):
        cs = _set_from_json(sj, f"{source}: sets[{i}]", n_links)
        if cs.name in sets:
            raise _err(source, f"sets[{i}]: duplicate set name {cs.name!r}")
        sets[cs.name] = cs
    if len({cs.n for cs in sets.values()}) != 1:
        raise _err(source, "every set must have the same number of coordinates")
    general = [cs.name for cs in sets.values() if cs.phase != "q1"]
    if phase_variable == "q1" and general:
        raise _err(source, f"'phase_variable' is 'q1' but set {general[0]!r} has phase 'general' (expected "
                           "'general' for such a file)")
    segs_json = data.get("segments")
    if not isinstance(segs_json, list) or not segs_json:
        raise _err(source, "'segments' expected a non-empty list")
    if len(segs_json) > MAX_SEGMENTS:
        raise _err(source, f"'segments' expected at most {MAX_SEGMENTS} segments, found {len(segs_json)}")
    segments = []
    for i, sj in enumerate(segs_json):
        where = f"{source}: segments[{i}]"
        if not isinstance(sj, dict):
            raise _err(where, f"expected an object, found {sj!r}")
        inputs.check_keys(sj, _SEG, where=where, error=GaitFileError)
        if not isinstance(sj.get("set"), str):
            raise _err(where, f"'set' expected a set name, found {sj.get('set')!r}")
        mirrored = sj.get("mirrored", False)
        if not isinstance(mirrored, bool):
            raise _err(where, f"'mirrored' expected true or false, found {mirrored!r}")
        until = sj.get("until", "turning")
        segments.append(
            Segment(
                set=sj["set"],
                mirrored=mirrored,
                until=until,
                theta_switch=_num(sj, "theta_switch", where, optional=True),
                start_theta=_num(sj, "start_theta", where, optional=True),
                start_dtheta=_num(sj, "start_dtheta", where, optional=True, bound=MAX_DTHETA, unit="rad/s") or 0.0,
            )
        )
    name = data.get("name", "")
    notes = data.get("notes", "")
    if not isinstance(name, str) or not isinstance(notes, str):
        raise _err(source, "'name' and 'notes' expected strings")
    mu = _num(data, "mu", source, optional=True, bound=None)
    if mu is not None and not 0 < mu <= MAX_MU:
        raise _err(source, f"'mu' expected a friction coefficient 0 < mu <= {MAX_MU:g}, found {mu!r}")
    step = data.get("step", "balanced")
    if step not in STEP_KINDS:
        raise _err(source, f"'step' expected one of {list(STEP_KINDS)}, found {step!r}")
    try:
        gait = Gait(sets=sets, segments=tuple(segments), mu=0.6 if mu is None else mu, name=name, notes=notes,
                    step=step)
    except GaitError as e:
        raise _err(source, str(e)) from None
    return GaitDocument(gait, robot.get("file"), robot.get("sha256"), robot.get("name"))


def load_gait(path: str | Path | None = None) -> GaitDocument:
    """Load a gait file (``None``: the shipped thesis gait)."""
    p = Path(path) if path is not None else DEFAULT_GAIT
    text = inputs.read_bytes(p, limit=inputs.MAX_GAIT_BYTES, what="gait file", error=GaitFileError)
    return loads_gait(text, source=str(p))


def resolve_robot_path(doc: GaitDocument, gait_path: str | Path | None) -> Path | None:
    """The robot file a document names: its ``file`` resolved against the gait file's folder when that
    exists, else the shipped robot (``assets/robots``) whose content has the document's SHA-256 (so a
    gait saved anywhere finds a shipped robot), else the named path (missing: see
    :func:`robot_not_found`). None when the document names no robot at all."""
    base = Path(gait_path).parent if gait_path is not None else DEFAULT_GAIT.parent
    named = (base / doc.robot_file).resolve() if doc.robot_file is not None else None
    if named is not None and named.is_file():
        return named
    if doc.robot_sha256:
        for p in sorted(SHIPPED_ROBOTS.glob("*.toml")):
            if file_sha256(p) == doc.robot_sha256:
                return p.resolve()
    return named


def load_gait_and_robot(gait_path: str | Path | None = None,
                        robot_path: str | Path | None = None) -> tuple[GaitDocument, Robot]:
    """A gait file (``None``: the shipped thesis gait) and its robot: ``robot_path``, else the one the
    document names (:func:`resolve_robot_path`; the shipped robot when it names none)."""
    doc = load_gait(gait_path)
    return doc, Robot.load(robot_path if robot_path is not None else resolve_robot_path(doc, gait_path))


def robot_not_found(doc: GaitDocument, path: Path | None) -> str:
    """What to say when the robot a document names cannot be found."""
    who = f"the robot {doc.robot_name!r}" if doc.robot_name else "its robot"
    sha = f" (SHA-256 {doc.robot_sha256[:12]}...)" if doc.robot_sha256 else ""
    where = f"at {path}" if path is not None else "by file"
    return (f"the gait was tuned for {who}{sha}, which is not found {where} nor among the shipped robots "
            f"in {SHIPPED_ROBOTS}; pass the robot file (--robot)")


def save_gait(doc: GaitDocument, path: str | Path) -> None:
    """Write atomically (:func:`semiquad.atomic_write.atomic_write`)."""
    atomic_write(path, dumps_gait(doc))
