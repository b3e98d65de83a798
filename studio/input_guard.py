"""Values from the page are checked before viser applies them: a slider takes numbers only.

viser casts an incoming GUI value to the type of the handle's current value (``float("abc")``) in
its own message handler; a value that does not cast raises there, in viser's event loop, and the
user sees nothing. :func:`guard_gui_updates` puts a check in front of that handler: a value of the
wrong kind for its control (a string, null or a list for a slider or number, a non-finite number,
anything but a string for a dropdown, anything but true/false for a checkbox) is dropped and
reported through ``on_refused``; everything else goes on to viser (and the studio's callbacks then
check ranges, :func:`studio.panels.slider_to_design`).

This reaches into viser 1.1's GUI API (``_websock_interface``, ``_gui_input_handle_from_uuid``,
``_handle_gui_updates``, a handle's ``_impl.props``); ``tests/test_studio_guards.py`` fails if those change.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import viser
from viser import _messages

from semiquad import inputs


def refusal(current: Any, new: Any, options: tuple[str, ...] | None = None) -> str | None:
    """Why ``new`` cannot replace a control value like ``current``, or None."""
    if isinstance(current, bool):
        return None if isinstance(new, bool) else f"expected true or false, found {new!r}"
    if isinstance(current, (int, float)):
        if isinstance(new, bool) or not isinstance(new, (int, float)):
            return f"expected a number, found {new!r}"
        if not math.isfinite(float(new)):
            return f"expected a finite number, found {new!r}"
        return None
    if isinstance(current, str):
        if not isinstance(new, str):
            return f"expected a text value, found {new!r}"
        if options is not None and new not in options:
            return f"expected one of {list(options)}, found {new!r}"
        return inputs.text_refusal(new)
    return None


def guard_gui_updates(server: viser.ViserServer, on_refused: Callable[[str], None]) -> None:
    """Check every GUI value a page sends before viser applies it (module docstring)."""
    gui = server.gui
    iface = gui._websock_interface
    original = gui._handle_gui_updates

    async def checked(client_id: Any, message: _messages.GuiUpdateMessage) -> None:
        handle = gui._gui_input_handle_from_uuid.get(message.uuid)
        if handle is not None and "value" in message.updates:
            state = handle._impl
            props = state.props
            options = getattr(props, "options", None)
            why = refusal(state.value, message.updates["value"], tuple(options) if options else None)
            if why is not None:
                label = getattr(props, "hint", None) or getattr(props, "label", None) or "a control"
                on_refused(f"edit refused: {label}: {why}")
                return
        await original(client_id, message)

    iface.unregister_handler(_messages.GuiUpdateMessage, original)
    iface.register_handler(_messages.GuiUpdateMessage, checked)
