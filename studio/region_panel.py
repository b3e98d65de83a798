"""The Control tab's region of attraction (thesis section 6, "with the exception of disturbances to the
first link"): per coordinate q1..qn, dq1..dqn and sign, the largest offset from the chosen set's rest
point that returns to its orbit, for the transverse controller and for PD.

:func:`studio.controller.run_region` runs on a background task (a bisection of batched closed-loop
runs: tens of seconds to minutes), with progress and cancel; the result is a table on the tab, kept
with the set and weights it was computed for.
"""

from __future__ import annotations

from typing import Any

import viser

from studio import controller
from studio.background import BackgroundTask
from studio.host import PanelHost, on_click_run


class RegionPanel:
    """The button, progress bar and result table (module docstring); ``set_choice``: the tab's set dropdown."""

    def __init__(self, studio: PanelHost, tab: Any, set_choice: Any):
        self.studio, self.set_choice = studio, set_choice
        self.markdown = ""  # the last table computed (tests)
        self.bisections = 3  # resolution 1.5 / 2^3 (tests may ask for fewer)
        gui = studio.server.gui
        with tab:
            folder = gui.add_folder("Region of attraction", expand_by_default=False)
        with folder:
            gui.add_markdown("Largest offset of each coordinate alone, of either sign, from the set's rest point "
                             "that converges (distance to the orbit < 1e-2 after 4 periods); 3 bisections up to "
                             "1.5 rad or rad/s. Measured: C1 about 40 s, C2 about 2.5 min (both controllers, "
                             "on a shared 2-core machine).")
            self.start = gui.add_button("Compute region of attraction", icon=viser.Icon.TARGET)
            self.stop = gui.add_button("Cancel", icon=viser.Icon.PLAYER_STOP, disabled=True)
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.info = gui.add_markdown("not computed yet")
        self.task = BackgroundTask("region", on_progress=self._on_progress, on_done=self._on_done,
                                   on_error=self._on_error)
        self.start.on_click(on_click_run(self.compute))
        self.stop.on_click(lambda _e: self.task.cancel())

    def compute(self) -> bool:
        """Start the computation for the design on screen (refused when it has no computed gait)."""
        good = self.studio.good
        if good is None or self.studio.stale:
            self.info.content = "refused: the current design has no computed gait"
            return False
        gait, d, rev = good.gait, good.design, good.revision
        names = controller.set_names(gait)
        name = self.set_choice.value if self.set_choice.value in names else names[0]
        bisections = self.bisections

        def job(progress, cancel):
            from semiquad.progress import Cancelled

            try:
                table = controller.run_region(gait, Q=d.Q, R=d.R, set_name=name, bisections=bisections,
                                              progress=progress, cancel=cancel)
            except Cancelled:
                return None
            return name, d.Q, d.R, rev, table

        self.progress.value, self.progress.visible = 0.0, True  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.stop.disabled = False
        self.info.content = f"computing the region of attraction of {name} ..."
        self.task.start(job)
        return True

    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.value = 100.0 * fraction  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.info.content = f"region of attraction: {message} ..."

    def design_changed(self) -> None:
        """A newer design is on screen: the table on the tab is marked as the older design's."""
        if self.markdown and not self.task.running and not self.info.content.startswith("(older design)"):
            self.info.content = f"(older design: compute again for the current one)\n\n{self.markdown}"

    def _on_done(self, out: tuple[str, float, float, int, str] | None, cancelled: bool) -> None:
        with self.studio.server.atomic():
            self.progress.visible = False
            self.stop.disabled = True
            if out is None:
                self.info.content = "cancelled" + ("; the last table is kept below" if self.markdown else "")
                if self.markdown:
                    self.info.content += "\n\n" + self.markdown
                return
            name, Q, R, rev, table = out
            self.markdown = f"**{name}**, Q = {Q:.3g}, R = {R:.3g} x default (design revision {rev})\n\n{table}"
            self.info.content = self.markdown
            good = self.studio.good
            if good is None or good.revision != rev:
                self.design_changed()

    def _on_error(self, message: str) -> None:
        self.progress.visible = False
        self.stop.disabled = True
        self.info.content = f"region of attraction diagnosis: {message}"

    def close(self) -> None:
        self.task.close()
