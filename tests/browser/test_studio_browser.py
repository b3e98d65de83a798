"""The studio in a real browser (Debian chromium + Playwright): load, edit, export/import, two tabs.

Every wait is on page or server state (no fixed sleeps): SwiftShader renders at ~10 fps.
"""

from __future__ import annotations

import io
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from studio_page import open_studio

FINGERPRINT = """([u, k]) => { const c = window.__viserTestpoints.uplots[u].chart; let s = 0;
  for (const v of c.data[k]) { if (Number.isFinite(v)) s += v; } return s; }"""
QUAT = """(name) => { const q = window.__viserMutable.nodeRefFromName[name].quaternion;
  return [q.w, q.x, q.y, q.z]; }"""


@pytest.fixture
def fresh(studio, shared):
    studio.reset()
    assert studio.wait_idle(120)
    return studio


@pytest.fixture
def page(shared, fresh):
    _, page = shared
    page.get_by_role("tab", name="Tune").click()
    page.wait_for_function("() => document.querySelector('[role=\"slider\"]')"
                           ".getAttribute('aria-valuenow') === '2.895'", timeout=60_000)
    return page


def wait_for(pred, timeout: float = 60.0) -> None:
    """Wait until ``pred()`` holds (server state reached by websocket messages)."""
    deadline = time.monotonic() + timeout
    tick = threading.Event()
    while not pred():
        assert time.monotonic() < deadline, "timed out waiting for the studio's state"
        tick.wait(0.02)


def uuid(studio, name: str) -> str:
    return studio.gui_plots.charts[name]._impl.uuid


def slider(page, label: str):
    """The slider whose row carries ``label`` (the first of that label)."""
    row = page.locator("div", has_text=label).filter(has=page.locator('[role="slider"]')).last
    return row.locator('[role="slider"]').first


def test_page_loads_and_canvas_renders(page, fresh, tmp_path):
    page.wait_for_function("() => !!window.__viserMutable.nodeRefFromName['/robot/hind_shin/hind_thigh/platform']",
                           timeout=60_000)
    canvas = page.locator("canvas").first
    box = canvas.bounding_box()
    assert box["width"] > 200 and box["height"] > 200
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(canvas.screenshot(path=str(tmp_path / "canvas.png")))).convert("L"))
    assert img.std() > 5  # not a blank canvas: ground, robot, overlays
    assert "period" in page.locator("#sq-status").inner_text()


def test_slider_updates_plot_and_robot_pose(page, fresh):
    fresh.gui_play.time.value = 0.0
    fresh.show_time(0.0)
    node = "/robot/hind_shin/hind_thigh"
    page.wait_for_function("(n) => !!window.__viserMutable.nodeRefFromName[n]", arg=node, timeout=60_000)
    u = uuid(fresh, "portrait")
    before_plot = page.evaluate(FINGERPRINT, [u, 1])
    before_q = page.evaluate(QUAT, node)
    s = page.locator('[role="slider"]').nth(1)  # C1 phi0 q2 (the stance knee)
    assert s.get_attribute("aria-valuenow") == "0.53"
    s.focus()
    for _ in range(5):
        s.press("ArrowRight")
    page.wait_for_function("(s) => s.getAttribute('aria-valuenow') === '0.535'", arg=s.element_handle(),
                           timeout=30_000)
    wait_for(lambda: fresh.state.design.value("C1.phi0.0") == pytest.approx(0.535))  # all keys arrived
    assert fresh.wait_idle(120)
    page.wait_for_function(f"([u, k, b]) => ({FINGERPRINT})([u, k]) !== b", arg=[u, 1, before_plot], timeout=60_000)
    expected = [float(v) for v in fresh.scene.links[1].wxyz]
    assert not np.allclose(expected, before_q, atol=1e-6)
    page.wait_for_function(f"([n, e]) => ({QUAT})(n).every((v, i) => Math.abs(v - e[i]) < 1e-5)",
                           arg=[node, expected], timeout=60_000)


