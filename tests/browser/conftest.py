"""Fixtures for the real-browser tests: Debian's chromium driven by pytest-playwright.

Never ``playwright install``: the browser is /usr/bin/chromium (``make test`` installs it with apt).
The studio under test serves on 127.0.0.1 at a free port, without autosave.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from studio_page import open_studio

from studio.headless import ARGS, CHROMIUM


def pytest_collection_modifyitems(config, items):
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.browser)
            if not CHROMIUM.exists():
                item.add_marker(pytest.mark.skip(reason=f"{CHROMIUM} is missing (make browser-deps installs it)"))


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args):
    return {**browser_type_launch_args, "executable_path": str(CHROMIUM), "headless": True, "args": ARGS}


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args):
    return {**browser_context_args, "viewport": {"width": 1280, "height": 800}, "accept_downloads": True}


@pytest.fixture(scope="module")
def studio():
    os.environ.setdefault("SEMIQUAD_CACHE", str(Path.home() / ".cache" / "semiquad"))
    import semiquad as sq
    from semiquad.vhc.gaitfile import load_gait
    from studio.app import Studio

    s = Studio(sq.Robot.load(), load_gait(), host="127.0.0.1", port=0, autosave=None, coalesce=0.0,
               with_controller=False)
    assert s.wait_idle(120)
    yield s
    s.close()


@pytest.fixture(scope="module")
def shared(browser, browser_context_args, studio):
    """One browser context and page on the studio for the whole module (a page load costs seconds
    with software WebGL); tests reset the studio, and the page follows over the websocket."""
    context = browser.new_context(**browser_context_args)
    page = context.new_page()
    open_studio(page, studio)
    yield context, page
    context.close()


@pytest.fixture
def fresh(studio, shared):
    """The module's studio back at the shipped gait, idle."""
    studio.reset()
    assert studio.wait_idle(120)
    return studio


@pytest.fixture
def page(shared, fresh):
    """The shared page on the Tune tab, showing the shipped gait."""
    _, page = shared
    page.get_by_role("tab", name="Tune").click()
    page.wait_for_function("() => document.querySelector('[role=\"slider\"]')"
                           ".getAttribute('aria-valuenow') === '2.895'", timeout=60_000)
    return page
