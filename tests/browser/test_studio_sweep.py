"""The Sweep tab's verdict of a cell is the Checks tab's verdict of the design the cell loads."""

from __future__ import annotations

import re

import numpy as np
from studio_page import wait_for


def cell_verdict(page, i: int, j: int) -> bool:
    """The verdict the page states for cell (i, j): True feasible, False infeasible."""
    text = page.locator("body").inner_text()
    m = re.search(rf"cell \({i}, {j}\):[^\n]*\(((?:in)?feasible)[^\n]*", text)
    assert m, f"cell ({i}, {j}) states no verdict"
    return m.group(1) == "feasible"


def checks_failed(page, fresh) -> int:
    page.get_by_role("tab", name="Checks").click()
    page.wait_for_function("(n) => { const f = document.querySelector('#sq-feasibility');"
                           " return f && f.innerText.includes(n + ' failed'); }",
                           arg=len(fresh.good.gait.report.failures), timeout=60_000)
    m = re.search(r"(\d+) passed, (\d+) failed", page.locator("#sq-feasibility").inner_text())
    assert m
    return int(m.group(2))


def test_a_cell_called_feasible_loads_a_design_whose_checks_pass(page, fresh):
    sp = fresh.sweep_panel
    page.get_by_role("tab", name="Sweep").click()
    page.get_by_role("button", name="Run sweep").click()  # defaults: C1, theta0 x thetap, 7 x 7
    wait_for(lambda: sp.run is not None and not sp.task.running, 180)
    page.wait_for_function("() => document.body.innerText.includes('judged as the whole gait')", timeout=60_000)
    feasible = np.flatnonzero(sp.run.table.feasible)
    cells = [(4, 5)]  # C1's swing from rest passes here, the whole gait fails 6 checks
    if len(feasible):
        _, _, _, idx = sp.slice()
        j, i = np.argwhere(idx == feasible[0])[0]
        cells.append((int(i), int(j)))
    for i, j in cells:
        page.get_by_role("tab", name="Sweep").click()
        sp.cell_x.value, sp.cell_y.value = i, j
        page.wait_for_function(f"() => document.body.innerText.includes('cell ({i}, {j}):')", timeout=30_000)
        said = cell_verdict(page, i, j)
        page.get_by_role("button", name="Load this cell's design").click()
        wait_for(lambda: fresh.published == fresh.state.revision and fresh.good is not None
                 and fresh.good.revision == fresh.state.revision, 60)
        assert fresh.wait_idle(120)
        assert (checks_failed(page, fresh) == 0) == said, (i, j)
        page.get_by_role("tab", name="Reduced").click()
    page.get_by_role("tab", name="Tune").click()


def test_cancel_stops_a_large_sweep_where_it_is(page, fresh):
    sp = fresh.sweep_panel
    sp.points.value = 25  # 625 designs
    page.get_by_role("tab", name="Sweep").click()
    page.get_by_role("button", name="Run sweep").click()
    page.wait_for_function("() => /sweeping: ([1-9]\\d*)\\/625/.test(document.body.innerText)", timeout=120_000)
    page.get_by_role("button", name="Cancel", exact=True).click()
    at = round(sp.progress.value * 625 / 100)  # designs finished when the click reached the studio
    wait_for(lambda: not sp.task.running, 120)
    page.wait_for_function("() => document.body.innerText.includes('cancelled: ')", timeout=60_000)
    done = int(re.search(r"cancelled: (\d+)/625", page.locator("body").inner_text()).group(1))
    print(f"sweep cancel: clicked at {at}/625, stopped at {done}/625")
    # only the chunks in flight finish: per worker one running and one queued (4 designs each, ~0.1 s)
    assert at <= done <= at + 2 * sp.workers * 4 and done < 625
    sp.points.value = 7
    page.get_by_role("tab", name="Tune").click()
