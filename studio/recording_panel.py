"""The Recording tab: upload a recorded motion, see its reparameterisation, load the fit as a gait.

An upload (CSV or NPZ, at most 1 MB; see :mod:`semiquad.synthesis.recording` for the columns) is parsed and
reparameterised (:func:`semiquad.synthesis.reparam.reparameterize`: split at rest, phase, polynomial fit,
reduced dynamics integrated from the recording's start) on a background task. The tab shows the
fit errors per segment and joint and a chart of the recorded q against the reduced dynamics'. A
refused file (too large, unreadable, the line and column at fault, no monotone phase) shows the
reason and leaves the studio's state and the last fit as they were. "Load" opens the fitted
constraints as a gait: they are polynomial sets (phase 'general'), which the studio shows read-only
in the Tune tab (no sliders).
"""

from __future__ import annotations

from pathlib import PurePath
from typing import Any

import numpy as np
import viser

from semiquad.synthesis import recording, reparam
from semiquad.vhc.gaitfile import GaitDocument
from studio import panels, plots
from studio.background import BackgroundTask
from studio.host import PanelHost, on_click_run

MAX_RECORDING = 1_000_000  # [bytes]


def errors_markdown(rp: reparam.Reparameterization) -> str:
    """Fit errors (RMS / max per joint) and the reduced dynamics' error, one table per segment."""
    rec = rp.recording
    out = [f"**{rec.source}**: {len(rec.t)} samples over {rec.duration:.3f} s ({rec.model} model"
           + (f"; {', '.join(rec.derived)} differentiated" if rec.derived else "") + f"); order {rp.order}, "
           f"weights q/dq/ddq = {'/'.join(f'{w:g}' for w in rp.weights)}"]
    for k, s in enumerate(rp.segments):
        e, c = s.errors, s.comparison
        out.append(f"\n**segment {k + 1}** (samples {s.start}-{s.stop - 1})"
                   + (f", reduced dynamics covered {100 * c.covered:.0f} %" if c is not None else "")
                   + (f" ({c.message})" if c is not None and c.message else ""))
        out.append("\nThe fit's error against the recording per joint (q [rad], dq [rad/s], ddq [rad/s^2]) and "
                   "the reduced dynamics' largest q error [rad]:")
        out.append("\n| joint | q rms | q max | dq rms | ddq rms | reduced q max |\n|---|---|---|---|---|---|")
        for j in range(len(e.q_rms)):
            red = f"{c.q_max[j]:.2e}" if c is not None else "-"
            out.append(f"| q{j + 1} | {e.q_rms[j]:.2e} | {e.q_max[j]:.2e} | {e.dq_rms[j]:.2e} | "
                       f"{e.ddq_rms[j]:.2e} | {red} |")
    return "\n".join(out)


