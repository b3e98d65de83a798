"""The Walk tab's robustness check: the current gait on mismatched robots under perfect tracking.

:func:`semiquad.engine.ideal_study.ideal_tracking_study` runs each step of the gait on the
robustness study's robots (masses, inertias, COMs +-spread, lengths +-spread/5) with the constraints
held exactly, a few ms per robot, on a background task with progress and cancel. The chart shows
per robot (sorted) the swing foot's height where the first and the second step's landings turned
(0: it touched down); in MuJoCo, with the shipped controller and the disturbance observer, robots
with a gap up to ~3 mm walked and robots with 4.3 mm or more fell (docs/mujoco.md, "The gait under perfect tracking").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from semiquad.progress import Cancelled
from semiquad.vhc import ideal_tracking
from studio import panels, plots
from studio.background import BackgroundTask
from studio.host import PanelHost, on_click_run
from studio.state import Stamp, stale_html

if TYPE_CHECKING:
    from viser import uplot

GAP_ABSORBED = 1e3 * ideal_tracking.GAP_ABSORBED  # [mm] the largest ideal landing gap the MuJoCo walk absorbed
LABELS = ("robot (sorted)", "first step's landing gap [mm]", "second step's [mm]",
          f"{GAP_ABSORBED:g} mm (absorbed in MuJoCo)")


def ideal_markdown(rep: dict[str, Any]) -> str:
    """The study's summary (:func:`semiquad.engine.ideal_study.ideal_tracking_study`) as markdown."""
    s = rep["settings"]
    kinds = ", ".join(f"{k} {v}" for k, v in rep["kinds"].items() if v)
    gaps = [r["landing_gaps_m"][0] for r in rep["rows"] if r["landing_gaps_m"]]
    small = sum(g <= 1e-3 * GAP_ABSORBED for g in gaps)
    worst = sorted(rep["rows"], key=lambda r: -r["worst_shortfall_rad"])[:3]
    lines = [
        f"**{rep['samples']} robots at +-{100 * s['size']:g} %** (lengths +-{20 * s['size']:g} %), the constraints "
        f"held exactly: every step switched and landed on **{sum(r['ok'] for r in rep['rows'])} of "
        f"{rep['samples']}** robots; ended by {kinds}.",
        f"First landing within {GAP_ABSORBED:g} mm of the ground on {small} of {rep['samples']} "
        f"(median gap {1e3 * rep['landing_gap_m']['median']:.1f} mm). Could stand in every double-support pose: "
        f"{round(100 * rep['standing_rate'])} %.",
        "",
        f"The {len(worst)} robots whose steps fell furthest short of their switch or landing:",
        "",
        "| seed | how it ended |",
        "| --- | --- |",
    ]
    lines += [f"| {r['seed']} | {r['kind']}: {r['reason'] or 'ok'} |" for r in worst]
    return "\n".join(lines)


def ideal_plot(rep: dict[str, Any]) -> plots.PlotData:
    """Per robot, sorted by its first landing's gap: the gap of the first and of the second step's
    landing [mm] (missing where that step never got to land), and the absorbed-gap line."""
    rows = rep["rows"]

    def gap(k: int) -> np.ndarray:
        return np.array([1e3 * r["landing_gaps_m"][k] if len(r["landing_gaps_m"]) > k else np.nan for r in rows])

    first, second = gap(0), gap(1)
    order = np.argsort(np.where(np.isfinite(first), first, np.inf), kind="stable")
    k = np.arange(1, len(rows) + 1, dtype=float)
    data = (k, first[order], second[order], np.full(len(rows), GAP_ABSORBED))
    series: tuple[uplot.Series, ...] = (
        {"label": LABELS[0]},
        {"label": LABELS[1], "stroke": plots.PALETTE[0], "width": 0, "points": {"show": True, "size": 6}},
        {"label": LABELS[2], "stroke": plots.PALETTE[1], "width": 0, "points": {"show": True, "size": 5}},
        {"label": LABELS[3], "stroke": plots.PALETTE[2], "width": 1, "dash": (5, 4)},
    )
    return plots.PlotData(data, series)


