"""Writing a file in one step: a reader sees the old file or the whole new one, never a part.

Used for everything the library and the studio write (generated code, gait files, robot files,
recordings, reports, the studio's autosave). Only a regular file is ever replaced: a path that
exists and is a device, FIFO, socket or directory is refused (:class:`OutputError`) before
anything is written, and missing parent folders are created only when the caller asks.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from semiquad.errors import InputError
from semiquad.inputs import file_kind

#: An output path that must not be written (not a regular file, no such folder). (the InputError
#: stage's class itself: the path is the user's input)
OutputError = InputError


def check_output(path: str | Path, *, make_parents: bool = False) -> Path:
    """``path`` as a Path if a regular file may be written there: it does not exist or is a regular
    file (a symlink to one counts as one), and its folder exists (or ``make_parents``)."""
    p = Path(path)
    if "\0" in str(p):
        raise OutputError(f"{str(p)!r}: expected an output file name, found a NUL byte in it")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise OutputError(f"{p}: cannot write here ({e.strerror or e})") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{p}: expected a regular file to write (or a new name), found {file_kind(st.st_mode)}")
    if not make_parents and not p.parent.is_dir():
        raise OutputError(f"{p}: expected an existing folder {p.parent}, found none (create it first)")
    return p


def atomic_write(path: str | Path, data: bytes | str, *, make_parents: bool = False) -> None:
    """Write ``data`` (bytes, or text as UTF-8) to ``path``: a temporary file in the same folder,
    then one rename. No temporary file is left behind on any failure (the error propagates).

    Raises:
        OutputError: ``path`` exists and is not a regular file, or its folder does not exist and
            ``make_parents`` is false.
    """
    p = check_output(path, make_parents=make_parents)
    if make_parents:
        p.parent.mkdir(parents=True, exist_ok=True)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
        check_output(p)  # swapped for a device while the data was written: leave it alone
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def save_figure(fig, path: str | Path, **savefig_kwargs) -> Path:
    """A matplotlib figure written with :func:`atomic_write` (format from the suffix)."""
    import io

    p = check_output(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=p.suffix.lstrip(".").lower() or "png", **savefig_kwargs)
    atomic_write(p, buf.getvalue())
    return p
