"""Values from the page are checked before viser applies them: a slider takes numbers only.

viser casts an incoming GUI value to the type of the handle's current value (``float("abc")``) in
its own message handler; a value that does not cast raises there, in viser's event loop, and the
user sees nothing. :func:`guard_gui_updates` puts a check in front of that handler: a value of the
wrong kind for its control (a string, null or a list for a slider or number, a non-finite number,
anything but a string for a dropdown, anything but true/false for a checkbox) is dropped and
reported through ``on_refused``, and the page's control is put back to its value; everything
else goes on to viser (and the studio's callbacks then
check ranges, :func:`studio.panels.slider_to_design`).

Only the value of an input control may be updated from a page (viser's own page sends nothing else;
a progress bar is not an input): an
update of any other property (``update_cb``, ``removed``, ``props``...) would otherwise be set on
the handle unchecked and silently stop the control from editing. A number must also lie within
its control's ``min``/``max`` and, for an integer control (the Optimise seed), within +-2^53: viser
casts it to ``int`` and every later broadcast of a huge integer would fail for every page.

:func:`guard_frames` replaces viser's per-connection message loop by one that drops, with one log
line and no traceback, a frame that is not a well-formed message of a known type with fields of
their declared types (bad msgpack, a text frame, an unknown type, a list where a string belongs).

This reaches into viser 1.1's GUI API (``_websock_interface``, ``_gui_input_handle_from_uuid``,
``_handle_gui_updates``, a handle's ``_impl.props``, ``infra._infra._message_consumer``);
``tests/test_studio_guards.py`` fails if those change.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import types
import typing
from collections.abc import Callable
from typing import Any, Literal, Union

import viser
from viser import _messages

from semiquad import inputs

log = logging.getLogger(__name__)


#: the largest integer a control takes (every integer up to it is exact as a float, as on the page)
MAX_INT = 2**53


def refusal(current: Any, new: Any, options: tuple[str, ...] | None = None,
            bounds: tuple[float | None, float | None] = (None, None)) -> str | None:
    """Why ``new`` cannot replace a control value like ``current``, or None; ``bounds``: the
    control's (min, max), None for no bound."""
    if isinstance(current, bool):
        return None if isinstance(new, bool) else f"expected true or false, found {new!r}"
    if isinstance(current, (int, float)):
        if isinstance(new, bool) or not isinstance(new, (int, float)):
            return f"expected a number, found {new!r}"
        if not math.isfinite(float(new)):
            return f"expected a finite number, found {new!r}"
        if isinstance(current, int) and abs(new) > MAX_INT:
            return f"expected a whole number within +-2^53, found {new!r}"
        lo, hi = bounds
        if (lo is not None and new < lo) or (hi is not None and new > hi):
            return f"expected a number in [{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}], " \
                   f"found {new!r}"
        return None
    if isinstance(current, tuple):
        if not isinstance(new, (list, tuple)) or len(new) != len(current):
            return f"expected {len(current)} values, found {new!r}"
        for c, x in zip(current, new):
            why = refusal(c, x, None, bounds)
            if why is not None:
                return why
        return None
    if isinstance(current, str):
        if not isinstance(new, str):
            return f"expected a text value, found {new!r}"
        if options is not None and new not in options:
            return f"expected one of {list(options)}, found {new!r}"
        return inputs.text_refusal(new)
    return None


def guard_gui_updates(server: viser.ViserServer, on_refused: Callable[[str, Any], None]) -> None:
    """Check every GUI value a page sends before viser applies it (module docstring); a refusal is
    ``on_refused(message, handle)``, so that the message goes where the control is."""
    gui = server.gui
    iface = gui._websock_interface
    original = gui._handle_gui_updates

    async def checked(client_id: Any, message: _messages.GuiUpdateMessage) -> None:
        if not isinstance(message.uuid, str) or not isinstance(message.updates, dict):
            return  # guard_frames drops these first; never a handle
        handle = gui._gui_input_handle_from_uuid.get(message.uuid)
        if handle is not None:
            state = handle._impl
            props = state.props
            if isinstance(props, _messages.GuiProgressBarProps):  # shown, never edited, by the page
                why = "expected no update of a progress bar from the page, found one"
            elif set(message.updates) != {"value"}:
                why = f"expected an update of the value only, found {sorted(map(str, message.updates))}"
            else:
                options = getattr(props, "options", None)
                bounds = (getattr(props, "min", None), getattr(props, "max", None))
                why = refusal(state.value, message.updates["value"], tuple(options) if options else None, bounds)
            if why is not None:
                label = getattr(props, "hint", None) or getattr(props, "label", None) or "a control"
                on_refused(f"edit refused: {label}: {why}", handle)
                # the page shows what it sent: put the control back to the value it still has
                iface.queue_message(_messages.GuiUpdateMessage(message.uuid, {"value": state.value}))
                return
        await original(client_id, message)

    iface.unregister_handler(_messages.GuiUpdateMessage, original)
    iface.register_handler(_messages.GuiUpdateMessage, checked)


