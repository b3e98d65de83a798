"""The input boundary: every file the library reads passes here before anything is built.

Reading a robot (TOML), a gait (JSON), an identification target file (TOML), a studio session
(JSON) or a recording (CSV, NPZ) checks, in this order and before parsing:

* the file size (:data:`MAX_ROBOT_BYTES`, :data:`MAX_GAIT_BYTES`, ...), from ``stat`` before reading;
* UTF-8 text;
* the nesting depth of arrays and tables/objects (:data:`MAX_DEPTH`), by a scan of the text that
  skips strings and comments (a parser's recursion is never what stops a deep document);

and after parsing, iteratively over the whole document:

* every number finite (TOML ``nan``/``inf``, JSON ``1e400``, integers beyond the float range);
* every string and key text: no lone surrogates, NUL or other control characters (tab and newline
  are text), so a name is printed, plotted and written back as it was read;
* JSON objects without duplicate keys (readers disagree on which value wins, so none is chosen).

Every refusal is raised as the caller's :class:`~semiquad.errors.SemiQuadError` subclass with a
message naming the file and what was expected and found. :func:`check_keys` refuses unknown
sections and keys and names the nearest valid one (``difflib``).
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import stat
import sys
import zipfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from semiquad.errors import SemiQuadError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

KIB = 1024
MIB = 1024 * KIB

#: deepest nesting of arrays / tables / objects accepted in any TOML or JSON input
MAX_DEPTH = 32
#: file size limits [bytes]
MAX_ROBOT_BYTES = 1 * MIB
MAX_GAIT_BYTES = 2 * MIB
MAX_TARGETS_BYTES = 1 * MIB
MAX_SESSION_BYTES = 4 * MIB
MAX_RECORDING_BYTES = 64 * MIB

ErrorType = Callable[[str], SemiQuadError]


def _size(n: int) -> str:
    return f"{n / MIB:.3g} MiB" if n >= MIB else f"{n / KIB:.3g} KiB" if n >= KIB else f"{n} bytes"


def file_kind(mode: int) -> str:
    """What a non-regular file is ("a FIFO (named pipe)", "a directory", ...), from its st_mode."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "a special file"


def check_path(path: str | Path, *, what: str, error: ErrorType) -> Path:
    """``path`` as a Path, refusing one no file system can hold (an embedded NUL byte)."""
    text = os.fspath(path)
    if "\0" in (text if isinstance(text, str) else text.decode("utf-8", "replace")):
        shown = str(text).replace("\0", "\\0")
        raise error(f"{shown}: {what}: expected a file name, found a NUL byte in it")
    return Path(path)


def read_bytes(path: str | Path, *, limit: int, what: str, error: ErrorType) -> bytes:
    """The bytes of the regular file ``path``, refusing files over ``limit`` bytes before reading them.

    Only a regular file is opened: a FIFO, device, socket or directory is refused from ``stat``
    before ``open`` (a FIFO would block ``open`` until a writer comes, ``/dev/zero`` never ends), and
    the open itself is non-blocking and checked again with ``fstat`` (the path may have been swapped
    for a FIFO between the two).
    """
    p = check_path(path, what=what, error=error)

    def regular(st: os.stat_result) -> None:
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{p}: {what}: expected a regular file, found {file_kind(st.st_mode)}")
        if st.st_size > limit:
            raise error(f"{p}: {what} of {_size(st.st_size)}: expected at most {_size(limit)}")

    try:
        regular(os.stat(p))
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb") as f:
            st = os.fstat(f.fileno())
            regular(st)
            size = st.st_size
            data = f.read(size + 1)  # one byte more: the file may have grown since stat
    except OSError as e:
        raise error(f"{p}: cannot read {what} ({e.strerror or e})") from None
    if len(data) > size:
        raise error(f"{p}: {what} changed while being read (expected {size} bytes, found more)")
    return data


