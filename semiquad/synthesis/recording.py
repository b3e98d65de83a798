"""Recorded motions: samples of time, q, dq, ddq of the single support phase (thesis section 3.1).

A recording is read from a CSV or NPZ file for either model:

* the pinned 5-DOF model (:class:`~semiquad.model.robot.Robot`): columns ``t, q1..q5, dq1..dq5, ddq1..ddq5``;
* the original 7-DOF model (:class:`~semiquad.model.floating.FloatingModel`): columns
  ``t, x, y, alpha, qh1..qh4, dx, dy, dalpha, dqh1..dqh4, ddx, ddy, ddalpha, ddqh1..ddqh4``,
  converted to the pinned coordinates with eq. (29): q1 = alpha + qh1 + qh2, q_{k+1} = qh_k - pi, and
  the same linear map (without the -pi) for the velocities and accelerations.

CSV: one header line naming the columns (any order; ``#`` lines are comments), then one sample per
line, comma separated. The velocity and acceleration columns may be left out together per level
(all ``dq*`` or all ``ddq*``): they are then differentiated numerically from the level below and
listed in :attr:`Recording.derived`. NPZ: arrays ``t`` (m,), and ``q``, ``dq``, ``ddq`` (m, 5) or
``X``, ``dX``, ``ddX`` (m, 7). Units: s, rad, rad/s, rad/s^2 (x, y in m).

Every problem is one :class:`RecordingError` naming the file, the line and the column at fault
("semi.csv: line 14, column 3 (q2): expected a number, found 'abc'").

Limits: a file of at most 32 MiB (:data:`MAX_RECORDING_BYTES`) and :data:`MAX_SAMPLES` samples;
values real (complex, string or boolean arrays are refused, not cast); at least 3 samples where a
level is differentiated. An NPZ is read member by member and only the members named above: each
member's shape and dtype are checked from its ``.npy`` header before its data is inflated, so a
small archive that would inflate to gigabytes is refused without allocating.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad import inputs
from semiquad.atomic_write import atomic_write
from semiquad.errors import SynthesisError

Model = Literal["pinned", "floating"]

PINNED_COLUMNS = ("t",) + tuple(f"{p}q{i}" for p in ("", "d", "dd") for i in range(1, 6))
FLOATING_COLUMNS = ("t",) + tuple(
    p + c for p in ("", "d", "dd") for c in ("x", "y", "alpha", "qh1", "qh2", "qh3", "qh4")
)


#: largest recording file read [bytes] and most samples accepted (200 s at 1 kHz)
MAX_RECORDING_BYTES = 32 * 1024 * 1024
MAX_SAMPLES = 200_000
#: longest CSV line read [characters] (a sample of 22 numbers needs well under 1 KiB)
MAX_CSV_LINE = 16 * 1024


#: A recording file is unreadable, malformed, or not a motion (names the line and column). (the
#: SynthesisError stage's class itself)
RecordingError = SynthesisError


def _frozen(a: npt.ArrayLike) -> NDArray[np.float64]:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Recording:
    """A sampled motion of the pinned n-link model (arrays read-only).

    Attributes:
        t: sample times, shape (m,) [s], strictly increasing.
        q, dq, ddq: joint angles, velocities, accelerations, shape (m, n) [rad, rad/s, rad/s^2].
        source: where it came from (file name).
        model: the model the file was written for ('floating' files were converted with eq. 29).
        derived: levels computed by numerical differentiation (``"dq"``, ``"ddq"``), if any.
    """

    t: NDArray[np.float64] = field(repr=False)
    q: NDArray[np.float64] = field(repr=False)
    dq: NDArray[np.float64] = field(repr=False)
    ddq: NDArray[np.float64] = field(repr=False)
    source: str = "<memory>"
    model: Model = "pinned"
    derived: tuple[str, ...] = ()

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.shape[0] < 2:
            raise RecordingError(f"{self.source}: t: expected shape (m >= 2,), found {t.shape}")
        m = t.shape[0]
        for name in ("q", "dq", "ddq"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[0] != m or a.shape[1] < 2:
                raise RecordingError(f"{self.source}: {name}: expected shape ({m}, n), found {a.shape}")
            _check_finite(a, name, self.source)
            object.__setattr__(self, name, _frozen(a))
        if len({getattr(self, k).shape for k in ("q", "dq", "ddq")}) != 1:
            raise RecordingError(f"{self.source}: q, dq, ddq must have the same shape")
        _check_finite(t[:, None], "t", self.source)
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise RecordingError(
                f"{self.source}: sample {k}: t expected strictly increasing, found {t[k]!r} after {t[k - 1]!r}"
            )
        object.__setattr__(self, "t", _frozen(t))

    @property
    def n(self) -> int:
        return int(self.q.shape[1])

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def slice(self, start: int, stop: int) -> Recording:
        """Samples ``start:stop`` as a new recording (times kept)."""
        s = slice(start, stop)
        return Recording(self.t[s], self.q[s], self.dq[s], self.ddq[s], f"{self.source}[{start}:{stop}]",
                         self.model, self.derived)


def _check_finite(a, name, source):
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        k, j = (int(v) for v in bad[0])
        raise RecordingError(f"{source}: {name}: expected finite values, found {a[k, j]!r} at sample {k}, column {j}")


# --- conversion, eq. (29) -------------------------------------------------------------------------


def pinned_from_floating_samples(X, dX, ddX) -> tuple[NDArray[np.float64], ...]:
    """Eq. (29) for positions, and its linear part for velocities and accelerations: shapes (m, 5)."""
    X, dX, ddX = (np.asarray(a, dtype=float) for a in (X, dX, ddX))

    def lin(V):
        out = np.empty(V.shape[:-1] + (5,))
        out[..., 0] = V[..., 2] + V[..., 3] + V[..., 4]
        out[..., 1:] = V[..., 3:]
        return out

    q = lin(X)
    q[..., 1:] -= np.pi
    return q, lin(dX), lin(ddX)


def from_arrays(t, q, dq=None, ddq=None, *, source: str = "<memory>", model: Model = "pinned") -> Recording:
    """Build a recording; a missing ``dq`` / ``ddq`` is differentiated numerically (np.gradient).

    For ``model="floating"`` the arrays are X, dX, ddX of shape (m, 7) and are converted by eq. (29).

    Raises:
        RecordingError: a non-real array (complex, strings), more than :data:`MAX_SAMPLES` samples,
            or fewer than 3 samples where a level must be differentiated.
    """
    t = _real(t, "t", source)
    q = _real(q, "q", source)
    dq = None if dq is None else _real(dq, "dq", source)
    ddq = None if ddq is None else _real(ddq, "ddq", source)
    if t.ndim >= 1 and t.shape[0] > MAX_SAMPLES:
        raise RecordingError(f"{source}: t: expected at most {MAX_SAMPLES} samples, found {t.shape[0]}")
    if (dq is None or ddq is None) and (t.ndim != 1 or t.shape[0] < 3 or q.shape[:1] != t.shape):
        missing = "dq" if dq is None else "ddq"
        raise RecordingError(f"{source}: {missing} is differentiated numerically, which needs t of shape (m >= 3,) "
                             f"and positions of m rows; found t {t.shape} and q {q.shape}")
    derived: list[str] = []
    if dq is None:
        dq = np.gradient(np.asarray(q, dtype=float), t, axis=0, edge_order=2)
        derived.append("dq")
    if ddq is None:
        ddq = np.gradient(np.asarray(dq, dtype=float), t, axis=0, edge_order=2)
        derived.append("ddq")
    if model == "floating":
        for name, a in (("X", q), ("dX", dq), ("ddX", ddq)):
            a = np.asarray(a)
            if a.ndim != 2 or a.shape[1] != 7:
                raise RecordingError(f"{source}: {name}: expected shape (m, 7), found {a.shape}")
        q, dq, ddq = pinned_from_floating_samples(q, dq, ddq)
    elif model != "pinned":
        raise RecordingError(f"model: expected 'pinned' or 'floating', found {model!r}")
    return Recording(t, q, dq, ddq, source, model, tuple(derived))


def _real(a: npt.ArrayLike, name: str, source: str) -> NDArray[np.float64]:
    """``a`` as float, refusing what a cast would corrupt (complex parts, strings, booleans)."""
    try:
        arr = np.asarray(a)
    except (TypeError, ValueError) as e:
        raise RecordingError(f"{source}: {name}: expected an array of real numbers ({e})") from None
    if arr.dtype.kind not in "iuf":
        what = {"c": "complex numbers", "U": "strings", "S": "strings", "b": "booleans", "O": "objects"}
        raise RecordingError(f"{source}: {name}: expected real numbers, found "
                             f"{what.get(arr.dtype.kind, 'dtype ' + str(arr.dtype))} (dtype {arr.dtype})")
    return arr.astype(float)


# --- reading ---------------------------------------------------------------------------------------


def load_recording(path: str | Path) -> Recording:
    """Read a ``.csv`` or ``.npz`` recording (see the module docstring for the columns and keys)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".csv", ".npz"):
        raise RecordingError(f"{p}: expected a .csv or .npz file, found suffix {p.suffix!r}")
    data = inputs.read_bytes(p, limit=MAX_RECORDING_BYTES, what="recording", error=RecordingError)
    if suffix == ".csv":
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise RecordingError(f"{p}: not UTF-8 text (byte {e.start})") from None
        return parse_csv(text, source=p.name)
    return parse_npz(data, source=p.name)


