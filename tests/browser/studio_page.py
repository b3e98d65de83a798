"""Page helpers for the real-browser tests (a module of its own: ``conftest`` is not importable by name
when several conftest.py files exist)."""

from __future__ import annotations

READY = "() => !document.body.innerText.includes('Connecting') && document.querySelector('canvas') !== null"


def open_studio(page, studio) -> None:
    """Load the page and wait until it is connected, the canvas exists and the charts are up."""
    page.goto(studio.url)
    page.wait_for_function(READY, timeout=60_000)
    uuid = studio.gui_plots.charts["portrait"]._impl.uuid
    page.wait_for_function("(u) => !!(window.__viserTestpoints && window.__viserTestpoints.uplots"
                           " && window.__viserTestpoints.uplots[u])", arg=uuid, timeout=60_000)