def check_size(data: str | bytes, *, limit: int, what: str, source: str, error: ErrorType) -> None:
    """Refuse in-memory text or bytes (an upload) over ``limit`` bytes."""
    n = len(data.encode("utf-8")) if isinstance(data, str) and len(data) * 4 > limit else len(data)
    if n > limit:
        raise error(f"{source}: {what} of {_size(n)}: expected at most {_size(limit)}")


def decode_text(data: str | bytes, *, source: str, error: ErrorType, what: str = "text") -> str:
    """UTF-8 text (an optional BOM removed); the message names the first bad byte's line."""
    if isinstance(data, str):
        return data.removeprefix("\ufeff")
    try:
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise error(f"{source}: not valid {what}: line {line}, byte {e.start}: expected UTF-8 text, found "
                    f"byte 0x{data[e.start]:02x}") from None


_JSON_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"?', re.S)
_TOML_SKIP = re.compile(
    r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"?|\'[^\'\n]*\'?|#[^\n]*'
)
_BRACKETS = re.compile(r"[\[\]{}]")


def nesting_depth(text: str, *, toml: bool = False) -> int:
    """Deepest bracket nesting of a JSON (or TOML) text, strings and comments skipped.

    A TOML table header ``[a]`` counts 1 and ``[[a]]`` 2; dotted keys are counted after parsing
    (:func:`walk`).
    """
    stripped = (_TOML_SKIP if toml else _JSON_STRINGS).sub("", text)
    br = "".join(_BRACKETS.findall(stripped))
    if not br:
        return 0
    a = np.frombuffer(br.encode("ascii"), dtype=np.uint8)
    step = np.where((a == ord("[")) | (a == ord("{")), 1, -1)
    return int(np.cumsum(step).max())


def integer_digits(v: int) -> str:
    """How many decimal digits ``v`` has, without converting it to text (Python refuses to convert
    integers beyond ``sys.get_int_max_str_digits()`` digits): exact up to about 900 digits, else
    "about N"."""
    bits = abs(v).bit_length()
    if bits <= 3000:
        return str(len(str(abs(v))))
    return f"about {round(bits * math.log10(2))}"


_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: longest number accepted as text [characters] (a double has 17 significant digits)
MAX_NUMBER_CHARS = 64


def parse_number(text: str) -> float | None:
    """A finite decimal number written as text (``-1.5``, ``2e-3``, ``.5``), or None: no ``nan``,
    ``inf``, hex, underscores or complex, at most :data:`MAX_NUMBER_CHARS` characters, and an exponent
    the float range holds. Surrounding whitespace is ignored."""
    t = text.strip()
    if len(t) > MAX_NUMBER_CHARS or not _NUMBER.fullmatch(t):
        return None
    v = float(t)
    return v if math.isfinite(v) else None


def number_like(text: str) -> bool:
    """Whether ``text`` is written as a number although :func:`parse_number` refuses it (``nan``,
    ``inf``, an exponent beyond the float range): "expected a finite number" rather than "a number"."""
    t = text.strip().lower().lstrip("+-")
    return t in ("nan", "inf", "infinity") or bool(_NUMBER.fullmatch(text.strip()))


_BAD_TEXT = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\ud800-\udfff]")


def text_refusal(text: str) -> str | None:
    """Why ``text`` cannot be a name, path or note, or None: a lone surrogate (no UTF-8 encodes it, so
    writing or printing it fails later), a NUL (no path holds it) or another control character
    (an ANSI escape rewrites the terminal it is printed on). Tabs and newlines are text."""
    m = _BAD_TEXT.search(text)
    if m is None:
        return None
    shown = repr(text) if len(text) <= 80 else repr(text[:80]) + f"... ({len(text)} characters)"
    if "\ud800" <= m.group() <= "\udfff":
        return f"expected UTF-8 text, found a lone surrogate U+{ord(m.group()):04X} in {shown}"
    return f"expected text without control characters, found {shown}"


