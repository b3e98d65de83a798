"""The studio never shows an older design's answer as current: walks, robot checks, the controller, and
what the Play tab offers (the one rule of :class:`studio.state.Stamp`), seen in a real browser."""

from __future__ import annotations

from studio_page import dropdown_options, wait_for

STALE = "() => [...document.querySelectorAll('.sq-stale')].filter(e => e.offsetParent !== null)" \
        ".map(e => e.innerText)"


def visible_stale(page) -> list[str]:
    return page.evaluate(STALE)


def test_a_walk_and_a_robot_check_go_stale_on_an_edit_and_play_stops_offering_the_walk(page, fresh):
    wp = fresh.walk_panel
    wp.steps.value = 1
    page.get_by_role("tab", name="Walk").click()
    assert not page.get_by_text("per step (dashed").is_visible()  # no empty chart before a walk
    page.get_by_role("button", name="Walk", exact=True).click()
    wait_for(lambda: wp.track is not None and not wp.task.running, 180)
    page.wait_for_function("() => document.body.innerText.includes('walked 1 step')", timeout=60_000)
    page.get_by_role("button", name="Check robots").click()
    wait_for(lambda: wp.ideal.report is not None and not wp.ideal.task.running, 180)
    page.wait_for_function("() => document.body.innerText.includes('robots at +-10 %')", timeout=60_000)
    assert visible_stale(page) == []
    page.get_by_role("tab", name="Play").click()
    assert dropdown_options(page, "Show") == ["gait", "walk"]  # no controller in this studio

    page.get_by_role("tab", name="Tune").click()
    s = page.locator('[role="slider"]').nth(0)  # C1 theta0
    s.focus()
    s.press("ArrowRight")
    wait_for(lambda: fresh.state.revision > 0 and not wp.studio.state.is_current(wp.stamp), 30)
    assert fresh.wait_idle(120)
    page.get_by_role("tab", name="Walk").click()
    page.wait_for_function(f"() => ({STALE})().length === 2", timeout=30_000)
    marks = visible_stale(page)
    assert "this walk was" in marks[0] and "walk again" in marks[0]
    assert "this check was" in marks[1] and "check robots again" in marks[1]
    assert not page.get_by_text("per step (dashed").is_visible()  # the old walk's chart is hidden
    assert not page.get_by_text("max torque [N m]").is_visible()  # and its table
    page.get_by_role("tab", name="Play").click()
    assert dropdown_options(page, "Show") == ["gait"]

    fresh.undo()  # back to the walked design: its walk is current again
    assert fresh.wait_idle(120)
    page.get_by_role("tab", name="Walk").click()
    page.wait_for_function(f"() => ({STALE})().length === 0", timeout=30_000)
    page.get_by_role("tab", name="Play").click()
    assert dropdown_options(page, "Show") == ["gait", "walk"]  # no controller in this studio
    page.get_by_role("tab", name="Tune").click()
