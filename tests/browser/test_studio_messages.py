"""Messages in one style, as a person sees them: on their own tab, errors in red, never clipped, each
replacing the last; the status line keeps the design's state."""

from __future__ import annotations

NOTES = "(t) => [...document.querySelectorAll('.mantine-Notification-root')].filter(e => e.offsetParent !== null" \
        " && e.innerText.includes(t)).map(e => e.innerText)"


def message(page, element_id: str) -> dict:
    return page.evaluate("(id) => { const e = document.getElementById(id); if (!e) return null;"
                         " const r = e.getBoundingClientRect(), p = e.parentElement.getBoundingClientRect();"
                         " return {text: e.innerText, kind: e.dataset.kind, color: getComputedStyle(e).color,"
                         " clipped: e.scrollWidth > e.clientWidth + 1 || r.right > p.right + 1}; }", element_id)


def theta0_box(page):
    return page.locator(".mantine-NumberInput-input:visible").first


def test_a_refused_number_is_the_tune_tabs_red_message_and_the_status_line_stays(page, fresh):
    box = theta0_box(page)
    box.fill("5")
    box.press("Enter")
    page.wait_for_function("() => (document.getElementById('sq-tune-message') || {}).innerText"
                           "?.includes('found 5')", timeout=30_000)
    m = message(page, "sq-tune-message")
    assert m["kind"] == "error" and m["color"] == "rgb(176, 0, 32)" and not m["clipped"], m
    assert page.locator("#sq-status").inner_text().startswith("gait period")  # the design's state


def test_letters_in_a_number_box_are_refused_with_a_message(page, fresh):
    box = theta0_box(page)
    box.click()
    box.press("Control+a")
    box.press_sequentially("abc")
    box.press("Enter")
    page.wait_for_function("() => (document.getElementById('sq-tune-message') || {}).innerText"
                           "?.includes('not a number')", timeout=30_000)
    assert '"abc" is not a number' in message(page, "sq-tune-message")["text"]
    assert box.input_value() == "2.895"  # the box shows the value again, not an empty field


def test_a_second_refused_upload_replaces_the_first(page, fresh):
    page.get_by_role("tab", name="Files").click()
    for k, text in enumerate([b"{not json", b'{"schema": 1}']):
        page.locator("input[type=file]").first.set_input_files(
            files=[{"name": f"bad{k}.json", "mimeType": "application/json", "buffer": text}])
        page.wait_for_function(f"() => document.getElementById('sq-files-message')?.innerText.includes('bad{k}')",
                               timeout=30_000)
    page.wait_for_function(f"() => ({NOTES})('bad1.json').length === 1", timeout=30_000)
    page.wait_for_function(f"() => ({NOTES})('Upload refused').length === 1", timeout=30_000)
    assert message(page, "sq-files-message")["kind"] == "error"


def test_a_refused_recording_is_red_like_a_refused_gait(page, fresh):
    page.get_by_role("tab", name="Recording").click()
    page.locator("input[type=file]").nth(1).set_input_files(
        files=[{"name": "bad.csv", "mimeType": "text/csv", "buffer": b"x,y\n1,2\n"}])
    page.wait_for_function("() => document.getElementById('sq-recording-message')?.innerText"
                           ".startsWith('recording refused')", timeout=60_000)
    m = message(page, "sq-recording-message")
    assert m["kind"] == "error" and m["color"] == "rgb(176, 0, 32)", m
    page.wait_for_function(f"() => ({NOTES})('Recording refused').length === 1", timeout=30_000)
    page.wait_for_function(f"() => ({NOTES})('uploaded successfully').length === 0", timeout=30_000)
