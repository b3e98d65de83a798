"""The Controller tab never shows an older design's controller: its verdict and chart go with the design
they were computed for (a studio with the controller on; the other browser modules run without it)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from studio_page import open_studio, wait_for

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def studio():
    os.environ.setdefault("SEMIQUAD_CACHE", str(Path.home() / ".cache" / "semiquad"))
    import semiquad as sq
    from semiquad.vhc.gaitfile import load_gait
    from studio.app import Studio

    s = Studio(sq.Robot.load(), load_gait(), host="127.0.0.1", port=0, autosave=None, coalesce=0.0,
               with_controller=True)
    assert s.wait_idle(180)
    yield s
    s.close()


def test_a_design_without_controller_shows_no_older_verdict_or_chart(browser, browser_context_args, studio):
    context = browser.new_context(**browser_context_args)
    page = context.new_page()
    open_studio(page, studio)
    page.get_by_role("tab", name="Controller").click()
    chart = studio.gui_plots.charts["convergence"]._impl.uuid
    shown = "(u) => { const t = window.__viserTestpoints.uplots[u]; return !!t && t.chart.root.offsetParent !== null; }"
    page.wait_for_function("() => document.body.innerText.includes('Floquet multipliers: stable')", timeout=120_000)
    page.wait_for_function(shown, arg=chart, timeout=60_000)

    rp = studio.recording_panel
    rp.submit("pd_step_7dof.csv", (ROOT / "assets" / "recordings" / "pd_step_7dof.csv").read_bytes())
    wait_for(lambda: rp.fit is not None and not rp.task.running, 180)
    page.get_by_role("tab", name="Recording").click()
    page.get_by_role("button", name="Load the fit as a gait").click()
    wait_for(lambda: studio.state.design.fixed_sets != (), 60)
    assert studio.wait_idle(180)
    page.wait_for_function("() => document.body.innerText.includes('no controller for this design')",
                           timeout=60_000)
    assert "Floquet multipliers: stable" not in page.locator("body").inner_text()
    assert not page.evaluate(shown, chart)  # the previous design's convergence is not drawn
    page.screenshot(path="/tmp/controller-stale.png")

    studio.undo()  # back to the shipped gait: its controller again
    assert studio.wait_idle(180)
    page.wait_for_function("() => document.body.innerText.includes('Floquet multipliers: stable')", timeout=120_000)
    page.wait_for_function(shown, arg=chart, timeout=60_000)
    # the convergence in decades on the left axis, I signed on its own right axis
    scales = page.evaluate("(u) => { const c = window.__viserTestpoints.uplots[u].chart;"
                           " return [c.scales.y.min, c.scales.y.max, c.scales.I.min, c.scales.I.max,"
                           " c.axes.map(a => a.label || '')]; }", chart)
    assert scales[1] - scales[0] >= 3  # decades: at least three of them on the left axis
    assert scales[2] == -scales[3] < 0  # I's axis holds both signs
    assert scales[4] == ["t [s]", "log10 |x_perp|, log10 |y|", "I (signed, scale in legend)"]
    page.screenshot(path="/tmp/controller-current.png")
    context.close()


def test_no_chart_clips_its_top_or_right_tick_labels(browser, browser_context_args, studio):
    """Every chart leaves room above and right of its plot area for half a tick label (11 px font)."""
    context = browser.new_context(**browser_context_args)
    page = context.new_page()
    open_studio(page, studio)
    room = page.evaluate("() => Object.values(window.__viserTestpoints.uplots).map(t => { const c = t.chart;"
                         " const r = window.devicePixelRatio || 1; return [c.bbox.top / r,"
                         " (c.ctx.canvas.width - c.bbox.left - c.bbox.width) / r]; })")
    assert len(room) >= 4  # the charts of the open tabs (the others mount when shown)
    for top, right in room:
        assert top >= 6 and right >= 6, room
    context.close()
