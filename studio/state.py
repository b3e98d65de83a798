"""The studio's one state object: the current design, undo / redo, reset, atomic autosave.

Every change goes through :class:`StudioState` under its lock, so concurrent GUI callbacks never
interleave half-applied edits. Each accepted change bumps :attr:`StudioState.revision` and is
autosaved atomically (temporary file in the same folder, then ``os.replace``) as a small session
file; :func:`read_session` reads one back for the restore offer on the next start.

Reading an autosave never trusts it: the file is size-limited (4 MiB), parsed strictly (no NaN,
no duplicate keys, nesting <= 32), and every field is type- and range-checked (``saved_at`` a UNIX
time not in the future, every design value accepted by :meth:`Design.with_value`). A file that
fails is moved aside to ``<name>.corrupt-YYYYmmdd-HHMMSS`` with a warning, so the shipped or named
gait opens and the next autosave does not overwrite the evidence. A failed autosave write is kept
in :attr:`StudioState.autosave_error` until a write succeeds (for a persistent warning in the UI).
"""

from __future__ import annotations

import json
import logging
import math
import os
import stat as stat_mod
import threading
import time
from dataclasses import dataclass
from glob import escape as glob_escape
from pathlib import Path
from typing import Any

from semiquad import inputs
from semiquad.atomic_write import atomic_write
from semiquad.errors import SemiQuadError
from semiquad.model.params import MAX_LINKS
from semiquad.vhc.gait import STEP_KINDS
from semiquad.vhc.gaitfile import MAX_COEFFICIENT, MAX_ORDER, MAX_SEGMENTS, MAX_SETS
from studio.design import Design

log = logging.getLogger(__name__)

SESSION_SCHEMA = "semiquad.studio-session"
SESSION_VERSION = 1
_SESSION_KEYS = ("schema", "schema_version", "saved_at", "source", "design", "robot")
_DESIGN_KEYS = ("sets", "fixed_sets", "segments", "switches", "mu", "Q", "R", "perturbation", "name", "notes", "step")
MAX_CLOCK_SKEW = 86400.0  # [s] a saved_at further in the future than this is refused


class SessionError(SemiQuadError, ValueError):
    """An autosaved session file is unreadable, malformed or holds invalid values."""


def default_autosave_path(robot_sha256: str | None = None, port: int | None = None) -> Path:
    """``$SEMIQUAD_STUDIO_STATE/``, else ``$XDG_STATE_HOME/semiquad-studio/`` (``~/.local/state`` by
    default), then ``session-<robot>-<port>.json``: one file per robot (the first 12 hex digits of its
    file's SHA-256) and port, so that studios on other robots or ports never overwrite each other's
    session (``session.json`` without either)."""
    env = os.environ.get("SEMIQUAD_STUDIO_STATE")
    folder = Path(env) if env else Path(os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state") \
        / "semiquad-studio"
    if robot_sha256 is None and port is None:
        return folder / "session.json"
    return folder / f"session-{(robot_sha256 or 'robot')[:12]}-{port if port is not None else 'any'}.json"


@dataclass(frozen=True)
class Session:
    """An autosaved session: the design and when it was saved (UNIX time [s])."""

    design: Design
    saved_at: float
    source: str
    robot_path: str = ""  # the robot file the session was tuned on ('' in older files)
    robot_sha256: str = ""  # its SHA-256 ('' in older files)

    @property
    def when(self) -> str:
        """``saved_at`` as local date and time."""
        return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.saved_at))


def write_session(path: Path, design: Design, source: str, robot: tuple[str, str] | None = None) -> None:
    """Write the session atomically (:func:`semiquad.atomic_write.atomic_write`); ``robot``: the robot
    file's (path, SHA-256) the design is for."""
    doc: dict[str, Any] = {"schema": SESSION_SCHEMA, "schema_version": SESSION_VERSION, "saved_at": time.time(),
                           "source": source, "design": design.to_json()}
    if robot is not None:
        doc["robot"] = {"path": robot[0], "sha256": robot[1]}
    text = json.dumps(doc, allow_nan=False)
    atomic_write(path, text, make_parents=True)


