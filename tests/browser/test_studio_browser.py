"""The studio in a real browser (Debian chromium + Playwright): load, edit, export/import, two tabs.

Every wait is on page or server state (no fixed sleeps): SwiftShader renders at ~10 fps.
"""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from conftest import open_studio

FINGERPRINT = """([u, k]) => { const c = window.__viserTestpoints.uplots[u].chart; let s = 0;
  for (const v of c.data[k]) { if (Number.isFinite(v)) s += v; } return s; }"""
QUAT = """(name) => { const q = window.__viserMutable.nodeRefFromName[name].quaternion;
  return [q.w, q.x, q.y, q.z]; }"""


@pytest.fixture
def fresh(studio):
    studio.reset()
    assert studio.wait_idle(120)
    return studio


def uuid(studio, name: str) -> str:
    return studio.gui_plots.charts[name]._impl.uuid


def slider(page, label: str):
    """The slider whose row carries ``label`` (the first of that label)."""
    row = page.locator("div", has_text=label).filter(has=page.locator('[role="slider"]')).last
    return row.locator('[role="slider"]').first


def test_page_loads_and_canvas_renders(page, fresh, tmp_path):
    open_studio(page, fresh)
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
    open_studio(page, fresh)
    fresh.show_time(0.0)
    node = "/robot/hind_shin/hind_thigh"
    page.wait_for_function("(n) => !!window.__viserMutable.nodeRefFromName[n]", arg=node, timeout=60_000)
    u = uuid(fresh, "portrait")
    before_plot = page.evaluate(FINGERPRINT, [u, 1])
    before_q = page.evaluate(QUAT, node)
    s = page.locator('[role="slider"]').nth(1)  # C1 phi0 q2 (the stance knee)
    assert s.get_attribute("aria-valuenow") == "0.53"
    s.focus()
    for _ in range(20):
        s.press("ArrowRight")
    page.wait_for_function("(s) => s.getAttribute('aria-valuenow') === '0.55'", arg=s.element_handle(),
                           timeout=30_000)
    assert fresh.wait_idle(120)
    assert fresh.state.design.value("C1.phi0.0") == pytest.approx(0.55)
    page.wait_for_function(f"([u, k, b]) => ({FINGERPRINT})([u, k]) !== b", arg=[u, 1, before_plot], timeout=60_000)
    page.wait_for_function(f"([n, b]) => JSON.stringify(({QUAT})(n)) !== JSON.stringify(b)", arg=[node, before_q],
                           timeout=60_000)
    after_q = page.evaluate(QUAT, node)
    expected = fresh.scene.links[1].wxyz
    np.testing.assert_allclose(after_q, expected, atol=1e-5)


def test_export_downloads_a_file_that_reimports(page, fresh):
    fresh.edit("C2.phi0.1", 2.6)
    assert fresh.wait_idle(120)
    design = fresh.state.design
    open_studio(page, fresh)
    page.get_by_role("tab", name="Files").click()
    with page.expect_download(timeout=60_000) as d:
        page.get_by_role("button", name="Download gait (.json)").click()
    path = d.value.path()
    content = open(path, "rb").read()
    assert json.loads(content)["schema"] == "semiquad.gait"
    assert content == fresh.export_gait()
    fresh.reset()
    assert fresh.wait_idle(120) and fresh.state.design != design
    page.locator("input[type=file]").set_input_files(path)
    page.wait_for_function("() => document.querySelector('#sq-status').innerText.includes('loaded')", timeout=60_000)
    assert fresh.wait_idle(120)
    assert fresh.state.design == design


def test_malformed_upload_shows_an_error(page, fresh, tmp_path):
    open_studio(page, fresh)
    design, rev = fresh.state.design, fresh.state.revision
    bad = tmp_path / "broken.json"
    bad.write_text('{"schema": "semiquad.gait", "schema_version": 1, "sets": [')
    page.get_by_role("tab", name="Files").click()
    page.locator("input[type=file]").set_input_files(str(bad))
    page.wait_for_function("() => document.querySelector('#sq-status').innerText.includes('upload refused')",
                           timeout=60_000)
    assert "not valid JSON" in page.locator("#sq-status").inner_text()
    assert fresh.state.design is design and fresh.state.revision == rev


def test_second_tab_sees_the_same_state(page, fresh, context):
    open_studio(page, fresh)
    other = context.new_page()
    open_studio(other, fresh)
    s1 = page.locator('[role="slider"]').nth(0)  # C1 theta0
    s2 = other.locator('[role="slider"]').nth(0)
    assert s2.get_attribute("aria-valuenow") == "2.895"
    s1.focus()
    s1.press("ArrowLeft")
    other.wait_for_function("(s) => s.getAttribute('aria-valuenow') === '2.894'", arg=s2.element_handle(),
                            timeout=30_000)
    assert fresh.wait_idle(120)
    status = fresh.gui_status.html.content
    other.wait_for_function("(t) => document.querySelector('#sq-status').outerHTML.length > 0 && "
                            "document.querySelector('#sq-status').innerText.trim() === t",
                            arg=page.locator("#sq-status").inner_text().strip() if status else "", timeout=60_000)
    other.close()