def _where(path: tuple[Any, ...]) -> str:
    out = ""
    for k in path:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out or "<document>"


def walk(obj: Any, *, source: str, error: ErrorType, max_depth: int = MAX_DEPTH, nonfinite: bool = False) -> None:
    """Check a parsed document iteratively: depth <= ``max_depth``, every number finite (unless
    ``nonfinite``: a report that may hold NaN), every string and key text (:func:`text_refusal`)."""
    stack: list[tuple[tuple[Any, ...], Any]] = [((), obj)]
    while stack:
        path, v = stack.pop()
        if isinstance(v, Mapping):
            if len(path) >= max_depth:
                raise error(f"{source}: field '{_where(path)}': nested deeper than {max_depth} levels "
                            f"(expected at most {max_depth})")
            for k in v:
                why = text_refusal(k) if isinstance(k, str) else None
                if why is not None:
                    raise error(f"{source}: a key of '{_where(path)}': {why}")
            stack.extend((path + (k,), x) for k, x in v.items())
        elif isinstance(v, list):
            if len(path) >= max_depth:
                raise error(f"{source}: field '{_where(path)}': nested deeper than {max_depth} levels "
                            f"(expected at most {max_depth})")
            stack.extend((path + (i,), x) for i, x in enumerate(v))
        elif isinstance(v, str):
            why = text_refusal(v)
            if why is not None:
                raise error(f"{source}: field '{_where(path)}': {why}")
        elif isinstance(v, bool):
            continue
        elif isinstance(v, int):
            if abs(v) > sys.float_info.max:
                raise error(f"{source}: field '{_where(path)}': expected a finite number, found an integer "
                            f"of {integer_digits(v)} digits")
        elif isinstance(v, float) and not nonfinite and not np.isfinite(v):
            raise error(f"{source}: field '{_where(path)}': expected a finite number, found {v!r}")


def _depth_guard(text: str, *, toml: bool, source: str, error: ErrorType, max_depth: int) -> None:
    d = nesting_depth(text, toml=toml)
    if d > max_depth:
        raise error(f"{source}: arrays/tables nested {d} levels deep: expected at most {max_depth}")


def _number_refusal(e: ValueError) -> str:
    m = re.search(r"value has (\d+) digits", str(e))
    if m or "integer string conversion" in str(e):
        found = f"{m.group(1)} digits" if m else "more digits"
        return (f"expected numbers within the float range (at most {sys.get_int_max_str_digits()} digits), "
                f"found an integer of {found}")
    return f"not a valid document ({e})"


def loads_json(data: str | bytes, *, source: str, error: ErrorType, max_depth: int = MAX_DEPTH,
               nonfinite: bool = False) -> Any:
    """Parse JSON strictly: UTF-8, depth, no NaN/Infinity, no duplicate keys, finite numbers
    (``nonfinite``: NaN and Infinity accepted, for reports the library writes with them)."""
    text = decode_text(data, source=source, error=error, what="JSON")
    _depth_guard(text, toml=False, source=source, error=error, max_depth=max_depth)

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in items:
            if k in out:
                raise error(f"{source}: duplicate key {k!r} in one object (expected each key once; "
                            f"found values {out[k]!r} and {v!r})")
            out[k] = v
        return out

    def constant(name: str) -> Any:
        raise error(f"{source}: expected finite numbers, found the literal {name}")

    try:
        doc = json.loads(text, object_pairs_hook=pairs, parse_constant=float if nonfinite else constant)
    except json.JSONDecodeError as e:
        raise error(f"{source}: not valid JSON ({e})") from None
    except RecursionError:
        raise error(f"{source}: nested too deeply (expected at most {max_depth} levels)") from None
    except ValueError as e:  # e.g. an integer beyond Python's digit limit
        if isinstance(e, SemiQuadError):
            raise
        raise error(f"{source}: {_number_refusal(e)}") from None
    walk(doc, source=source, error=error, max_depth=max_depth, nonfinite=nonfinite)
    return doc