def _number(v: Any, where: str, *, optional: bool = False) -> None:
    if v is None and optional:
        return
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SessionError(f"{where}: expected a finite number, found {v!r}")


def _list(v: Any, where: str) -> list:
    if not isinstance(v, list):
        raise SessionError(f"{where}: expected a list, found {type(v).__name__} {v!r}")
    return v


def _object(v: Any, where: str, keys: tuple[str, ...]) -> dict:
    if not isinstance(v, dict):
        raise SessionError(f"{where}: expected an object, found {type(v).__name__} {v!r}")
    inputs.check_keys(v, keys, where=where, error=SessionError)
    return v


def _check_design_json(d: Any, where: str) -> None:
    """Types and shapes of every field of :meth:`Design.to_json`'s output (Design.from_json casts
    silently): every set of one robot (phi0, phip of n - 1 angles; fixed sets' coefficients n rows
    of one length, the gait file's order and magnitude bounds), counts within a gait file's."""
    d = _object(d, where, _DESIGN_KEYS)
    sets, fixed, segments = (_list(d.get(k), f"{where}.{k}") for k in ("sets", "fixed_sets", "segments"))
    if len(sets) + len(fixed) > MAX_SETS or len(segments) > MAX_SEGMENTS:
        raise SessionError(f"{where}: expected at most {MAX_SETS} sets and {MAX_SEGMENTS} segments, found "
                           f"{len(sets) + len(fixed)} and {len(segments)}")
    n: int | None = None  # the robot's coordinates, from the first set

    def same_n(k: int, w: str, what: str) -> None:
        nonlocal n
        if not 2 <= k <= MAX_LINKS:
            raise SessionError(f"{w}: expected {what} for 2..{MAX_LINKS} coordinates, found {k}")
        if n is not None and k != n:
            raise SessionError(f"{w}: expected {what} for {n} coordinates (as the first set), found {k}")
        n = k

    for i, st in enumerate(sets):
        w = f"{where}.sets[{i}]"
        st = _object(st, w, ("name", "theta0", "phi0", "thetap", "phip"))
        if not isinstance(st.get("name"), str):
            raise SessionError(f"{w}.name: expected a string, found {st.get('name')!r}")
        for k in ("theta0", "thetap"):
            _number(st.get(k), f"{w}.{k}")
        for k in ("phi0", "phip"):
            for j, x in enumerate(_list(st.get(k), f"{w}.{k}")):
                _number(x, f"{w}.{k}[{j}]")
        if len(st["phip"]) != len(st["phi0"]):
            raise SessionError(f"{w}.phip: expected {len(st['phi0'])} angles (as phi0), found {len(st['phip'])}")
        same_n(len(st["phi0"]) + 1, f"{w}.phi0", "angles")
    for i, f in enumerate(fixed):
        w = f"{where}.fixed_sets[{i}]"
        f = _object(f, w, ("name", "coefficients", "phase"))
        if not isinstance(f.get("name"), str) or f.get("phase") not in ("q1", "general"):
            raise SessionError(f"{w}: expected a string name and phase 'q1' or 'general', found {f!r}")
        rows = _list(f.get("coefficients"), f"{w}.coefficients")
        for r, row in enumerate(rows):
            for j, x in enumerate(_list(row, f"{w}.coefficients[{r}]")):
                _number(x, f"{w}.coefficients[{r}][{j}]")
                if abs(x) > MAX_COEFFICIENT:
                    raise SessionError(f"{w}.coefficients[{r}][{j}]: expected |c| <= {MAX_COEFFICIENT:g}, found {x!r}")
            if not 1 <= len(row) <= MAX_ORDER + 1 or len(row) != len(rows[0]):
                raise SessionError(f"{w}.coefficients[{r}]: expected {len(rows[0])} coefficients (as row 0, at "
                                   f"most {MAX_ORDER + 1}), found {len(row)}")
        same_n(len(rows), f"{w}.coefficients", "rows")
    for i, sg in enumerate(segments):
        w = f"{where}.segments[{i}]"
        sg = _object(sg, w, ("set", "mirrored", "until", "theta_switch", "start_theta", "start_dtheta"))
        if not isinstance(sg.get("set"), str) or not isinstance(sg.get("mirrored", False), bool):
            raise SessionError(f"{w}: expected a set name and mirrored true/false, found {sg!r}")
        if sg.get("until", "turning") not in ("turning", "theta", "touchdown"):
            raise SessionError(f"{w}.until: expected 'turning', 'theta' or 'touchdown', found {sg.get('until')!r}")
        for k in ("theta_switch", "start_theta"):
            _number(sg.get(k), f"{w}.{k}", optional=True)
        _number(sg.get("start_dtheta", 0.0), f"{w}.start_dtheta")
    for i, sw in enumerate(_list(d.get("switches"), f"{where}.switches")):
        w = f"{where}.switches[{i}]"
        sw = _object(sw, w, ("segment", "until", "theta_switch"))
        seg = sw.get("segment")
        if isinstance(seg, bool) or not isinstance(seg, int) or not 0 <= seg < len(d["segments"]):
            raise SessionError(f"{w}.segment: expected a segment index 0..{len(d['segments']) - 1}, found {seg!r}")
        _number(sw.get("theta_switch"), f"{w}.theta_switch")
    for k in ("mu", "Q", "R", "perturbation"):
        _number(d.get(k), f"{where}.{k}")
    if d.get("step", "balanced") not in STEP_KINDS:
        raise SessionError(f"{where}.step: expected one of {list(STEP_KINDS)}, found {d.get('step')!r}")
    for k in ("name", "notes"):
        if not isinstance(d.get(k, ""), str):
            raise SessionError(f"{where}.{k}: expected a string, found {d.get(k)!r}")


