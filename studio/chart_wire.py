"""A chart's new data and scales to the page without viser's per-array type cast.

viser 1.1's assignment ``handle.data = arrays`` casts every array against the property's type hint
and builds the hint's typing aliases (``npt.NDArray[np.float16]``, ...) anew for each array: about
30 us per column, 2 ms per edit for the studio's charts (the phase portrait alone has 53 columns).
:func:`set_data` does what that assignment does for a tuple of arrays: private float64 copies (the
caller's arrays are never aliased) stored in the handle's props and queued as one update message.
:func:`set_scales` does the same for the scales (a plain dict, which the cast returns as it is after
building four of those aliases: ~25 us per chart whose range moves).

This reaches into viser 1.1's GUI handles (``_impl.props``, ``_impl.removed``, ``_queue_update``);
where they are missing it falls back to the public assignment, and
``tests/test_studio_publish.py`` fails if the two ever send different messages.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt


def set_data(handle: Any, data: Sequence[npt.ArrayLike]) -> None:
    """``handle.data = data`` for a uPlot handle, with one cast per array (module docstring)."""
    impl = getattr(handle, "_impl", None)
    props = getattr(impl, "props", None)
    queue = getattr(handle, "_queue_update", None)
    if props is None or queue is None or not hasattr(props, "data") or getattr(impl, "removed", True):
        handle.data = tuple(data)  # the public path (it raises for a removed handle)
        return
    arrays = tuple(np.array(a, dtype=np.float64) for a in data)
    props.data = arrays
    queue("data", arrays)


def set_scales(handle: Any, scales: dict[str, Any]) -> None:
    """``handle.scales = scales`` for a uPlot handle, without the cast (module docstring); the dict is
    stored and sent as given, as the public assignment does."""
    impl = getattr(handle, "_impl", None)
    props = getattr(impl, "props", None)
    queue = getattr(handle, "_queue_update", None)
    if props is None or queue is None or not hasattr(props, "scales") or getattr(impl, "removed", True):
        handle.scales = scales  # the public path (it raises for a removed handle)
        return
    props.scales = scales
    queue("scales", scales)
