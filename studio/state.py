"""The studio's one state object: the current design, undo / redo, reset, atomic autosave.

Every change goes through :class:`StudioState` under its lock, so concurrent GUI callbacks never
interleave half-applied edits. Each accepted change bumps :attr:`StudioState.revision` and is
autosaved atomically (temporary file in the same folder, then ``os.replace``) as a small session
file; :func:`read_session` reads one back for the restore offer on the next start.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studio.design import Design, DesignError

log = logging.getLogger(__name__)

SESSION_SCHEMA = "semiquad.studio-session"
SESSION_VERSION = 1


def default_autosave_path() -> Path:
    """``$SEMIQUAD_STUDIO_STATE/session.json``, else ``$XDG_STATE_HOME/semiquad-studio/session.json``
    (``~/.local/state`` by default)."""
    env = os.environ.get("SEMIQUAD_STUDIO_STATE")
    if env:
        return Path(env) / "session.json"
    base = Path(os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state")
    return base / "semiquad-studio" / "session.json"


@dataclass(frozen=True)
class Session:
    """An autosaved session: the design and when it was saved (UNIX time [s])."""

    design: Design
    saved_at: float
    source: str


def write_session(path: Path, design: Design, source: str) -> None:
    """Write the session atomically (temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"schema": SESSION_SCHEMA, "schema_version": SESSION_VERSION, "saved_at": time.time(),
                       "source": source, "design": design.to_json()}, allow_nan=False)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_session(path: Path) -> Session | None:
    """The session saved at ``path``; None when there is none or it cannot be read (logged)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        log.warning("ignoring unreadable autosave %s: %s", path, e)
        return None
    if not isinstance(data, dict) or data.get("schema") != SESSION_SCHEMA or data.get("schema_version") != SESSION_VERSION:
        log.warning("ignoring autosave %s: not a studio session of version %d", path, SESSION_VERSION)
        return None
    try:
        design = Design.from_json(data.get("design"))
    except DesignError as e:
        log.warning("ignoring autosave %s: %s", path, e)
        return None
    return Session(design, float(data.get("saved_at", 0.0)), str(data.get("source", "")))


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
                 coalesce: float = 0.0, history: int = 500):
        self._lock = threading.RLock()
        self._design = design
        self._loaded = design
        self._undo: list[Design] = []
        self._redo: list[Design] = []
        self._autosave = autosave
        self._source = source
        self._coalesce = coalesce
        self._history = history
        self._last_key: str | None = None
        self._last_time = 0.0
        self.revision = 0
        self.autosave_error: str | None = None

    @property
    def design(self) -> Design:
        with self._lock:
            return self._design

    @property
    def loaded(self) -> Design:
        with self._lock:
            return self._loaded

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
                write_session(self._autosave, design, self._source)
                self.autosave_error = None
            except OSError as e:
                self.autosave_error = f"autosave to {self._autosave} failed: {e.strerror or e}"
                log.warning(self.autosave_error)
        return design, self.revision