def parse_session(data: str | bytes, source: str, *, now: float | None = None) -> Session:
    """Validate an autosave's text completely; raises :class:`SessionError` naming the field."""
    inputs.check_size(data, limit=inputs.MAX_SESSION_BYTES, what="autosave", source=source, error=SessionError)
    doc = inputs.loads_json(data, source=source, error=SessionError)
    if not isinstance(doc, dict) or doc.get("schema") != SESSION_SCHEMA or doc.get("schema_version") != SESSION_VERSION:
        raise SessionError(f"{source}: expected a {SESSION_SCHEMA!r} file of version {SESSION_VERSION}, found "
                           f"{type(doc).__name__ if not isinstance(doc, dict) else (doc.get('schema'), doc.get('schema_version'))}")
    inputs.check_keys(doc, _SESSION_KEYS, where=source, error=SessionError)
    saved_at = doc.get("saved_at")
    latest = (time.time() if now is None else now) + MAX_CLOCK_SKEW
    if isinstance(saved_at, bool) or not isinstance(saved_at, (int, float)) or not 0 <= saved_at <= latest:
        raise SessionError(f"{source}: saved_at: expected a UNIX time [s] between 0 and now, found {saved_at!r}")
    if not isinstance(doc.get("source", ""), str):
        raise SessionError(f"{source}: source: expected a string, found {doc.get('source')!r}")
    rob = doc.get("robot", {"path": "", "sha256": ""})
    rob = _object(rob, f"{source}: robot", ("path", "sha256"))
    if not isinstance(rob.get("path", ""), str) or not isinstance(rob.get("sha256", ""), str):
        raise SessionError(f"{source}: robot: expected a string path and sha256, found {rob!r}")
    _check_design_json(doc.get("design"), f"{source}: design")
    try:
        design = Design.from_json(doc["design"])
        for key in design.keys():  # the same rules and ranges as a slider edit
            design.with_value(key, design.value(key))
        design.to_gait()  # it builds: sets not degenerate, segments naming sets, switches in range
    except SemiQuadError as e:
        raise SessionError(f"{source}: design: {e}") from None
    return Session(design, float(saved_at), str(doc.get("source", "")), rob.get("path", ""), rob.get("sha256", ""))


