"""The studio refuses what its own page would never send: other origins, bad slider values, early edits."""

from __future__ import annotations

import asyncio
import http.client
import socket
import threading

import pytest
import websockets.sync.client as wsc
from viser import _messages
from viser.infra import ClientId
from websockets.exceptions import InvalidStatus

import semiquad as sq
from semiquad.vhc.gaitfile import load_gait
from studio.app import Studio
from studio.origin import OriginPolicy

TIMEOUT = 120.0


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=tmp_path_factory.mktemp("s") / "session.json",
               coalesce=0.0, with_controller=False, allowed_origins=("https://proxy.example.org",))
    assert s.wait_idle(TIMEOUT)
    yield s
    s.close()


def _handshake(port: int, origin: str | None, host: str = "127.0.0.1") -> str:
    """The handshake's outcome for a page at ``origin`` that reached the studio under the name
    ``host`` (the socket always goes to 127.0.0.1, as after a DNS rebinding)."""
    kw = {"origin": origin} if origin else {}
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    try:
        with wsc.connect(f"ws://{host}:{port}", sock=sock, subprotocols=["viser-v0"], open_timeout=10, **kw):
            return "open"
    except InvalidStatus as e:
        return str(e.response.status_code)


def test_websocket_from_another_origin_is_refused(studio):
    port = studio.port
    assert _handshake(port, "http://evil.example") == "403"
    assert _handshake(port, f"http://localhost:{port + 1}") == "403"  # another port is another origin
    assert _handshake(port, f"http://127.0.0.1:{port}") == "open"
    assert _handshake(port, None) == "open"  # no browser, no ambient authority to abuse
    assert _handshake(port, "https://proxy.example.org") == "open"  # --allow-origin
    # DNS rebinding: a hostile name resolving to 127.0.0.1, with a matching Origin
    assert _handshake(port, f"http://evil.example:{port}", host="evil.example") == "403"


def test_http_with_a_rebound_host_is_refused(studio):
    def get(host: str) -> int:
        c = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=10)
        c.request("GET", "/", headers={"Host": host})
        return c.getresponse().status

    assert get(f"127.0.0.1:{studio.port}") == 200
    assert get(f"localhost:{studio.port}") == 200
    assert get(f"attacker.example:{studio.port}") == 403


@pytest.mark.parametrize("headers, refused", [
    ({"Host": "[::1]:8080", "Origin": "http://[::1]:8080"}, False),
    ({"Host": "192.168.1.7:8080", "Origin": "http://192.168.1.7:8080"}, False),
    ({"Host": "192.168.1.7:8080", "Origin": "http://192.168.1.7:9090"}, True),
    ({"Host": "studio-host:8080"}, True),
    ({"Origin": "http://127.0.0.1:8080"}, True),  # no Host header at all
])
def test_origin_policy(headers, refused):
    assert (OriginPolicy("127.0.0.1").refusal(headers) is not None) == refused
    assert OriginPolicy("studio-host").refusal({"Host": "studio-host:8080"}) is None  # the name it was started with


def _send(studio: Studio, handle, value) -> None:
    """What viser does with a GuiUpdateMessage from a page: through the handlers it registered."""
    msg = _messages.GuiUpdateMessage(handle._impl.uuid, {"value": value})
    for cb in studio.server.gui._websock_interface._incoming_handlers[_messages.GuiUpdateMessage]:
        out = cb(ClientId(0), msg)
        if asyncio.iscoroutine(out):  # on a thread of its own: the browser tests' loop may be running here
            runner = threading.Thread(target=asyncio.run, args=(out,))
            runner.start()
            runner.join(30)


def _refusal(studio) -> str:
    """The refusal a person sees: the Tune tab's red message line for a design input (the status line
    keeps the design's state), the status line for any other control."""
    said = studio.tune_message
    return said.content if said.kind == "error" else (studio.status[0] if studio.status[1] == "error" else "")


