"""The studio in a real browser (Debian chromium + Playwright): load, edit, export/import, two tabs.

Every wait is on page or server state (no fixed sleeps): SwiftShader renders at ~10 fps.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from studio_page import open_studio, wait_for

FINGERPRINT = """([u, k]) => { const c = window.__viserTestpoints.uplots[u].chart; let s = 0;
  for (const v of c.data[k]) { if (Number.isFinite(v)) s += v; } return s; }"""
QUAT = """(name) => { const q = window.__viserMutable.nodeRefFromName[name].quaternion;
  return [q.w, q.x, q.y, q.z]; }"""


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
    page.wait_for_function("() => { const m = document.querySelector('#sq-files-message');"
                           " return m && m.innerText.includes('upload refused'); }", timeout=60_000)
    assert "not valid JSON" in page.locator("#sq-files-message").inner_text()
    assert "refused" not in page.locator("#sq-status").inner_text()  # the tab's message, not the global line
    assert fresh.state.design is design and fresh.state.revision == rev
    # one notification for the upload: viser's own, turned into the refusal
    page.wait_for_function("() => [...document.querySelectorAll('.mantine-Notification-root')]"
                           ".some(n => n.innerText.includes('Upload refused'))", timeout=30_000)
    page.wait_for_function("() => [...document.querySelectorAll('.mantine-Notification-root')]"
                           ".filter(n => n.innerText.includes('broken.json')).length === 1", timeout=30_000)


def test_an_upload_over_the_limit_is_refused_before_it_is_sent(page, fresh, tmp_path):
    big = tmp_path / "big.json"
    big.write_bytes(b" " * 1_500_000)
    sent = []
    page.on("websocket", lambda ws: ws.on("framesent", lambda f: sent.append(len(f))))
    page.get_by_role("tab", name="Files").click()
    page.locator("input[type=file][accept=\"application/json\"]").set_input_files(str(big))
    page.wait_for_selector("#sq-upload-refused", timeout=30_000)
    assert "over the 1 MB limit" in page.locator("#sq-upload-refused").inner_text()
    assert sum(sent) < 100_000  # nothing of the file went over the websocket


def test_arrow_keys_step_the_slider_and_leave_the_camera_still(page, fresh):
    cam = "() => { const c = window.__viserMutable.camera; return [c.position.x, c.position.y, c.position.z," \
          " c.quaternion.w, c.quaternion.x, c.quaternion.y, c.quaternion.z]; }"
    page.wait_for_function("() => !!window.__viserMutable.camera", timeout=60_000)
    s = page.locator('[role="slider"]').nth(0)  # C1 theta0
    s.focus()
    before = page.evaluate(cam)
    for _ in range(3):
        s.press("ArrowRight")
    page.wait_for_function("(s) => s.getAttribute('aria-valuenow') === '2.898'", arg=s.element_handle(),
                           timeout=30_000)
    page.keyboard.down("ArrowLeft")  # a held key: the camera would turn at 50 deg/s
    page.wait_for_function("(s) => Number(s.getAttribute('aria-valuenow')) < 2.898", arg=s.element_handle(),
                           timeout=30_000)
    page.keyboard.up("ArrowLeft")
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    assert np.allclose(page.evaluate(cam), before, atol=1e-9)
    wait_for(lambda: fresh.state.design.value("C1.theta0") != pytest.approx(2.895))
    assert fresh.wait_idle(120)


def test_a_number_box_out_of_range_is_refused_and_reset(page, fresh):
    page.locator('[role="slider"]').nth(0).wait_for()
    num = page.locator(".mantine-NumberInput-input").first
    num.fill("99")
    num.press("Enter")
    wait_for(lambda: "expected a value in" in fresh.status[0] or fresh.state.design.value("C1.theta0") != 99.0, 30)
    assert fresh.state.design.value("C1.theta0") == pytest.approx(2.895)
    page.wait_for_function("() => Number(document.querySelector('.mantine-NumberInput-input').value) < 4",
                           timeout=30_000)


def test_every_chart_has_finite_scales_axis_titles_and_drawn_lines(page, fresh):
    """The recording chart (item 3) and the gait's charts: finite x and y scales, titled axes."""
    fresh.recording_panel.submit("vhc_smooth.npz", (Path(__file__).resolve().parents[2] / "assets" / "recordings"
                                                    / "vhc_smooth.npz").read_bytes())
    wait_for(lambda: fresh.recording_panel.fit is not None and not fresh.recording_panel.task.running, 120)
    page.get_by_role("tab", name="Recording").click()
    scales = """(u) => { const c = window.__viserTestpoints.uplots[u].chart;
      return [c.scales.x.min, c.scales.x.max, c.scales.y.min, c.scales.y.max,
              c.axes.map(a => a.label || ''), c.data.slice(1).map(d => d.filter(Number.isFinite).length)]; }"""
    u = fresh.recording_panel.chart._impl.uuid
    page.wait_for_function("(u) => { const t = window.__viserTestpoints.uplots[u];"
                           " return t && t.chart.data[0].length > 100; }", arg=u, timeout=60_000)
    x0, x1, y0, y1, labels, counts = page.evaluate(scales, u)
    assert all(np.isfinite([x0, x1, y0, y1])) and x1 > x0 and y1 > y0
    assert labels == ["t [s]", "joint angle q [rad]"] and max(counts) > 100
    # the lines are drawn: the plot area has ink of the first series' colour
    ink = page.evaluate("""(u) => { const c = window.__viserTestpoints.uplots[u].chart; const g = c.ctx;
      const d = g.getImageData(0, 0, g.canvas.width, g.canvas.height).data; let n = 0;
      for (let i = 0; i < d.length; i += 4) if (d[i] > 180 && d[i + 1] < 80 && d[i + 2] < 80) n++; return n; }""", u)
    assert ink > 50
    page.get_by_role("tab", name="Reduced").click()
    x0, x1, y0, y1, labels, _ = page.evaluate(scales, uuid(fresh, "portrait"))
    assert all(np.isfinite([x0, x1, y0, y1])) and labels == ["theta [rad]", "dtheta [rad/s]"]
    page.get_by_role("tab", name="Tune").click()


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
    page.wait_for_function("() => document.body.innerText.includes('lifting the foot')", timeout=60_000)
    page.get_by_role("button", name="Check robots").click()  # the gait on 50 mismatched robots, perfect tracking
    page.wait_for_function("() => document.body.innerText.includes('switched and landed on')", timeout=60_000)
    assert fresh.walk_panel.ideal.report is not None and fresh.walk_panel.ideal.report["samples"] == 50
    page.get_by_role("tab", name="Tune").click()


