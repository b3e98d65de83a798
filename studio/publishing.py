"""Publishing the studio's results: the fast worker's plots, checks and robot, the background's rest.

The fast worker runs :func:`~studio.pipeline.compute_fast` and publishes plots, checks and status in
one ``server.atomic()`` block, sent at once, then hands the result to the background worker, which
poses the robot and draws the gait's overlays first (:data:`SCENE_DELAY` later), then computes the
neighbouring orbits and the controller, reports progress and publishes only if no newer edit came.
The scene goes in a message batch of its own because viser's page applies a batch of GUI messages
as soon as it arrives but holds a batch with any scene message for its next WebGL frame, and with
software WebGL (no GPU) a frame takes 30-80 ms. A failure keeps the last good results on screen,
marked stale, with the diagnosis in the status line.
:class:`ResultPublishing` holds these worker methods; :class:`~studio.app.Studio` provides the
attributes it declares.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from semiquad.errors import SemiQuadError
from semiquad.model.robot import Robot
from semiquad.progress import Cancelled
from studio import chart_wire, controller, hints, panels, plot_extras, plots
from studio.design import Design
from studio.pipeline import FastResult, SegmentCache, compute_fast, compute_neighbours, neighbour_key
from studio.state import StudioState
from studio.worker import LatestWorker, Token

if TYPE_CHECKING:
    from studio.playback import Playback
    from studio.scene import RobotScene

log = logging.getLogger(__name__)
TIME_CHARTS = ("forces", "friction", "torques", "swing")  # charts against the gait's time: the 'now' line
CONTROLLER_DEBOUNCE = 0.4  # [s] of no newer edit before the controller's slow part starts
SCENE_DELAY = 0.004  # [s] between the charts' batch and the scene's: viser's event loop sends the former


class ResultPublishing:
    """The fast and background workers' jobs and what they publish (see the module docstring)."""

    robot: Robot
    server: viser.ViserServer
    state: StudioState
    scene: RobotScene
    playback: Playback
    slow: LatestWorker
    gui_plots: panels.PlotsPanel
    gui_status: panels.StatusPanel
    gui_ctrl: panels.ControllerPanel
    good: FastResult | None
    neighbours: dict[str, Any] | None
    control: controller.ControllerResult | None
    stale: bool
    failure: str | None
    status: tuple[str, str]
    published: int
    slow_published: int
    timings: list[float]
    _lock: threading.RLock
    _notice: str | None
    _submitted_at: dict[int, float]
    _closed: threading.Event
    _controller_reason: str | None
    _bases: dict[str, plots.PlotData]  # the good result's charts without the cursor
    _segments: SegmentCache  # the fast worker's reusable gait segments
    _sent: dict[str, plots.PlotData]  # what each chart in the page shows (cursor included)
    _nb_key: tuple | None  # what the neighbouring orbits on screen were computed for
    _scene_of: FastResult | None  # the result the robot and the gait's overlays show

    def _set_status(self, message: str, kind: str) -> None:
        raise NotImplementedError

    def _run_fast(self, job: tuple[Design, int], token: Token) -> None:
        design, rev = job
        hint = None
        try:
            fast = compute_fast(self.robot, design, rev, cache=self._segments)
            failures = fast.gait.report.failures
            if rev == 0 and failures:  # the design's first line: which slider helps (studio.hints)
                hint = f"{hints.failure_line(failures[0])}; " + (
                    hints.check_hint(self.robot, design, failures[0]) or "no slider alone helps")
        except SemiQuadError as e:
            if token.current():
                self._publish_failure(str(e), rev)
            return
        except (OverflowError, FloatingPointError, ZeroDivisionError) as e:  # a design past float range
            log.info("fast recompute of revision %d: %r", rev, e)
            if token.current():
                self._publish_failure(f"the design's motion leaves the range of floating point ({e})", rev)
            return
        if token.current():
            self._publish_fast(fast, token, hint)

    def _publish_fast(self, fast: FastResult, token: Token, hint: str | None = None) -> None:
        with self._lock:
            if not token.current():
                return
            key = neighbour_key(fast)
            nb = self.neighbours if self.neighbours is not None and key == self._nb_key else None
            self.good, self.neighbours, self.control = fast, nb, None
            if self._controller_reason is None:  # the last controller is an older design's: not shown
                self._controller_absent("Floquet multipliers: computing for the current design (background) ...")
            self._nb_key = key if nb is not None else None
            self.stale, self.failure = False, None
            res = fast.gait
            self._bases = {"portrait": plots.portrait(fast, nb), **plots.time_plots(fast)}
            with self.server.atomic():
                self._show_charts(self.playback.gait_time())
                chart_wire.set_plain(self.gui_plots.feasibility, "content",
                                     panels.feasibility_html(list(res.report.checks), stale=False))
                self.playback.fit_time_slider()
                n_bad = len(res.report.failures)
                notice, self._notice = self._notice, None
                self._set_status(
                    (f"{notice}; " if notice else "")
                    + f"gait period {res.period:.3f} s, step {panels.signed(res.step_lengths[0] * 100, 1)} cm; "
                    + (f"{n_bad} check(s) failed: {', '.join(c.name for c in res.report.failures)}"
                       if n_bad else "all checks pass")
                    + f" ({1e3 * fast.elapsed:.0f} ms)" + (f"\n{hint}" if hint else ""),
                    "ok" if not n_bad else "info")
                panels.assign(self.gui_status.progress, value=5.0, visible=True)
            self._offer_sets(fast)
            self.published = fast.revision
            t0 = self._submitted_at.pop(fast.revision, None)
            if t0 is not None:
                self.timings.append(time.perf_counter() - t0)
        self.server.flush()  # send now rather than at the end of viser's message window
        self.slow.submit(fast)  # the robot and the overlays next, in a batch of their own

    def _publish_scene(self, fast: FastResult) -> None:
        """The robot at the playback time and the gait's overlays of ``fast`` (lock held)."""
        self._scene_of = fast
        with self.server.atomic():
            self.scene.set_gait_overlays(fast.gait)
            self.playback.pose(min(self.playback.t, fast.gait.period))
        self.server.flush()

    def _publish_failure(self, message: str, rev: int) -> None:
        with self._lock:
            self.stale = self.good is not None
            self.failure = message
            with self.server.atomic():
                suffix = "; showing the last good results (stale)" if self.stale else ""
                notice, self._notice = self._notice, None
                self._set_status((f"{notice}; " if notice else "") + f"diagnosis: {message}{suffix}", "error")
                if self.good is not None:
                    self.gui_plots.feasibility.content = panels.feasibility_html(
                        list(self.good.gait.report.checks), stale=True)
                self.gui_status.progress.visible = False
                self._busy("")
                if self._controller_reason is None:
                    self._controller_absent("Floquet multipliers: none (the current design has no computed gait)")
                if self.good is not None and self._scene_of is not self.good:  # its scene was skipped
                    self._publish_scene(self.good)
            self.published = rev
            self._submitted_at.pop(rev, None)

    def _busy(self, what: str) -> None:
        """The label beside the progress bar (empty: hidden)."""
        b = self.gui_status.busy
        if b is None:
            return
        b.content = panels.status_html(what, "busy", element_id="sq-busy") if what else ""
        b.visible = bool(what)

    def show_cursor(self, t: float | None) -> None:
        """Move the charts' 'now' cursor to gait time t [s] (None: hide it), e.g. during playback."""
        with self._lock:
            if self.good is None:
                return
            with self.server.atomic():
                self._show_charts(t, t_only=True)  # the charts against theta do not change
        self.server.flush()

    def _show_charts(self, t: float | None, only: str | None = None, t_only: bool = False) -> None:
        """The charts of the good result with the cursor at gait time t (lock held)."""
        good = self.good
        for name, pd in self._bases.items():
            if (only is not None and name != only) or (t_only and name not in TIME_CHARTS + ("portrait",)):
                continue
            if name == "portrait":
                at = plot_extras.portrait_point(good, t) if good is not None and t is not None else None
                self._set_chart(name, plot_extras.with_marker(pd, *(at or (None, None))))
                legend = plot_extras.legend_html(pd)
                if self.gui_plots.portrait_legend.content != legend:
                    chart_wire.set_plain(self.gui_plots.portrait_legend, "content", legend)
            elif name in TIME_CHARTS:
                self._set_chart(name, plot_extras.with_cursor(pd, t))
            else:  # against theta: no time cursor
                self._set_chart(name, plot_extras.fixed(pd))

    def _set_chart(self, name: str, pd: plots.PlotData) -> None:
        """Send a chart's update, unless the page already shows exactly that (lock held)."""
        last = self._sent.get(name)
        if last is not None and plots.same_plot(last, pd):
            return
        panels.set_chart(self.gui_plots.charts[name], pd)
        self._sent[name] = pd

    def _run_slow(self, fast: FastResult, token: Token) -> None:
        def current() -> bool:
            return token.current() and self.state.revision == fast.revision and self.good is fast

        def progress(p: float, what: str | None = None) -> None:
            if current():
                self.gui_status.progress.value = float(np.clip(p, 0, 100))
                if what is not None:
                    self._busy(what)

        if self._closed.wait(SCENE_DELAY):
            return
        with self._lock:
            if not current():
                return
            self._publish_scene(fast)
            have = self.neighbours is not None and self.good is fast  # the same orbits as before the edit
        if not have:
            self._busy("background: neighbouring orbits for the phase portrait ...")
            try:
                nb = compute_neighbours(self.robot, fast, cancel=token.cancel)
            except SemiQuadError as e:
                log.info("neighbouring orbits: %s", e)
                nb = {}
            with self._lock:
                if not current():
                    return
                self.neighbours, self._nb_key = nb, neighbour_key(fast)
                self._bases["portrait"] = plots.portrait(fast, nb)
                self._show_charts(self.playback.gait_time(), only="portrait")
        reason = self._controller_reason
        progress(35.0, None if reason is None else "")
        ctrl = None
        # Debounce: the controller's design has no cancellation point and would compete for the GIL
        # with the next edits of a slider drag; start it only once the edits pause.
        if reason is None and (self._closed.wait(CONTROLLER_DEBOUNCE) or not current()):
            return
        if reason is None:
            d = fast.design
            what = (f"background: designing the controller (transverse linearization, periodic Riccati; "
                    f"Q = {d.Q:.3g}, R = {d.R:.3g} x default), then its closed-loop run; a few seconds")
            progress(36.0, what)
            try:
                ctrl = controller.run_controller(
                    self.robot, fast.gait, Q=d.Q, R=d.R, perturbation=d.perturbation, cancel=token.cancel,
                    set_name=self._chosen_set(fast),
                    progress=lambda f, msg: progress(35.0 + 65.0 * f, f"{what} ({msg})"))
            except Cancelled:  # superseded by a newer edit (before the SemiQuadError it derives from)
                return
            except SemiQuadError as e:
                with self._lock:
                    if current():
                        self.gui_plots.controller_note.content = f"controller diagnosis: {e}"
                        self.gui_ctrl.info.content = f"controller diagnosis: {e}"
                        self._controller_absent("Floquet multipliers: none (no controller for this design)")
                        self._set_status(f"{self.status[0]}; controller: {e}", "error")
        with self._lock:
            if not current():
                return
            if ctrl is not None:
                self.control = ctrl
                self._set_chart("convergence", plot_extras.convergence(ctrl.t, ctrl.xperp_norm, ctrl.I, ctrl.y_norm))
                panels.assign(self.gui_plots.charts["convergence"], visible=True)
                self.gui_plots.multipliers.content = multipliers_markdown(ctrl.multipliers)
                note = (f"controller on {ctrl.set_name}'s orbit: Q = {fast.design.Q:.3g} x default, "
                        f"R = {fast.design.R:.3g} x default; closed-loop run {ctrl.duration:.2f} s ({ctrl.status})")
                self.gui_plots.controller_note.content = note
                self.gui_ctrl.info.content = note
                self.playback.offer()  # the closed loop of the current design
                self.playback.fit_time_slider()  # the closed-loop run's length when it is shown
            self.gui_status.progress.value = 100.0
            self.gui_status.progress.visible = False
            self._busy("")
            self.slow_published = fast.revision


    def _controller_absent(self, verdict: str) -> None:
        """No controller of the current design (yet): its verdict says so, the older convergence chart is
        hidden and the Play tab stops offering the older closed loop (lock held)."""
        chart_wire.set_plain(self.gui_plots.multipliers, "content", verdict) \
            if self.gui_plots.multipliers.content != verdict else None
        panels.assign(self.gui_plots.charts["convergence"], visible=False)
        self.playback.offer()

    def _offer_sets(self, fast: FastResult) -> None:
        """The Control tab's set choice lists the gait's sets (mirrored ones included), keeping the choice."""
        choice = self.gui_ctrl.set_choice
        names = tuple(controller.set_names(fast.gait))
        if choice is None or not names or tuple(choice.options) == names:
            return
        keep = choice.value if choice.value in names else names[0]
        choice.options = names
        choice.value = keep

    def _chosen_set(self, fast: FastResult) -> str | None:
        choice = self.gui_ctrl.set_choice
        names = controller.set_names(fast.gait)
        return choice.value if choice is not None and choice.value in names else None


def multipliers_markdown(mult: np.ndarray) -> str:
    """Floquet multipliers as a markdown table with their moduli."""
    rows = "\n".join(f"| {k + 1} | {m.real:+.4f} {m.imag:+.4f}j | {abs(m):.4f} |" for k, m in enumerate(mult))
    worst = max((abs(m) for m in mult), default=float("nan"))
    verdict = "stable (all inside the unit circle)" if worst < 1 else "NOT stable"
    return f"**Floquet multipliers**: {verdict}\n\n| # | multiplier | modulus |\n|---|---|---|\n{rows}"
