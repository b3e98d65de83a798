"""What the studio adds to viser's page: keyboard tuning without camera motion, uploads limited before
they are sent, and one notification per upload.

viser 1.1.1 has no public API for these; this module reaches into it (as :mod:`studio.input_guard`
does) and patches nothing of its client bundle:

- **Arrow keys.** viser's camera controls listen for arrow keys on the document (bubbling) and skip
  only INPUT, TEXTAREA, SELECT and editable targets; a slider thumb is a div (``role="slider"``), so
  each arrow press stepped the slider *and* rotated the camera. Mantine's slider
  takes its keys in React's capture phase, so a listener on ``<body>`` (below the document) that
  stops the bubbling keydown of a slider leaves the slider stepping and the camera still.
- **Upload size.** viser's upload button sends the whole file in 512 kB parts before Python sees any
  of it. A capture-phase ``change`` listener refuses a file over the limit in the page (nothing is
  sent) with one notice; the server also refuses a transfer whose announced size is over the
  limit before buffering any part (a page without the script).
- **One notification.** viser's page shows "File uploaded successfully" for every upload; when the
  studio refuses the content, :meth:`PageHooks.refuse_upload` removes that notification and shows
  the refusal in its place.

The script runs through viser's ``RunJavascriptMessage`` (the one viser uses to ship plotly.js),
queued once: viser keeps it for pages that connect later.
"""

from __future__ import annotations

import threading
from typing import Any

import viser
from viser import _messages

_SCRIPT = """
if (!window.__sqPage) {
  window.__sqPage = 1;
  document.body.addEventListener('keydown', function (e) {
    var t = e.target;
    if (t && t.closest && t.closest('[role=slider]')) e.stopPropagation();
  });
  // a number box of a slider: letters are dropped as typed and an empty box is never sent, so say so
  // in the Tune tab's message line and show the slider's value again
  var typed = new WeakMap();
  function numberBox(t) {
    return t && t.tagName === 'INPUT' && t.closest && t.closest('.mantine-NumberInput-root') ? t : null;
  }
  document.addEventListener('beforeinput', function (e) {
    var t = numberBox(e.target);
    if (t && e.data) typed.set(t, (typed.get(t) || '') + e.data);
  }, true);
  document.addEventListener('focusin', function (e) {
    var t = numberBox(e.target);
    if (t) typed.set(t, '');
  }, true);
  function checkBox(t) {
    var text = typed.get(t) || '';
    var ok = t.value.trim() !== '' && isFinite(Number(t.value));
    if (ok || !text) return;
    typed.set(t, '');
    var row = t.closest('.mantine-Flex-root') || t.parentElement;
    var slider = row && row.parentElement ? row.parentElement.querySelector('[role=slider]') : null;
    var line = document.getElementById('sq-tune-message');
    var now = slider ? slider.getAttribute('aria-valuenow') : null;
    if (line) {
      line.dataset.kind = 'error';
      line.style.color = '#b00020';
      line.textContent = 'edit refused: "' + text + '" is not a number' +
        (now !== null ? '; the value stays ' + now : '');
    }
    if (now !== null) {
      var set = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
      set.call(t, now);
      t.dispatchEvent(new Event('input', {bubbles: true}));
    }
  }
  document.addEventListener('focusout', function (e) { var t = numberBox(e.target); if (t) checkBox(t); }, true);
  document.addEventListener('keydown', function (e) {
    var t = numberBox(e.target);
    if (t && e.key === 'Enter') checkBox(t);
  }, true);
  var LIMIT = %(limit)d;
  document.addEventListener('change', function (e) {
    var t = e.target;
    if (!t || t.type !== 'file' || !t.files || !t.files.length) return;
    var f = t.files[0];
    if (f.size <= LIMIT) return;
    e.stopImmediatePropagation();
    e.stopPropagation();
    t.value = '';
    var d = document.createElement('div');
    d.id = 'sq-upload-refused';
    d.setAttribute('role', 'alert');
    d.textContent = 'Upload refused: ' + f.name + ' is ' + (f.size / 1e6).toFixed(2) +
      ' MB, over the ' + (LIMIT / 1e6).toFixed(0) + ' MB limit (nothing was sent).';
    d.style.cssText = 'position:fixed;right:16px;bottom:16px;z-index:10000;max-width:360px;' +
      'background:#fff;border-left:4px solid #b00020;color:#b00020;padding:10px 14px;' +
      'font:13px sans-serif;box-shadow:0 2px 10px rgba(0,0,0,0.2);border-radius:4px';
    var old = document.getElementById('sq-upload-refused');
    if (old) old.remove();
    document.body.appendChild(d);
    setTimeout(function () { d.remove(); }, 8000);
  }, true);
}
"""


def page_script(max_upload: int) -> str:
    """The page's script for an upload limit of ``max_upload`` bytes."""
    return _SCRIPT % {"limit": int(max_upload)}


class PageHooks:
    """Install the page script and the server-side upload checks (module docstring).

    Args:
        server: the studio's viser server.
        max_upload: the largest upload accepted [bytes].
        on_refused: called with the refusal message of a transfer refused by its announced size.
    """

    def __init__(self, server: viser.ViserServer, max_upload: int, on_refused: Any = lambda _m: None):
        self.max_upload = int(max_upload)
        self._on_refused = on_refused
        self._last: dict[Any, str] = {}  # client id -> its last upload's notification id
        self._refusals: dict[Any, Any] = {}  # client id -> its last refusal's notification
        self._lock = threading.Lock()
        self._server = server
        gui = server.gui
        self._iface = gui._websock_interface
        self._iface.queue_message(_messages.RunJavascriptMessage(source=page_script(self.max_upload)))
        original = gui._handle_file_transfer_start

        def start(client_id: Any, message: _messages.FileTransferStartUpload) -> None:
            with self._lock:
                self._last[client_id] = "upload-" + message.transfer_uuid  # the page's notification id
            if message.size_bytes > self.max_upload:
                msg = (f"upload refused: {message.filename} is {message.size_bytes} bytes, over the "
                       f"{self.max_upload // 1_000_000} MB limit")
                self._notify(client_id, "Upload refused", msg)
                self._on_refused(msg)
                return  # no state: viser drops the parts unbuffered
            original(client_id, message)

        self._iface.unregister_handler(_messages.FileTransferStartUpload, original)
        self._iface.register_handler(_messages.FileTransferStartUpload, start)

    def refuse_upload(self, client: Any, title: str, message: str) -> None:
        """Replace the client's last upload notification by this refusal (one notification)."""
        if client is None:
            return
        self._notify(client.client_id, title, message)

    def _notify(self, client_id: Any, title: str, message: str) -> None:
        # Removing the page's own notification and showing a new one is free of races: an update of
        # it could arrive before the page's last progress render, which would overwrite it.
        with self._lock:
            uid = self._last.pop(client_id, None)
        client = self._server.get_clients().get(client_id)
        if client is None:
            return
        if uid is not None:
            client._websock_connection.queue_message(_messages.RemoveNotificationMessage(uid))
        with self._lock:
            previous = self._refusals.pop(client_id, None)
        if previous is not None:  # the next refusal replaces the last one
            previous.remove()
        handle = client.add_notification(title, message, color="red", auto_close_seconds=30.0)
        with self._lock:
            self._refusals[client_id] = handle


__all__ = ["PageHooks", "page_script"]