@pytest.mark.parametrize("raw", ["abc", None, [1, 2], True, float("nan"), float("inf")])
def test_values_of_the_wrong_kind_are_refused_before_viser_casts_them(studio, raw):
    key = "C1.theta0"
    h = studio.all_inputs()[key]
    before, rev = studio.state.design, studio.state.revision
    _send(studio, h, raw)  # no exception escapes viser's handler
    assert studio.state.design == before and studio.state.revision == rev
    assert "edit refused" in _refusal(studio) and key in _refusal(studio)
    assert not studio.status[0].startswith("edit refused")  # the status line keeps the design's state
    assert h.value == pytest.approx(before.value(key))


@pytest.mark.parametrize("raw", [1e300, 99.0, -5.0])
def test_numbers_outside_the_slider_are_refused(studio, raw):
    key = "C1.theta0"
    h = studio.all_inputs()[key]
    before, rev = studio.state.design, studio.state.revision
    h.value = raw  # a number box typed past the slider's range
    assert studio.state.design == before and studio.state.revision == rev
    said = studio.tune_message  # the Tune tab's message; the status line keeps the design's state
    assert said.kind == "error" and key in said.content, said.content
    assert "expected a value in" in said.content or "expected a finite number" in said.content, said.content
    assert h.value == pytest.approx(before.value(key))  # the control shows the design again


def test_dropdown_takes_only_its_options(studio):
    d = studio.all_inputs()["seg0.until"]
    before = studio.state.design
    _send(studio, d, "sideways")
    assert studio.state.design == before and "expected one of" in _refusal(studio)


def test_a_good_slider_value_still_edits(studio):
    h = studio.all_inputs()["C1.theta0"]
    old = studio.state.design.value("C1.theta0")
    h.value = old + 0.001
    assert studio.state.design.value("C1.theta0") == pytest.approx(old + 0.001)
    assert studio.wait_idle(TIMEOUT)


def test_no_edit_before_the_studio_is_ready(studio):
    """The start-up window: an edit that arrives before the studio is built goes nowhere."""
    before, rev = studio.state.design, studio.state.revision
    studio._ready.clear()
    try:
        studio.all_inputs()["C1.theta0"].value = before.value("C1.theta0") + 0.002
    finally:
        studio._ready.set()
    assert studio.state.design == before and studio.state.revision == rev
    assert "still starting" in studio.status[0]