def test_export_downloads_a_file_that_reimports(page, fresh):
    fresh.edit("C2.phi0.1", 2.6)
    assert fresh.wait_idle(120)
    design = fresh.state.design
    page.get_by_role("tab", name="Files").click()
    with page.expect_download(timeout=60_000) as d:
        page.get_by_role("button", name="Download gait (.json)").click()
    path = d.value.path()
    content = Path(path).read_bytes()
    assert json.loads(content)["schema"] == "semiquad.gait"
    assert content == fresh.export_gait()
    fresh.reset()
    assert fresh.wait_idle(120) and fresh.state.design != design
    page.locator("input[type=file][accept=\"application/json\"]").set_input_files(path)
    page.wait_for_function("() => document.querySelector('#sq-status').innerText.includes('loaded')", timeout=60_000)
    wait_for(lambda: fresh.state.design == design)
    assert fresh.wait_idle(120)


def test_malformed_upload_shows_an_error(page, fresh, tmp_path):
    design, rev = fresh.state.design, fresh.state.revision
    bad = tmp_path / "broken.json"
    bad.write_text('{"schema": "semiquad.gait", "schema_version": 1, "sets": [')
    page.get_by_role("tab", name="Files").click()
    page.locator("input[type=file][accept=\"application/json\"]").set_input_files(str(bad))
    page.wait_for_function("() => document.querySelector('#sq-status').innerText.includes('upload refused')",
                           timeout=60_000)
    assert "not valid JSON" in page.locator("#sq-status").inner_text()
    assert fresh.state.design is design and fresh.state.revision == rev


def test_second_tab_sees_the_same_state(page, fresh, shared):
    context, _ = shared
    other = context.new_page()
    open_studio(other, fresh)
    s1 = page.locator('[role="slider"]').nth(0)  # C1 theta0
    s2 = other.locator('[role="slider"]').nth(0)
    assert s2.get_attribute("aria-valuenow") == "2.895"
    s1.focus()
    s1.press("ArrowLeft")
    other.wait_for_function("(s) => s.getAttribute('aria-valuenow') === '2.894'", arg=s2.element_handle(),
                            timeout=30_000)
    wait_for(lambda: fresh.state.design.value("C1.theta0") == pytest.approx(2.894))
    assert fresh.wait_idle(120)
    # both tabs show the same recomputed result
    u = uuid(fresh, "portrait")
    page.wait_for_function(f"([u, e]) => Math.abs(({FINGERPRINT})([u, 1]) - e) < 1e-9",
                           arg=[u, float(np.nansum(fresh.gui_plots.charts["portrait"].data[1]))], timeout=60_000)
    a = page.evaluate(FINGERPRINT, [u, 1])
    other.wait_for_function(f"([u, a]) => ({FINGERPRINT})([u, 1]) === a", arg=[u, a], timeout=60_000)
    other.close()


def test_synthesis_and_walk_tabs_render_and_run(page, fresh):
    """Sweep (run from the page: heat map image), Recording (upload from the page: fit table), Walk."""
    page.get_by_role("tab", name="Sweep").click()
    page.get_by_role("button", name="Run sweep").click()
    wait_for(lambda: fresh.sweep_panel.run is not None and not fresh.sweep_panel.task.running, 120)
    page.wait_for_function("() => document.body.innerText.includes('designs of C1 in')", timeout=60_000)
    page.wait_for_function("() => [...document.querySelectorAll('img')].some(i => i.naturalWidth > 100)",
                           timeout=60_000)
    page.get_by_role("tab", name="Optimise").click()
    page.get_by_role("button", name="Optimise").first.wait_for(timeout=60_000)
    page.get_by_role("tab", name="Recording").click()
    rec = Path(__file__).resolve().parents[2] / "assets" / "recordings" / "vhc_smooth.npz"
    page.locator("input[type=file][accept=\".csv,.npz\"]").set_input_files(str(rec))
    wait_for(lambda: fresh.recording_panel.fit is not None and not fresh.recording_panel.task.running, 120)
    page.wait_for_function("() => document.body.innerText.includes('reduced q max')", timeout=60_000)
    page.get_by_role("tab", name="Walk").click()
    page.wait_for_function("() => document.body.innerText.includes('Walk the current gait')", timeout=60_000)
    page.wait_for_function("() => document.body.innerText.includes('lifting the foot')"
                           " && document.body.innerText.includes('per step (dashed')", timeout=60_000)
    page.get_by_role("tab", name="Tune").click()