def quarantine(path: Path) -> Path | None:
    """Move a bad autosave aside to ``<name>.corrupt-YYYYmmdd-HHMMSS`` (never overwriting); the new path,
    or None when it cannot be moved."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for k in range(100):
        dest = path.with_name(f"{path.name}.corrupt-{stamp}" + (f"-{k}" if k else ""))
        if not dest.exists():
            try:
                os.rename(path, dest)
            except OSError:
                return None
            return dest
    return None


#: a temporary autosave file older than this [s] was left by a process killed mid-write
STALE_TEMPORARY_AGE = 60.0


def remove_stale_temporaries(path: Path, *, now: float | None = None) -> list[Path]:
    """Delete the ``.<name>.*.tmp`` files :func:`semiquad.atomic_write.atomic_write` leaves beside
    ``path`` when its process is killed mid-write (older than :data:`STALE_TEMPORARY_AGE`, regular
    files only); the paths removed."""
    now = time.time() if now is None else now
    removed: list[Path] = []
    try:
        candidates = list(path.parent.glob(f".{glob_escape(path.name)}.*.tmp"))
    except OSError:
        return removed
    for tmp in candidates:
        try:
            st = tmp.lstat()
            if stat_mod.S_ISREG(st.st_mode) and now - st.st_mtime > STALE_TEMPORARY_AGE:
                tmp.unlink()
                removed.append(tmp)
        except OSError:
            continue
    return removed


def load_session(path: Path) -> tuple[Session | None, str | None]:
    """The session at ``path`` and a warning: (session, None), (None, None) when there is no file,
    or (None, warning) after a bad file was moved aside (:func:`quarantine`). Temporary files a
    killed studio left beside it are removed first (:func:`remove_stale_temporaries`); a path that
    is not a regular file (a FIFO, a device) is never opened nor moved (:class:`SessionError`)."""
    remove_stale_temporaries(path)
    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is not None and not stat_mod.S_ISREG(st.st_mode):
        raise SessionError(f"{path}: autosave: expected a regular file, found {inputs.file_kind(st.st_mode)}")
    try:
        raw = inputs.read_bytes(path, limit=inputs.MAX_SESSION_BYTES, what="autosave", error=SessionError)
        return parse_session(raw, str(path)), None
    except SessionError as e:
        if not path.exists() and not path.is_symlink():
            return None, None
        reason = str(e)
    moved = quarantine(path)
    where = f"moved aside to {moved}" if moved else "could not be moved aside (it will be overwritten by the next edit)"
    return None, f"ignoring the autosave: {reason}; {where}"


def read_session(path: Path) -> Session | None:
    """The session saved at ``path``; None when there is none or it is invalid (moved aside, logged)."""
    session, warning = load_session(path)
    if warning:
        log.warning(warning)
    return session


@dataclass(frozen=True)
class Stamp:
    """What a shown result was computed for: the design and its revision. The one rule of the studio:
    a result (plot, table, verdict, playable track) is shown as current only while
    :meth:`StudioState.is_current` holds for its stamp; otherwise it is marked stale (:func:`stale_html`)
    or hidden, and the Play tab does not offer it."""

    revision: int
    design: Design


STALE_CLASS = "sq-stale"  # the marker's class in the page


def stale_html(what: str, action: str) -> str:
    """The marker above a result computed for an older design (red, one style everywhere)."""
    import html

    return (f'<div class="{STALE_CLASS}" data-kind="error" style="font-size:0.85em;color:#b00020;'
            f'font-weight:bold;white-space:normal">older design: {html.escape(what)} computed before the last '
            f'change; {html.escape(action)} again for the current one</div>')


def restore_refusal(previous: Session | None, path: Path | None, n: int, robot_id: tuple[str, str]) -> str | None:
    """Why the autosave at ``path`` cannot be restored for this robot ((path, SHA-256) of its file); None
    when it can."""
    if path is None:
        return "autosave is off"
    if previous is None:
        return f"no autosaved session at {path}"
    if previous.robot_sha256 and previous.robot_sha256 != robot_id[1]:
        return (f"the autosave at {path} is for another robot ({previous.robot_path or 'unknown path'}, SHA-256 "
                f"{previous.robot_sha256[:12]}; this studio's robot is {robot_id[0]}, {robot_id[1][:12]})")
    if previous.design.n != n:
        return f"the autosave at {path} is for a robot with {previous.design.n} coordinates, this one has {n}"
    return None


class StudioState:
    """The current design with undo / redo / reset and autosave; thread-safe.

    Args:
        design: the design loaded from the file (what reset returns to).
        autosave: where to autosave every accepted change (None: no autosave).
        source: a label for the session (the gait file's path).
        coalesce: consecutive edits of the same key within this many seconds make one undo step
            (a slider drag); 0 makes every edit its own step.
    """

    def __init__(self, design: Design, *, autosave: Path | None = None, source: str = "",
                 coalesce: float = 0.0, history: int = 500, robot: tuple[str, str] | None = None):
        self._lock = threading.RLock()
        self._design = design
        self._loaded = design
        self._undo: list[Design] = []
        self._redo: list[Design] = []
        self._autosave = autosave
        self._source = source
        self._robot = robot  # (path, SHA-256) written with every autosave
        self._coalesce = coalesce
        self._history = history
        self._last_key: str | None = None
        self._last_time = 0.0
        self.revision = 0
        #: why the last autosave write failed; None once a write succeeds (show it until then)
        self.autosave_error: str | None = None

    @property
    def design(self) -> Design:
        with self._lock:
            return self._design

    @property
    def loaded(self) -> Design:
        with self._lock:
            return self._loaded

    def stamp(self) -> Stamp:
        """The current design and revision, for a result computed now."""
        with self._lock:
            return Stamp(self.revision, self._design)

    def is_current(self, stamp: Stamp | None) -> bool:
        """Whether a result stamped ``stamp`` shows the current design (an undo back to that design makes
        it current again)."""
        if stamp is None:
            return False
        with self._lock:
            return stamp.revision == self.revision or stamp.design == self._design

    def can_undo(self) -> bool:
        with self._lock:
            return bool(self._undo)

    def can_redo(self) -> bool:
        with self._lock:
            return bool(self._redo)

    def edit(self, key: str, value: Any) -> tuple[Design, int] | None:
        """Set one value; returns (design, revision), or None when nothing changed.

        Raises:
            DesignError: unknown key or invalid value (the state is unchanged).
        """
        with self._lock:
            new = self._design.with_value(key, value)
            if new == self._design:
                return None
            now = time.monotonic()
            merge = (self._coalesce > 0 and key == self._last_key and now - self._last_time < self._coalesce
                     and self._undo)
            if not merge:
                self._push_undo(self._design)
            self._last_key, self._last_time = key, now
            self._redo.clear()
            return self._commit(new)

    def replace(self, design: Design, *, loaded: bool = False) -> tuple[Design, int]:
        """Replace the whole design (an upload or a restore) as one undoable step."""
        with self._lock:
            self._push_undo(self._design)
            self._redo.clear()
            self._last_key = None
            if loaded:
                self._loaded = design
            return self._commit(design)

    def undo(self) -> tuple[Design, int] | None:
        with self._lock:
            if not self._undo:
                return None
            self._redo.append(self._design)
            self._last_key = None
            return self._commit(self._undo.pop())

    def redo(self) -> tuple[Design, int] | None:
        with self._lock:
            if not self._redo:
                return None
            self._undo.append(self._design)
            self._last_key = None
            return self._commit(self._redo.pop())

    def reset(self) -> tuple[Design, int] | None:
        """Back to the loaded file (undoable); None when already there."""
        with self._lock:
            if self._design == self._loaded:
                return None
            return self.replace(self._loaded)

    def _push_undo(self, d: Design) -> None:
        self._undo.append(d)
        del self._undo[: max(0, len(self._undo) - self._history)]

    def _commit(self, design: Design) -> tuple[Design, int]:
        self._design = design
        self.revision += 1
        if self._autosave is not None:
            try:
                write_session(self._autosave, design, self._source, self._robot)
                self.autosave_error = None
            except (OSError, ValueError, TypeError) as e:
                reason = e.strerror if isinstance(e, OSError) and e.strerror else str(e)
                self.autosave_error = f"autosave to {self._autosave} failed: {reason}; edits are not being saved"
                log.warning(self.autosave_error)
        return design, self.revision
