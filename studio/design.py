"""The studio's editable design: every value a slider can change, as one immutable record.

A :class:`Design` is what the user tunes: for each linear constraint set (eq. 36) theta0, phi0
(n-1 values), thetap, phip; for each switching segment its switching surface (dtheta = 0 or
theta = theta_s); the friction coefficient; the controller's Q and R weights and the closed-loop
perturbation. Polynomial sets of a loaded file are carried along unchanged (no sliders).

Edits address a value by a key string: ``"C1.theta0"``, ``"C1.phi0.2"``, ``"C2.thetap"``,
``"seg0.until"``, ``"seg0.theta_switch"``, ``"mu"``, ``"Q"``, ``"R"``, ``"perturbation"``.
A Design can always be built, even when its gait cannot (theta0 == thetap): :meth:`Design.to_gait`
raises the library's error then, and the studio reports it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.vhc.constraints import ConstraintSet, linear_constraints, polynomial_constraints
from semiquad.vhc.gait import Gait, Segment, Until, compute_gait
from semiquad.vhc.gaitfile import MAX_ANGLE, MAX_MU, GaitDocument


class DesignError(SemiQuadError, ValueError):
    """An edit names an unknown value or gives it an invalid value."""


#: the range of every value an edit may set, a slider's or a restored session's alike: Q and R as
#: their log10 sliders allow (10^-3..10^3), the perturbation as its slider, mu and the angles as a
#: gait file allows (a slider's range around the value lies inside)
VALUE_RANGES: dict[str, tuple[float, float]] = {
    "mu": (0.0, MAX_MU), "Q": (1e-3, 1e3), "R": (1e-3, 1e3), "perturbation": (0.0, 0.1),
    "angle": (-MAX_ANGLE, MAX_ANGLE),
}


def value_range(key: str) -> tuple[float, float]:
    """[lo, hi] of the value under ``key`` (:data:`VALUE_RANGES`; mu must also be > 0)."""
    return VALUE_RANGES.get(key, VALUE_RANGES["angle"])


@dataclass(frozen=True)
class LinearSet:
    """One linear constraint set by its initial and midpoint configurations (eq. 36) [rad]."""

    name: str
    theta0: float
    phi0: tuple[float, ...]
    thetap: float
    phip: tuple[float, ...]


@dataclass(frozen=True)
class Switch:
    """The switching surface ending segment ``segment``: 'turning' (dtheta = 0) or 'theta'."""

    segment: int
    until: Until
    theta_switch: float


@dataclass(frozen=True)
class Design:
    """Everything the studio edits (see the module docstring). Immutable; edit with :meth:`with_value`."""

    sets: tuple[LinearSet, ...]
    fixed_sets: tuple[tuple[str, tuple[tuple[float, ...], ...], str], ...]  # (name, coeffs, phase)
    segments: tuple[Segment, ...]
    switches: tuple[Switch, ...]
    mu: float
    Q: float = 1.0
    R: float = 1.0
    perturbation: float = 0.01
    name: str = ""
    notes: str = ""
    step: str = "balanced"  # the gait's step kind (semiquad.vhc.gait.Gait.step): its touchdown check

    # --- construction ----------------------------------------------------------------------------

    @classmethod
    def from_document(cls, doc: GaitDocument, robot: Robot | None = None) -> Design:
        """The design of a loaded gait file.

        A switching surface at dtheta = 0 gets, as its theta_s for when the user switches to
        'theta', the turning point the gait reaches on ``robot`` (or the set's theta0 without one).
        """
        g = doc.gait
        sets: list[LinearSet] = []
        fixed: list[tuple[str, tuple[tuple[float, ...], ...], str]] = []
        for name, cs in g.sets.items():
            d = cs.definition or {}
            if d.get("kind") == "linear":
                sets.append(LinearSet(name, float(d["theta0"]), tuple(map(float, d["phi0"])),
                                      float(d["thetap"]), tuple(map(float, d["phip"]))))
            else:
                fixed.append((name, tuple(tuple(map(float, r)) for r in cs.coeffs), cs.phase))
        ends = _segment_ends(robot, g)
        switches = []
        segments = list(g.segments)
        for i, s in enumerate(g.segments):
            nxt = g.segments[i + 1] if i + 1 < len(g.segments) else None
            if nxt is not None and nxt.mirrored == s.mirrored and nxt.start_theta is None:
                th = s.theta_switch
                if th is None:
                    th = ends[i] if ends else float((g.constraint_set(s).definition or {}).get("theta0", 0.0))
                switches.append(Switch(i, s.until, round(float(th), 6)))
                segments[i] = dataclasses.replace(s, until="turning", theta_switch=None)  # the Switch owns it
        lin = {s.name: s for s in sets}
        first = segments[0]
        if first.set in lin and not first.mirrored and first.start_theta == lin[first.set].theta0:
            segments[0] = dataclasses.replace(first, start_theta=None)  # follows the set's theta0
        return cls(tuple(sets), tuple(fixed), tuple(segments), tuple(switches), float(g.mu),
                   name=g.name, notes=g.notes, step=g.step)

    @property
    def n(self) -> int:
        """Number of coordinates of the robot the design is for."""
        if self.sets:
            return len(self.sets[0].phi0) + 1
        return len(self.fixed_sets[0][1])

    def structure(self) -> tuple:
        """What the GUI's layout depends on (set names and sizes, switching segments)."""
        return (tuple((s.name, len(s.phi0)) for s in self.sets), tuple(w.segment for w in self.switches))

    # --- edits -----------------------------------------------------------------------------------

    def keys(self) -> list[str]:
        """Every editable key, in panel order."""
        out = []
        for s in self.sets:
            out.append(f"{s.name}.theta0")
            out += [f"{s.name}.phi0.{i}" for i in range(len(s.phi0))]
            out.append(f"{s.name}.thetap")
            out += [f"{s.name}.phip.{i}" for i in range(len(s.phip))]
        for w in self.switches:
            out += [f"seg{w.segment}.until", f"seg{w.segment}.theta_switch"]
        return out + ["mu", "Q", "R", "perturbation"]

    def value(self, key: str) -> Any:
        """The current value under ``key``."""
        head, _, rest = key.partition(".")
        if not rest:
            if head in ("mu", "Q", "R", "perturbation"):
                return getattr(self, head)
            raise DesignError(f"unknown key {key!r}; expected one of {self.keys()}")
        if head.startswith("seg"):
            w = self._switch(key, head)
            if rest not in ("until", "theta_switch"):
                raise DesignError(f"unknown key {key!r}: expected seg<i>.until or seg<i>.theta_switch")
            return getattr(w, rest)
        s = self._set(key, head)
        field, _, idx = rest.partition(".")
        if field in ("theta0", "thetap") and not idx:
            return getattr(s, field)
        if field in ("phi0", "phip") and idx.isdigit() and int(idx) < len(getattr(s, field)):
            return getattr(s, field)[int(idx)]
        raise DesignError(f"unknown key {key!r}; expected one of {self.keys()}")

    def with_set_added(self) -> Design:
        """One more linear set (eq. 36) after the front step's last segment, to tune from there: a copy
        of that segment's line named ``S<k>``; the old last segment now switches at dtheta = 0 (its
        turning point, where the copy starts continuously) and the new one takes over its end.

        Raises:
            DesignError: the design has no linear set to start from.
        """
        if not self.sets:
            raise DesignError("adding a set: expected a linear constraint set to copy, found only polynomial sets")
        front = [i for i, s in enumerate(self.segments) if not s.mirrored]
        k = front[-1] if front else len(self.segments) - 1
        last = self.segments[k]
        lin = {s.name: s for s in self.sets}
        src = lin.get(last.set, self.sets[-1])
        taken = set(lin) | {f[0] for f in self.fixed_sets}
        name = next(f"S{j}" for j in range(len(taken) + 1, len(taken) + 100) if f"S{j}" not in taken)
        owned = next((w for w in self.switches if w.segment == k), None)  # k already switches (mirrored step next)
        end_until, end_theta = (owned.until, owned.theta_switch) if owned else (last.until, last.theta_switch)
        new_seg = Segment(name, until=end_until if owned is None else "turning", theta_switch=None)
        segments = (*self.segments[:k], dataclasses.replace(last, until="turning", theta_switch=None), new_seg,
                    *self.segments[k + 1:])
        switches = [Switch(w.segment + 1 if w.segment > k else w.segment, w.until, w.theta_switch)
                    for w in self.switches if w.segment != k]
        switches.append(Switch(k, "turning", round(float(end_theta if end_theta is not None else src.thetap), 6)))
        if owned is not None:
            switches.append(Switch(k + 1, owned.until, owned.theta_switch))
        sets = (*self.sets, dataclasses.replace(src, name=name))
        return dataclasses.replace(self, sets=sets, segments=segments,
                                   switches=tuple(sorted(switches, key=lambda w: w.segment)))

    def with_mirrored_step(self) -> Design:
        """The hind step (thesis section 4.2.3): the front step's segments again, in reverse order,
        mirrored (stance on the front foot), after a touchdown; for a front-back symmetric robot.

        Raises:
            DesignError: the design already has a mirrored step.
        """
        if any(s.mirrored for s in self.segments):
            raise DesignError("adding the mirrored step: expected a design without one, found mirrored segments")
        front = self.segments
        k0 = len(front)
        hind = tuple(Segment(s.set, mirrored=True) for s in reversed(front))
        segments = (*front, *hind)
        # the hind step's surfaces at its turning points; theta_s as the mirror sees it (a -> pi - a)
        switches = list(self.switches)
        switches += [Switch(k0 + i, "turning", round(math.pi - w.theta_switch, 6))
                     for i, w in enumerate(reversed(self.switches))]
        return dataclasses.replace(self, segments=segments, switches=tuple(sorted(switches, key=lambda w: w.segment)))

    def with_value(self, key: str, value: Any) -> Design:
        """A copy with ``key`` set to ``value``; raises :class:`DesignError` for bad keys or values."""
        self.value(key)  # validates the key
        head, _, rest = key.partition(".")
        if head.startswith("seg") and rest == "until":
            if value not in ("turning", "theta"):
                raise DesignError(f"{key}: expected 'turning' or 'theta', found {value!r}")
            return self._replace_switch(head, until="theta" if value == "theta" else "turning")
        v = _finite(key, value)
        lo, hi = value_range(head if not rest else "angle")
        if not rest and head != "perturbation" and v <= 0:
            raise DesignError(f"{key}: expected a value > 0, found {v!r}")
        if not lo <= v <= hi:
            raise DesignError(f"{key}: expected a value in [{lo:.6g}, {hi:.6g}], found {v:.6g}")
        if not rest:
            changes: dict[str, Any] = {head: v}
            return dataclasses.replace(self, **changes)
        if head.startswith("seg"):
            return self._replace_switch(head, theta_switch=v)
        s = self._set(key, head)
        field, _, idx = rest.partition(".")
        if idx:
            vals = list(getattr(s, field))
            vals[int(idx)] = v
            changes = {field: tuple(vals)}
        else:
            changes = {field: v}
        s2 = dataclasses.replace(s, **changes)
        return dataclasses.replace(self, sets=tuple(s2 if x.name == s.name else x for x in self.sets))

    def _set(self, key: str, name: str) -> LinearSet:
        for s in self.sets:
            if s.name == name:
                return s
        raise DesignError(f"unknown key {key!r}: no linear set {name!r} (sets: {[s.name for s in self.sets]})")

    def _switch(self, key: str, head: str) -> Switch:
        for w in self.switches:
            if head == f"seg{w.segment}":
                return w
        raise DesignError(f"unknown key {key!r}: segment is not a switching segment "
                          f"(switching: {[w.segment for w in self.switches]})")

    def _replace_switch(self, head: str, **kw: Any) -> Design:
        sw = tuple(dataclasses.replace(w, **kw) if head == f"seg{w.segment}" else w for w in self.switches)
        return dataclasses.replace(self, switches=sw)

    # --- to the library --------------------------------------------------------------------------

    def constraint_sets(self) -> dict[str, ConstraintSet]:
        """The constraint sets (raises ConstraintError for a degenerate linear set)."""
        out: dict[str, ConstraintSet] = {}
        for s in self.sets:
            out[s.name] = linear_constraints(s.theta0, list(s.phi0), s.thetap, list(s.phip), name=s.name)
        for name, coeffs, phase in self.fixed_sets:
            rows = [list(r) for r in coeffs]
            if phase == "general":
                out[name] = ConstraintSet(np.array(rows, dtype=float), "general", {"kind": "polynomial"}, name)
            else:
                out[name] = polynomial_constraints(rows[1:], name=name)
        return out

    def to_gait(self) -> Gait:
        """The library's gait (raises a SemiQuadError when it cannot be built)."""
        segs = list(self.segments)
        for w in self.switches:
            s = segs[w.segment]
            if w.until == "theta":
                if not math.isfinite(w.theta_switch):
                    raise DesignError(f"segment {w.segment}: switching at theta needs a value of theta_s")
                segs[w.segment] = dataclasses.replace(s, until="theta", theta_switch=w.theta_switch)
            else:
                segs[w.segment] = dataclasses.replace(s, until=w.until, theta_switch=None)
        # segment 0 starts from rest at its linear set's theta0 (the thesis's start) unless the file
        # gave another start
        first = segs[0]
        lin = {s.name: s for s in self.sets}
        if first.start_theta is None and first.set in lin and not first.mirrored:
            segs[0] = dataclasses.replace(first, start_theta=lin[first.set].theta0)
        return Gait(sets=self.constraint_sets(), segments=tuple(segs), mu=self.mu, name=self.name, notes=self.notes,
                    step=self.step)  # type: ignore[arg-type]  # checked by Gait

    def to_document(self, robot_file: str | None = None, robot_sha256: str | None = None,
                    robot_name: str | None = None) -> GaitDocument:
        return GaitDocument(self.to_gait(), robot_file, robot_sha256, robot_name)

    # --- session files ---------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (the autosaved session)."""
        return {
            "sets": [dataclasses.asdict(s) for s in self.sets],
            "fixed_sets": [{"name": n, "coefficients": [list(r) for r in c], "phase": p}
                           for n, c, p in self.fixed_sets],
            "segments": [dataclasses.asdict(s) for s in self.segments],
            "switches": [dataclasses.asdict(w) for w in self.switches],
            "mu": self.mu, "Q": self.Q, "R": self.R, "perturbation": self.perturbation,
            "name": self.name, "notes": self.notes, "step": self.step,
        }

    @classmethod
    def from_json(cls, d: Any) -> Design:
        """Inverse of :meth:`to_json`; raises :class:`DesignError` on anything malformed."""
        try:
            sets = tuple(LinearSet(str(s["name"]), float(s["theta0"]), tuple(map(float, s["phi0"])),
                                   float(s["thetap"]), tuple(map(float, s["phip"]))) for s in d["sets"])
            fixed = tuple((str(f["name"]), tuple(tuple(map(float, r)) for r in f["coefficients"]), str(f["phase"]))
                          for f in d["fixed_sets"])
            segs = tuple(Segment(**s) for s in d["segments"])
            # an unknown ``until`` is refused by the Gait (GaitError) when the design is run
            sw = tuple(Switch(int(w["segment"]), cast(Until, str(w["until"])), float(w["theta_switch"]))
                       for w in d["switches"])
            out = cls(sets, fixed, segs, sw, float(d["mu"]), float(d["Q"]), float(d["R"]),
                      float(d["perturbation"]), str(d.get("name", "")), str(d.get("notes", "")),
                      str(d.get("step", "balanced")))
        except (KeyError, TypeError, ValueError) as e:
            raise DesignError(f"malformed session: {type(e).__name__}: {e}") from None
        if not (sets or fixed) or not segs:
            raise DesignError("malformed session: no sets or no segments")
        return out


def _segment_ends(robot: Robot | None, gait: Gait) -> list[float] | None:
    if robot is None:
        return None
    try:
        return [r.swing.theta_end for r in compute_gait(robot, gait).segments]
    except SemiQuadError:
        return None


def _finite(key: str, value: Any) -> float:
    if isinstance(value, bool):
        raise DesignError(f"{key}: expected a number, found {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DesignError(f"{key}: expected a number, found {value!r}") from None
    if not math.isfinite(v):
        raise DesignError(f"{key}: expected a finite number, found {v!r}")
    return v
