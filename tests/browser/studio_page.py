"""Page helpers for the real-browser tests (a module of its own: ``conftest`` is not importable by name
when several conftest.py files exist)."""

from __future__ import annotations

import threading
import time

READY = "() => !document.body.innerText.includes('Connecting') && document.querySelector('canvas') !== null"


def open_studio(page, studio) -> None:
    """Load the page and wait until it is connected, the canvas exists and the charts are up."""
    page.goto(studio.url)
    page.wait_for_function(READY, timeout=60_000)
    uuid = studio.gui_plots.charts["portrait"]._impl.uuid
    page.wait_for_function("(u) => !!(window.__viserTestpoints && window.__viserTestpoints.uplots"
                           " && window.__viserTestpoints.uplots[u])", arg=uuid, timeout=60_000)


def wait_for(pred, timeout: float = 60.0) -> None:
    """Wait until ``pred()`` holds (server state reached by websocket messages)."""
    deadline = time.monotonic() + timeout
    tick = threading.Event()
    while not pred():
        assert time.monotonic() < deadline, "timed out waiting for the studio's state"
        tick.wait(0.02)


def dropdown_options(page, label: str) -> list[str]:
    """The options a person sees on opening the dropdown labelled ``label`` (closed again after)."""
    box = page.locator("input:visible").and_(page.get_by_label(label, exact=True)).first
    box.click()
    shown = page.locator('[role="option"]:visible')
    shown.first.wait_for(timeout=30_000)
    out = [o.inner_text().strip() for o in shown.all()]
    page.keyboard.press("Escape")
    page.wait_for_function("() => ![...document.querySelectorAll('[role=option]')].some(o => o.offsetParent)",
                           timeout=30_000)
    return out