NODE = "(n) => !!window.__viserMutable.nodeRefFromName[n]"


def test_the_scene_heat_map_clears_on_reset(page, fresh):
    sp = fresh.sweep_panel
    sp.set.value, sp.x.value, sp.y.value = "C1", "theta0", "thetap"
    sp.points.value = 3
    assert sp.start_sweep() and sp.task.wait(120)
    page.wait_for_function(NODE, arg="/sweep_heatmap", timeout=60_000)
    page.get_by_role("button", name="Reset to file").click()
    page.wait_for_function(f"(n) => !({NODE})(n)", arg="/sweep_heatmap", timeout=60_000)
    assert sp.scene_map.handle is None


def test_the_walk_overlays_follow_the_stance_foot_and_the_camera_follows(page, fresh):
    """A walk track (a pose carried 0.3 m forward in 1 s): the COM ball, the force arrow and the camera
    move with it instead of staying at the first stance foot."""
    from studio.tracks import make_track

    P0, _ = fresh.good.gait.world_points(0.0)
    t = np.linspace(0.0, 1.0, 41)
    points = P0[None] + (0.3 * t)[:, None, None] * np.array([1.0, 0.0])
    track = make_track(fresh.robot.params, t, points)
    fresh.playback.set_track(track, fresh.state.stamp())  # a walk of the current design: offered
    fresh.gui_play.source.value = "walk"
    fresh.gui_play.time.value = 0.0
    com_x = "() => window.__viserMutable.nodeRefFromName['/overlays/com'].position.x"
    cam = "() => { const p = window.__viserMutable.camera.position; return [p.x, p.y, p.z]; }"
    moved = f"(c) => {{ const p = ({cam})(); return Math.hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]); }}"
    page.wait_for_function(f"(x) => Math.abs(({com_x})() - x) < 1e-6", arg=float(track.com[0, 0]), timeout=60_000)
    cam0 = page.evaluate(cam)
    fresh.gui_play.time.value = 1.0
    page.wait_for_function(f"(x) => Math.abs(({com_x})() - x) < 1e-6", arg=float(track.com[-1, 0]), timeout=60_000)
    assert not fresh.scene.overlays["ghosts"].visible  # the gait's ghosts stay behind: hidden
    force = np.asarray(fresh.scene.overlays["force"].points)[0]
    assert force[0, 0] == pytest.approx(P0[0, 0] + 0.3)  # the arrow starts at the stance foot, carried along
    page.wait_for_function(f"(c) => Math.abs(({moved})(c) - 0.3) < 0.01", arg=cam0, timeout=60_000)  # with the COM
    fresh.gui_play.source.value = "gait"
    assert fresh.scene.overlays["ghosts"].visible


def test_the_optimisers_loaded_result_passes_checks(page, fresh):
    op = fresh.optimize_panel
    op.maxiter.value, op.popsize.value = 2, 3
    page.get_by_role("tab", name="Optimise").click()
    page.get_by_role("button", name="Optimise").first.click()
    wait_for(lambda: op.result is not None and not op.task.running, 120)
    assert op.result.feasible and "feasible" in op.info.content
    page.get_by_role("button", name="Load the result").click()
    wait_for(lambda: fresh.state.design.step == "leap", 60)
    assert fresh.wait_idle(120)
    page.get_by_role("tab", name="Checks").click()
    page.wait_for_function("() => { const f = document.querySelector('#sq-feasibility');"
                           " return f && f.innerText.includes('0 failed'); }", timeout=60_000)
    assert page.locator("#sq-feasibility .sq-check[data-ok=false]").count() == 0
    page.get_by_role("tab", name="Reduced").click()
    page.get_by_role("tab", name="Tune").click()