def loads_toml(data: str | bytes, *, source: str, error: ErrorType, max_depth: int = MAX_DEPTH) -> dict[str, Any]:
    """Parse TOML strictly: UTF-8, depth, finite numbers (TOML itself refuses duplicate keys)."""
    text = decode_text(data, source=source, error=error, what="TOML")
    _depth_guard(text, toml=True, source=source, error=error, max_depth=max_depth)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{source}: not valid TOML ({e})") from None
    except ValueError as e:  # an integer beyond Python's digit limit for text conversion
        raise error(f"{source}: {_number_refusal(e)}") from None
    except RecursionError:
        raise error(f"{source}: nested too deeply (expected at most {max_depth} levels)") from None
    walk(doc, source=source, error=error, max_depth=max_depth)
    return doc


def nearest(name: str, options: Iterable[str]) -> str | None:
    """The valid name closest to a misspelt one (difflib ratio >= 0.6), or None."""
    import difflib

    found = difflib.get_close_matches(str(name), list(options), n=1, cutoff=0.6)
    return found[0] if found else None


def unknown_key_message(key: str, allowed: Iterable[str], what: str = "field") -> str:
    """``unknown field 'limit'; did you mean 'limits'? (expected one of [...])``."""
    allowed = sorted(allowed)
    near = nearest(key, allowed)
    hint = f"; did you mean {near!r}?" if near else ""
    return f"unknown {what} {key!r}{hint} (expected one of {allowed})"


def check_keys(mapping: Mapping[str, Any], allowed: Iterable[str], *, where: str, error: ErrorType,
               what: str = "field") -> None:
    """Refuse the first key of ``mapping`` not in ``allowed``, suggesting the nearest valid one."""
    allowed = set(allowed)
    extra = sorted(set(mapping) - allowed)
    if extra:
        raise error(f"{where}: {unknown_key_message(extra[0], allowed, what)}")


# --- NPZ archives: members read lazily, refused by their header ------------------------------------


def open_npz(data: bytes, *, source: str, error: ErrorType) -> tuple[zipfile.ZipFile, dict[str, str]]:
    """The archive and its ``.npy`` members by array name; no member is inflated yet."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        return zf, {n[:-4]: n for n in zf.namelist() if n.endswith(".npy")}
    except Exception as e:  # noqa: BLE001 - zipfile raises several types for a corrupt archive
        raise error(f"{source}: not a readable .npz archive ({e})") from None


def npz_member(zf: zipfile.ZipFile, member: str, *, source: str, error: ErrorType,
               shape_ok: Callable[[tuple[int, ...]], bool], expected: str) -> np.ndarray:
    """One real array of an archive as float64; its ``.npy`` header (dtype, ``shape_ok(shape)``) is
    checked before any of its data is inflated, and exactly shape x itemsize bytes are then read."""
    key = member[:-4]
    try:
        with zf.open(member) as f:
            version = np.lib.format.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
            else:
                raise error(f"{source}: array {key!r}: expected .npy format 1.0 or 2.0, found {version}")
            if dtype.hasobject or dtype.kind not in "iuf":
                raise error(f"{source}: array {key!r}: expected real numbers, found dtype {dtype}")
            if not shape_ok(tuple(shape)):
                raise error(f"{source}: array {key!r}: expected shape {expected}, found {tuple(shape)}")
            nbytes = math.prod(shape) * dtype.itemsize
            buf = f.read(nbytes)
    except SemiQuadError:
        raise
    except Exception as e:  # noqa: BLE001 - zipfile/zlib/numpy raise several types for a corrupt member
        raise error(f"{source}: array {key!r}: not a readable .npy member ({e})") from None
    if len(buf) != nbytes:
        raise error(f"{source}: array {key!r}: truncated (expected {nbytes} bytes, found {len(buf)})")
    return np.frombuffer(buf, dtype=dtype).reshape(shape, order="F" if fortran else "C").astype(float)