# --- frames: only well-formed messages of known types reach viser's handlers ------------------------


def _fits(value: Any, hint: Any) -> bool:
    """Whether a decoded field value has its declared type (unknown kinds of hint pass)."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is Any or hint is object:
        return True
    if origin is Union or origin is types.UnionType:
        return any(_fits(value, a) for a in args)
    if origin is Literal:
        return value in args
    if origin is typing.Annotated:
        return _fits(value, args[0])
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if hint is int:
        return not isinstance(value, bool) and isinstance(value, int) and abs(value) <= MAX_INT
    if hint is float:
        return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    if hint is bytes:
        return isinstance(value, (bytes, bytearray, memoryview))
    if origin is tuple:
        if not isinstance(value, (tuple, list)):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_fits(v, args[0]) for v in value)
        return len(args) == len(value) and all(_fits(v, a) for v, a in zip(value, args))
    if origin is dict or hint is dict:
        return isinstance(value, dict)
    if origin is list:
        return isinstance(value, (list, tuple))
    return True


def decode_frame(raw: Any, message_class: Any) -> tuple[Any, str | None]:
    """(message, None) for a well-formed frame from a page, else (None, why)."""
    import msgspec
    from viser.infra._messages import get_type_hints_cached

    if not isinstance(raw, (bytes, bytearray)):
        return None, f"expected a binary frame, found {type(raw).__name__}"
    try:
        mapping = msgspec.msgpack.decode(raw)
    except Exception as e:  # noqa: BLE001 - msgspec raises several types for corrupt data
        return None, f"expected a msgpack message, found undecodable bytes ({type(e).__name__})"
    if not isinstance(mapping, dict) or not isinstance(mapping.get("type"), str):
        return None, "expected a message with a type, found none"
    cls = message_class._subclass_from_type_string().get(mapping["type"])
    if cls is None:
        return None, f"expected a known message type, found {mapping['type'][:60]!r}"
    try:
        hints = get_type_hints_cached(cls)
    except Exception:  # noqa: BLE001 - an annotation that does not resolve: checked by construction only
        hints = {}
    names = {f.name for f in dataclasses.fields(cls)}
    for k, v in mapping.items():
        if k == "type":
            continue
        if k not in names:
            return None, f"{cls.__name__}: unknown field {str(k)[:40]!r}"
        if k in hints and not _fits(v, hints[k]):
            return None, f"{cls.__name__}.{k}: expected {hints[k]}, found {type(v).__name__}"
    try:
        return message_class.deserialize(bytes(raw)), None
    except Exception as e:  # noqa: BLE001 - a field missing or refused by the message's constructor
        return None, f"{cls.__name__}: not a valid message ({type(e).__name__}: {str(e)[:80]})"


#: malformed frames logged per connection (then silently dropped)
MAX_LOGGED_FRAMES = 5


def guard_frames() -> None:
    """Install :func:`decode_frame` in front of every connection's message loop (idempotent)."""
    from viser.infra import _infra

    if getattr(_infra._message_consumer, "_semiquad_guarded", False):
        return

    async def consumer(websocket: Any, handle_message: Callable[[Any], None], message_class: Any) -> None:
        logged = 0
        while True:
            raw = await websocket.recv()
            message, why = decode_frame(raw, message_class)
            if message is None:
                if logged < MAX_LOGGED_FRAMES:
                    logged += 1
                    log.warning("dropped a malformed message from a page: %s%s", why,
                                " (further ones from this page are dropped silently)"
                                if logged == MAX_LOGGED_FRAMES else "")
                continue
            handle_message(message)

    consumer._semiquad_guarded = True  # type: ignore[attr-defined]
    _infra._message_consumer = consumer