def parse_csv(text: str, *, source: str = "<csv>") -> Recording:
    """Parse CSV text (see the module docstring); errors name the line and column (1-based)."""
    header: list[str] | None = None
    header_line = 0
    rows: list[list[float]] = []
    for lineno, raw in enumerate(io.StringIO(text), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if len(line) > MAX_CSV_LINE:
            raise RecordingError(f"{source}: line {lineno}: expected at most {MAX_CSV_LINE} characters per line, "
                                 f"found {len(line)}")
        if "\r" in line or "\0" in line:
            raise RecordingError(f"{source}: line {lineno}: expected one sample per line, found a "
                                 f"{'carriage return' if chr(13) in line else 'NUL byte'} inside it")
        try:
            cells = next(csv.reader([line], strict=True))
        except csv.Error as e:
            raise RecordingError(f"{source}: line {lineno}: not valid CSV ({e})") from None
        if header is None:
            header = [c.strip() for c in cells]
            header_line = lineno
            _check_header(header, source, lineno)
            continue
        if len(cells) != len(header):
            raise RecordingError(
                f"{source}: line {lineno}: expected {len(header)} columns (as the header on line "
                f"{header_line}), found {len(cells)}"
            )
        row = []
        for j, c in enumerate(cells):
            v = inputs.parse_number(c)
            if v is None:
                shown = c.strip() if len(c) <= 40 else c.strip()[:40] + f"... ({len(c)} characters)"
                what = "a finite number" if inputs.number_like(c) else "a number"
                raise RecordingError(f"{source}: line {lineno}, column {j + 1} ({header[j]}): expected {what}, "
                                     f"found {shown!r}")
            row.append(v)
        rows.append(row)
        if len(rows) > MAX_SAMPLES:
            raise RecordingError(f"{source}: line {lineno}: expected at most {MAX_SAMPLES} samples")
        if len(rows) >= 2 and row[header.index("t")] <= rows[-2][header.index("t")]:
            j = header.index("t")
            raise RecordingError(
                f"{source}: line {lineno}, column {j + 1} (t): expected a time after {rows[-2][j]!r}, found {row[j]!r}"
            )
    if header is None:
        raise RecordingError(f"{source}: empty file: expected a header line naming the columns")
    if len(rows) < 2:
        raise RecordingError(f"{source}: expected at least 2 samples after the header, found {len(rows)}")
    A = np.array(rows)
    col = {name: A[:, j] for j, name in enumerate(header)}
    model: Model = "floating" if "alpha" in col else "pinned"
    names = ("x", "y", "alpha", "qh1", "qh2", "qh3", "qh4") if model == "floating" else tuple(f"q{i}" for i in range(1, 6))

    def level(prefix):
        if prefix + names[0] not in col:
            return None
        return np.column_stack([col[prefix + c] for c in names])

    return from_arrays(col["t"], level(""), level("d"), level("dd"), source=source, model=model)


def _check_header(header: list[str], source: str, lineno: int) -> None:
    seen: set[str] = set()
    for j, h in enumerate(header):
        if h in seen:
            raise RecordingError(f"{source}: line {lineno}, column {j + 1}: duplicate column {h!r}")
        seen.add(h)
    floating = "alpha" in seen
    allowed = FLOATING_COLUMNS if floating else PINNED_COLUMNS
    for j, h in enumerate(header):
        if h not in allowed:
            raise RecordingError(
                f"{source}: line {lineno}, column {j + 1}: unknown column {h!r}; expected the columns "
                f"{', '.join(allowed)} ({'7-DOF' if floating else '5-DOF'} model)"
            )
    base = allowed[1:8] if floating else allowed[1:6]
    width = len(base)
    for k, what in enumerate(("positions", "velocities", "accelerations")):
        group = allowed[1 + k * width : 1 + (k + 1) * width]
        present = [g for g in group if g in seen]
        if k == 0 and len(present) < width or 0 < len(present) < width:
            missing = [g for g in group if g not in seen]
            raise RecordingError(
                f"{source}: line {lineno}: missing column {missing[0]!r} of the {what}; expected all of {', '.join(group)}"
                + ("" if k == 0 else " or none (then differentiated numerically)")
            )
    if "t" not in seen:
        raise RecordingError(f"{source}: line {lineno}: missing column 't' (time [s])")


def parse_npz(data: bytes, *, source: str = "<npz>") -> Recording:
    """Parse NPZ bytes with arrays t and q, dq, ddq (5-DOF) or X, dX, ddX (7-DOF).

    Only these members are read, each refused by its header (dtype, shape, at most
    :data:`MAX_SAMPLES` rows) before its data is inflated; other members are never touched.
    """
    from semiquad.inputs import npz_member, open_npz

    zf, members = open_npz(data, source=source, error=RecordingError)
    floating = "X" in members
    keys = ("X", "dX", "ddX") if floating else ("q", "dq", "ddq")
    if "t" not in members or keys[0] not in members:
        raise RecordingError(
            f"{source}: expected arrays 't' and 'q', 'dq', 'ddq' (5-DOF) or 'X', 'dX', 'ddX' (7-DOF), "
            f"found {sorted(members)[:20]}"
        )
    width = 7 if floating else 5
    with zf:
        t = npz_member(zf, members["t"], source=source, error=RecordingError, expected=f"(m,), 2 <= m <= {MAX_SAMPLES}",
                       shape_ok=lambda sh: len(sh) == 1 and 2 <= sh[0] <= MAX_SAMPLES)
        m = t.shape[0]
        levels: list[np.ndarray | None] = []
        for k in keys:
            if k not in members:
                levels.append(None)
                continue
            a = npz_member(zf, members[k], source=source, error=RecordingError, expected=f"({m}, {width})",
                           shape_ok=lambda sh: tuple(sh) == (m, width))
            bad = np.argwhere(~np.isfinite(a))
            if bad.size:
                i, j = (int(v) for v in bad[0])
                raise RecordingError(f"{source}: array {k!r}, row {i}, column {j}: expected a finite number, found {a[i, j]!r}")
            levels.append(a)
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise RecordingError(f"{source}: array 't', row {i}: expected a finite number, found {t[i]!r}")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise RecordingError(f"{source}: array 't', row {i}: expected a time after {t[i - 1]!r}, found {t[i]!r}")
    return from_arrays(t, *levels, source=source, model="floating" if floating else "pinned")


# --- writing ---------------------------------------------------------------------------------------


def dumps_csv(t, q, dq, ddq, *, model: Model = "pinned", comment: str = "", digits: int = 10) -> str:
    """CSV text of a recording in the pinned (n = 5) or floating (X, dX, ddX) columns."""
    cols = FLOATING_COLUMNS if model == "floating" else PINNED_COLUMNS
    A = np.column_stack([np.asarray(t, dtype=float), q, dq, ddq])
    if A.shape[1] != len(cols):
        raise RecordingError(f"expected {len(cols)} columns for the {model} model, found {A.shape[1]}")
    out = io.StringIO()
    for line in comment.splitlines():
        out.write(f"# {line}\n")
    out.write(",".join(cols) + "\n")
    fmt = f"%.{digits}g"
    for row in A:
        out.write(",".join(fmt % v for v in row) + "\n")
    return out.getvalue()


def save_recording(rec: Recording, path: str | Path) -> None:
    """Write a pinned-model recording as ``.csv`` or ``.npz`` (by suffix), atomically."""
    p = Path(path)
    if p.suffix.lower() == ".npz":
        buf = io.BytesIO()
        np.savez_compressed(buf, t=rec.t, q=rec.q, dq=rec.dq, ddq=rec.ddq)
        atomic_write(p, buf.getvalue())
    elif p.suffix.lower() == ".csv":
        atomic_write(p, dumps_csv(rec.t, rec.q, rec.dq, rec.ddq))
    else:
        raise RecordingError(f"{p}: expected a .csv or .npz file, found suffix {p.suffix!r}")