def test_concurrent_starts_keep_their_own_policy():
    """The serve hook is held only while a server starts: two studios started at once both check."""
    out: list[int] = []

    def start() -> None:
        s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=None, with_controller=False)
        try:
            out.append(int(_handshake(s.port, "http://evil.example")))
        finally:
            s.close()

    threads = [threading.Thread(target=start) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(TIMEOUT)
    assert out == [403, 403]


def test_a_failing_autosave_stays_on_screen_until_it_works(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the autosave's folder should be")
    s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=blocker / "session.json", coalesce=0.0,
               with_controller=False)
    try:
        assert s.wait_idle(TIMEOUT)
        h = s.all_inputs()["C1.theta0"]
        h.value = h.value + 0.001
        assert s.wait_idle(TIMEOUT)  # the result's status line came after the failed write ...
        w = s.gui_status.warning
        assert w.visible and "autosave" in w.content and "not being saved" in w.content  # ... the warning stays
        blocker.unlink()
        blocker.mkdir()
        h.value = h.value + 0.001
        assert s.wait_idle(TIMEOUT)
        assert not w.visible and (blocker / "session.json").exists()
    finally:
        s.close()


# --- GUI updates of other props, integers no broadcast can carry ----------------------------------


def _send_updates(studio: Studio, uuid, updates) -> None:
    msg = _messages.GuiUpdateMessage(uuid, updates)
    for cb in studio.server.gui._websock_interface._incoming_handlers[_messages.GuiUpdateMessage]:
        out = cb(ClientId(0), msg)
        if asyncio.iscoroutine(out):
            runner = threading.Thread(target=asyncio.run, args=(out,))
            runner.start()
            runner.join(30)


def test_a_huge_seed_is_refused_before_viser_casts_it(studio):
    seed = studio.optimize_panel.seed
    before = seed.value
    _send_updates(studio, seed._impl.uuid, {"value": 1e308})
    assert seed.value == before and isinstance(seed.value, int)
    assert "edit refused: seed: expected a whole number within +-2^53, found 1e+308" in studio.status[0]
    _send_updates(studio, seed._impl.uuid, {"value": -3})  # the box's min is 0
    assert seed.value == before and "expected a number in [0, 4294967295], found -3" in studio.status[0]
    _send_updates(studio, seed._impl.uuid, {"value": 7})
    assert seed.value == 7


@pytest.mark.parametrize("updates", [{"update_cb": []}, {"removed": True}, {"props": None},
                                     {"value": 2.9, "update_cb": []}, {}])
def test_only_the_value_is_updated_from_a_page(studio, updates):
    key = "C1.theta0"
    h = studio.all_inputs()[key]
    state = h._impl
    callbacks, props = list(state.update_cb), state.props
    _send_updates(studio, state.uuid, dict(updates))
    assert state.update_cb == callbacks and state.props is props and not state.removed
    assert "expected an update of the value only" in _refusal(studio)
    old = studio.state.design.value(key)
    h.value = old + 0.001  # the control still edits
    assert studio.state.design.value(key) == pytest.approx(old + 0.001)
    assert studio.wait_idle(TIMEOUT)


def test_duplicate_host_or_origin_headers_are_403(studio):
    def status(headers: list[tuple[str, str]]) -> int:
        c = http.client.HTTPConnection("127.0.0.1", studio.port, timeout=10)
        c.putrequest("GET", "/", skip_host=True)
        for k, v in headers:
            c.putheader(k, v)
        c.endheaders()
        return c.getresponse().status

    here = f"127.0.0.1:{studio.port}"
    assert status([("Host", here)]) == 200
    assert status([("Host", here), ("Host", here)]) == 403
    assert status([("Host", here), ("Origin", f"http://{here}"), ("Origin", f"http://{here}")]) == 403


@pytest.mark.parametrize("frame", [
    b"\xc1\xc1 not msgpack",
    "a text frame",
    b"\x81\xa4type\xa9NoSuchMsg",  # {"type": "NoSuchMsg"}
    None,  # a GuiUpdateMessage whose uuid is a list (built below)
])
def test_malformed_frames_are_dropped_with_one_line(studio, frame, caplog):
    import msgspec

    from studio.input_guard import decode_frame

    if frame is None:
        frame = msgspec.msgpack.encode({"type": "GuiUpdateMessage", "uuid": [1, 2], "updates": {"value": 1}})
    message, why = decode_frame(frame, _messages.Message)
    assert message is None and why
    # through a real connection: the frame is dropped and the page stays connected and served
    port = studio.port
    import viser

    with wsc.connect(f"ws://127.0.0.1:{port}", subprotocols=[f"viser-v{viser.__version__}"], open_timeout=10) as ws:
        ws.send(frame)
        ws.send(msgspec.msgpack.encode({"type": "NoSuchMsg"}))
        ws.recv(timeout=30)  # still served: viser's messages keep coming
    assert _handshake(port, f"http://127.0.0.1:{port}") == "open"
    tracebacks = [r for r in caplog.records if r.exc_info or "Traceback" in r.getMessage()]
    assert not tracebacks
    assert any("dropped a malformed message from a page" in r.getMessage() for r in caplog.records)


def test_well_formed_page_messages_still_decode():
    from studio.input_guard import decode_frame

    msg = _messages.GuiUpdateMessage("abc", {"value": 1.5})
    out, why = decode_frame(__import__("msgspec").msgpack.encode(msg.as_serializable_dict()), _messages.Message)
    assert why is None and out == msg
    cam = _messages.ViewerCameraMessage((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0), 1.0, 0.01, 100.0, 480, 640,
                                        (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    out, why = decode_frame(__import__("msgspec").msgpack.encode(cam.as_serializable_dict()), _messages.Message)
    assert why is None and out == cam