class IdealPanel:
    """The check's handles and logic (module docstring); built inside the Walk tab."""

    def __init__(self, studio: PanelHost, gui: viser.GuiApi):
        self.studio = studio
        self.study: Callable[..., dict[str, Any]] | None = None  # the library's study, imported on first use
        # (tests may swap in a stand-in)
        self.report: dict[str, Any] | None = None
        self.stamp: Stamp | None = None  # the design the report on the tab was computed for
        self.refusal: str | None = None  # why this robot cannot be checked (set by the Walk tab)
        gui.add_markdown("**Mismatched robots, constraints held exactly.** Does the gait itself survive model "
                         "error? Each step on robots whose masses, inertias and COMs differ by up to the spread "
                         "(lengths a fifth of it), with perfect tracking: where the plant's own reduced dynamics "
                         "switch and land (a few ms per robot).")
        self.spread = gui.add_slider("spread [%]", min=0.5, max=20.0, step=0.5, initial_value=10.0)
        self.robots = gui.add_slider("robots", min=5, max=100, step=5, initial_value=50)
        self.start = gui.add_button("Check robots", icon=viser.Icon.CHECKLIST)
        self.stop = gui.add_button("Cancel check", icon=viser.Icon.PLAYER_STOP, disabled=True)
        self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.marker = gui.add_html("", visible=False)  # the check below is an older design's
        self.info = gui.add_markdown("no check yet")
        self.chart = panels.add_chart(gui, plots.empty_plot(LABELS), title="per robot: landing gap (0: touched down)",
                                      axis_titles=("robot", "gap [mm]"), aspect=1.6)
        self.chart.visible = False  # no empty chart before the first check
        self.task = BackgroundTask("ideal", on_progress=self._on_progress, on_done=self._on_done,
                                   on_error=self._on_error)
        self.start.on_click(on_click_run(self.start_check))
        self.stop.on_click(lambda _e: self.task.cancel())

    def start_check(self) -> bool:
        if self.refusal is not None:
            self.info.content = f"check refused: {self.refusal}"
            return False
        good = self.studio.good
        if good is None or self.studio.stale:
            self.info.content = "check refused: the current design has no computed gait"
            return False
        robot, nominal = self.studio.robot, good.gait
        stamp = Stamp(good.revision, good.design)
        n, size = int(self.robots.value), 0.01 * float(self.spread.value)

        def job(progress, cancel):
            if self.study is None:
                from semiquad.engine.ideal_study import ideal_tracking_study

                self.study = ideal_tracking_study
            try:
                return self.study(n, size=size, robot=robot, nominal=nominal, progress=progress,
                                  cancel=cancel), stamp
            except Cancelled:
                return None

        self.progress.value, self.progress.visible = 0.0, True  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.stop.disabled = False
        self.info.content = f"checking {n} robots ..."
        self.task.start(job)
        return True

    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.value = 100.0 * fraction  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.info.content = f"checking: {message} ..."

    def _on_done(self, out: tuple[dict[str, Any], Stamp] | None, cancelled: bool) -> None:
        with self.studio.server.atomic():
            self.progress.visible = False
            self.stop.disabled = True
            if out is None:
                self.info.content = "check cancelled" + ("; the last check is kept" if self.report else "")
                return
            rep, self.stamp = out
            self.report = rep
            self.info.content = ideal_markdown(rep)
            panels.set_chart(self.chart, ideal_plot(rep))
            self.design_changed()

    def design_changed(self) -> None:
        """The report on the tab is shown as current only while it is the current design's; else it is
        marked and its chart hidden (see :class:`studio.state.Stamp`)."""
        has = self.report is not None
        current = has and self.studio.state.is_current(self.stamp)
        with self.studio.server.atomic():
            marker = stale_html("this check was", "check robots") if has and not current else ""
            panels.assign(self.marker, content=marker, visible=bool(marker))
            panels.assign(self.chart, visible=current)

    def _on_error(self, message: str) -> None:
        self.progress.visible = False
        self.stop.disabled = True
        self.info.content = f"check diagnosis: {message}"

    def close(self) -> None:
        self.task.close()
