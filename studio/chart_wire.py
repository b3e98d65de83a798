"""A chart's new data and scales to the page without viser's per-array type cast.

viser 1.1's assignment ``handle.data = arrays`` casts every array against the property's type hint
and builds the hint's typing aliases (``npt.NDArray[np.float16]``, ...) anew for each array: about
30 us per column, 2 ms per edit for the studio's charts (the phase portrait alone has 53 columns).
:func:`set_data` does what that assignment does for a tuple of arrays: private float64 copies (the
caller's arrays are never aliased) stored in the handle's props and queued as one update message.
:func:`set_plain` does the same for a field the cast returns as it is (a chart's scales, an HTML's
content) after building four of those aliases: ~25 us an assignment.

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


def set_plain(handle: Any, name: str, value: Any) -> None:
    """``setattr(handle, name, value)`` for a props field that viser's cast returns as it is (a str,
    number, bool, None or a dict of them: an HTML's content, a chart's scales), without the cast
    (module docstring). An equal hashable value sends nothing, as in the public path; anything else
    (an array, a tuple, a property with a setter such as an input's value) takes the public path."""
    impl = getattr(handle, "_impl", None)
    props = getattr(impl, "props", None)
    queue = getattr(handle, "_queue_update", None)
    if (props is None or queue is None or not hasattr(props, name) or getattr(impl, "removed", True)
            or isinstance(getattr(type(handle), name, None), property)
            or not isinstance(value, (str, int, float, dict, type(None)))):
        setattr(handle, name, value)  # the public path (it raises for a removed handle)
        return
    current = getattr(props, name)
    if not isinstance(value, dict) and type(current) is type(value) and current == value:
        return
    setattr(props, name, value)
    queue(name, value)
    hook = getattr(handle, "_on_prop_assigned", None)
    if hook is not None:
        hook(name)


def set_scales(handle: Any, scales: dict[str, Any]) -> None:
    """``handle.scales = scales`` for a uPlot handle (:func:`set_plain`)."""
    set_plain(handle, "scales", scales)