class RecordingPanel:
    """The Recording tab's handles and logic (see the module docstring)."""

    def __init__(self, studio: PanelHost, tab: Any):
        self.studio = studio
        self.fit: reparam.Reparameterization | None = None
        self._client: Any = None  # the page of the last upload (its refusal replaces its notification)
        gui = studio.server.gui
        with tab:
            gui.add_markdown("Upload a recorded motion (CSV or NPZ, at most 1 MB) to reparameterise it "
                             "(thesis section 3) and compare the reduced dynamics with it (section 7.1).")
            self.order = gui.add_slider("polynomial order", min=2, max=12, step=1, initial_value=9)
            self.accel = gui.add_checkbox("fit the acceleration rows (eq. 34)", True)
            self.upload = gui.add_upload_button("Upload recording (.csv, .npz)", icon=viser.Icon.UPLOAD,
                                                mime_type=".csv,.npz")
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.info = panels.MessageLine(gui, "sq-recording-message", "no recording yet")
            pd = plots.empty_plot(("t [s]", "q recorded", "q reduced"))
            self.chart = panels.add_chart(gui, pd, title="recorded (solid) vs reduced dynamics (dashed)",
                                          axis_titles=("t [s]", "joint angle q [rad]"), aspect=1.4)
            self.errors = gui.add_markdown("")
            self.load = gui.add_button("Load the fit as a gait", icon=viser.Icon.DOWNLOAD, disabled=True)
            gui.add_markdown("The fitted sets are polynomials of theta: the Tune tab shows them read-only "
                             "(no sliders).")
        self.task = BackgroundTask("recording", on_progress=self._on_progress, on_done=self._on_done,
                                   on_error=self._on_error)
        self.upload.on_upload(self._on_upload)
        self.load.on_click(on_click_run(self.load_fit))

    def _on_upload(self, event: Any) -> None:
        f = self.upload.value
        self._client = event.client
        ok, message = self.submit(f.name, f.content)
        if not ok:
            self.studio.refuse_upload(event.client, "Recording refused", message)

    def submit(self, name: str, content: bytes) -> tuple[bool, str]:
        """Start reading and fitting a recording; (False, reason) for a file refused at once."""
        suffix = PurePath(name).suffix.lower()
        if len(content) > MAX_RECORDING:
            return self._refuse(f"{name} is {len(content)} bytes, over the 1 MB limit")
        if suffix not in (".csv", ".npz"):
            return self._refuse(f"{name}: expected a .csv or .npz recording")
        robot, order = self.studio.robot, int(self.order.value)
        weights = (1.0, 1.0, 1.0) if self.accel.value else (1.0, 1.0, 0.0)

        def job(progress, cancel):
            progress(0.1, "reading")
            if suffix == ".csv":
                try:
                    text = content.decode("utf-8")
                except UnicodeDecodeError as e:
                    raise recording.RecordingError(f"{name}: not UTF-8 text (byte {e.start})") from None
                rec = recording.parse_csv(text, source=name)
            else:
                rec = recording.parse_npz(content, source=name)
            progress(0.3, "reparameterising")
            return reparam.reparameterize(robot, rec, order=order, weights=weights)

        self.progress.value, self.progress.visible = 10.0, True  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.info.content = f"reading {name} ..."
        self.task.start(job)
        return True, f"reading {name}"

    def _refuse(self, reason: str) -> tuple[bool, str]:
        msg = f"recording refused: {reason}"
        self.info.show(msg, "error")
        return False, msg

    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.value = 100.0 * fraction  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.info.content = f"{message} ..."

    def _on_done(self, rp: reparam.Reparameterization, cancelled: bool) -> None:
        rec = rp.recording
        compared = [(s.comparison.t, s.comparison.q) for s in rp.segments if s.comparison is not None]
        pd = plots.recording_vs_reduced(rec.t, rec.q, compared)
        self.fit = rp
        with self.studio.server.atomic():
            self.progress.visible = False
            panels.set_chart(self.chart, pd)
            self.errors.content = errors_markdown(rp)
            worst = max((float(np.max(s.comparison.q_max)) for s in rp.segments if s.comparison is not None),
                        default=float("nan"))
            self.info.content = (f"{rec.source}: {len(rp.segments)} segment(s) fitted; reduced dynamics within "
                                 f"{worst:.2e} rad of the recording")
            self.load.disabled = False

    def _on_error(self, message: str) -> None:
        self.progress.visible = False
        _, msg = self._refuse(message)
        if self._client is not None:  # the page said "uploaded": one notification, the refusal
            self.studio.refuse_upload(self._client, "Recording refused", msg)

    def load_fit(self) -> bool:
        """Load the fitted constraints as a gait (one undoable edit)."""
        if self.fit is None:
            self.info.show("recording: no fit to load", "error")
            return False
        doc = GaitDocument(self.fit.to_gait(), None, None)
        res = self.studio.load_document(doc, self.fit.recording.source, refused="fitted gait refused")
        if not res.ok:
            self.info.show(res.message, "error")
        return res.ok

    def close(self) -> None:
        self.task.close()
