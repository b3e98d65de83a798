"""The studio: one viser server, its state, edits and history, and the wiring of its parts.

Flow of an edit: a GUI callback (viser's thread pool, or the caller's thread when Python assigns
``handle.value``) applies the edit to :class:`~studio.state.StudioState` under its lock, which
autosaves it, and submits the new design to the fast :class:`~studio.worker.LatestWorker`; it never
computes. What the workers publish is :mod:`studio.publishing`; the Play tab is
:mod:`studio.playback`, the Files tab :mod:`studio.files`, the other tabs ``studio/*_panel.py``
(each typed against :class:`~studio.host.PanelHost`, never this module). The GUI is the server's
global GUI, so every browser tab sees the same state.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import viser

from semiquad.errors import SemiQuadError
from semiquad.model.params import DEFAULT_ROBOT
from semiquad.model.robot import Robot
from semiquad.vhc.gaitfile import SHIPPED_ROBOTS, GaitDocument, GaitFileError, file_sha256
from studio import chart_wire, controller, panels
from studio.design import Design, DesignError
from studio.files import MAX_UPLOAD, FilesTab
from studio.host import Upload
from studio.input_guard import guard_frames, guard_gui_updates
from studio.origin import format_url, guarded_server, policy_for
from studio.page import PageHooks
from studio.pipeline import FastResult, SegmentCache
from studio.publishing import ResultPublishing
from studio.state import Session, StudioState, read_session, restore_refusal
from studio.structure import StructureButtons
from studio.worker import LatestWorker

log = logging.getLogger(__name__)

__all__ = ["Studio", "Upload"]


class Studio(ResultPublishing):
    """One studio on one viser server.

    Args:
        robot: the robot (fixed for the session; n follows its file).
        doc: the gait document to start from.
        gait_path: where ``doc`` came from (None: the shipped gait), for labels and relative paths.
        robot_path: the robot file (None: the shipped SemiQuad).
        host, port: where to serve (port 0: any free port; read :attr:`port`).
        autosave: session file to autosave to (None: off).
        restore: what to do with an autosaved session that differs from ``doc``: offer it ('ask'),
            restore it ('yes') or ignore it ('no').
        coalesce: consecutive edits of one control, each within this many seconds of the previous, make
            one undo step (a drag, or a held or repeatedly pressed arrow key).
        with_controller: run the controller's slow part (off: faster tests and benchmarks).
        allowed_origins: origins besides the studio's own page that may drive it (a proxy's);
            every other cross-origin request is refused (:mod:`studio.origin`).
        q_scale: the design's starting Q multiplier (None: the document's, 1); a from-scratch design
            starts lower (``studio.__main__.STARTER_Q_SCALE``).
    """

    def __init__(self, robot: Robot, doc: GaitDocument, *, gait_path: str | Path | None = None,
                 robot_path: str | Path | None = None, host: str = "127.0.0.1", port: int = 8080,
                 autosave: Path | None = None, restore: Literal["ask", "yes", "no"] = "ask",
                 coalesce: float = 1.0, with_controller: bool = True, allowed_origins: Sequence[str] = (),
                 q_scale: float | None = None):
        self._ready = threading.Event()  # no edit is taken before the studio is built
        self.robot = robot
        self.gait_path = Path(gait_path) if gait_path is not None else None
        self.robot_path = Path(robot_path) if robot_path is not None else DEFAULT_ROBOT
        self._robot_override = robot_path is not None
        self._doc = doc
        design = Design.from_document(doc, robot)
        design = design if q_scale is None else design.with_value("Q", float(q_scale))
        self._initial = design
        robot_id = (str(self.robot_path.resolve()), file_sha256(self.robot_path))
        previous = read_session(autosave) if autosave is not None else None
        why_not = restore_refusal(previous, autosave, robot.n, robot_id)
        previous = previous if why_not is None else None  # another robot's session: never for this one
        self.state = StudioState(design, autosave=autosave, source=str(self.gait_path or "shipped gait"),
                                 coalesce=coalesce, robot=robot_id)
        self._lock = threading.RLock()  # guards what is on screen (good result, scene, charts)
        self._sync = threading.local()
        self.good: FastResult | None = None
        self._bases: dict[str, Any] = {}  # the good result's charts without the cursor
        self._segments, self._sent = SegmentCache(), {}  # reusable gait segments (a memo); charts as sent
        self.neighbours, self._nb_key, self._scene_of = None, None, None  # see ResultPublishing
        self.control: controller.ControllerResult | None = None
        self.stale = False
        self.status: tuple[str, str] = ("computing ...", "busy")
        self._notice: str | None = None  # what a load said, kept in front of the next result's line
        self.failure: str | None = None
        self.published = 0  # revision of the last published fast result (or failure)
        self.slow_published = 0
        self.timings: list[float] = []  # [s] edit to fast publish
        self._submitted_at: dict[int, float] = {}
        self._closed = threading.Event()

        # the workers exist before anything can reach the server; edits wait for _ready
        self.fast = LatestWorker(self._run_fast, name="studio-fast")
        self.slow = LatestWorker(self._run_slow, name="studio-background")
        guard_frames()  # before any page can connect
        with guarded_server(policy_for(host, allowed_origins)):
            self.server = viser.ViserServer(host=host, port=port, label="SemiQuad Studio", verbose=False)
        # Served from here on; trimesh and scipy (synthesis, walk, control) load only now (a faster first page)
        from studio.scene import RobotScene
        off = "controller disabled for this session"
        self._controller_reason = controller.unavailable_reason() if with_controller else off
        guard_gui_updates(self.server, self._on_guard_refused)
        self.page = PageHooks(self.server, MAX_UPLOAD, on_refused=lambda msg: self.files.show(msg, "error"))
        self.server.gui.configure_theme(control_width="large", show_share_button=False,
                                        titlebar_content=None, brand_color=(70, 110, 160))
        self.scene = RobotScene.build(self.server, robot.params.l)
        self._frame_camera(design)
        self._build_gui(design)
        self._submit(design, self.state.revision)
        if previous is not None and previous.design != design:
            if restore == "yes":
                self._apply(self.state.replace(previous.design), sync=True)
                self._announce(f"restored the autosaved session of {previous.when}")
            elif restore == "ask":
                self._offer_restore(previous)
        elif restore == "yes" and autosave is not None:  # say why, on the terminal and the page
            log.warning("--restore yes: nothing restored: %s", why := why_not or "the autosave equals the gait")
            self._announce(f"nothing restored: {why}")
        self._ready.set()

    # --- public API (used by the CLI, tests and benchmarks) --------------------------------------

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        return format_url(self.server.get_host(), self.port)

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Block until the fast and background work of the latest edit are published."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not self.fast.wait_idle(max(0.0, deadline - time.monotonic())):
                return False
            if not self.slow.wait_idle(max(0.0, deadline - time.monotonic())):
                return False
            if self.fast.wait_idle(0) and self.slow.wait_idle(0):
                return True
        return False

    def close(self) -> None:
        """Stop playback, the workers and the server."""
        self._closed.set()
        for part in (self.playback, self.sweep_panel, self.optimize_panel, self.recording_panel, self.walk_panel,
                     self.region_panel):
            part.close()
        self.slow.cancel()
        self.fast.close()
        self.slow.close(timeout=2.0)  # a controller design in progress has no cancellation point
        self.server.stop()

    def edit(self, key: str, value: Any) -> None:
        """Apply one edit as the GUI would (raises DesignError for a bad key or value)."""
        r = self.state.edit(key, value)
        if r is not None:
            self._apply(r, sync=True)

    def undo(self) -> None:
        r = self.state.undo()
        if r is not None:
            self._apply(r, sync=True)

    def redo(self) -> None:
        r = self.state.redo()
        if r is not None:
            self._apply(r, sync=True)

    def reset(self) -> None:
        """Back to the file's design; the scene's sweep map goes too (even when nothing had changed)."""
        self.sweep_panel.clear_scene_map()
        r = self.state.reset()
        if r is not None:
            self._apply(r, sync=True)

    def export_gait(self) -> bytes:
        """The current design as gait JSON (raises SemiQuadError when it is not a valid gait)."""
        return self.files.export_gait()

    def export_motion(self, kind: Literal["csv", "mat"]) -> bytes:
        """The last good motion as CSV or .mat (raises SemiQuadError when there is none)."""
        return self.files.export_motion(kind)

    def load_upload(self, name: str, content: bytes) -> Upload:
        """Load a gait file; refused uploads leave the state exactly as it was."""
        return self.files.load_upload(name, content)

    def load_document(self, doc: GaitDocument, name: str, *, refused: str = "load refused",
                      loaded: bool = False) -> Upload:
        """Load a gait document (an upload, an optimised step, a fitted recording, a sweep cell) as one
        undoable edit; a document the studio cannot represent leaves the state exactly as it was."""
        try:
            n = next(iter(doc.gait.sets.values())).n
            if n != self.robot.n:
                raise GaitFileError(f"{name}: the gait has {n} coordinates, the robot {self.robot.n}")
            design = Design.from_document(doc, self.robot)
        except SemiQuadError as e:  # the caller shows it on its tab; the design is unchanged
            return Upload(False, f"{refused}: {e}")
        return self.load_design(design, f"loaded {doc.gait.name or name} from {name}", loaded=loaded)

    def load_design(self, design: Design, message: str, *, loaded: bool = False) -> Upload:
        """Replace the whole design as one undoable edit (the sliders follow)."""
        self._apply(self.state.replace(design, loaded=loaded), sync=True)
        self._announce(message)
        return Upload(True, message)

    def _announce(self, message: str) -> None:
        """An info line that the next computed result keeps in front of its own (else the result,
        ~30 ms later, would replace it before anyone could read it)."""
        with self._lock:
            self._notice = message
            self._set_status(message, "info")

    def set_status(self, message: str, kind: str) -> None:
        """The status line (kind 'ok', 'busy', 'error' or 'info'); for the panels' messages."""
        self._set_status(message, kind)

    def refuse_upload(self, client: Any, title: str, message: str) -> None:
        """Turn the page's notification of the client's last upload into this refusal."""
        self.page.refuse_upload(client, title, message)

    def show_time(self, t: float) -> None:
        """Move the robot to time t [s] of the source the Play tab shows."""
        self.playback.show_time(t)

    def _snapshot(self) -> tuple[FastResult | None, controller.ControllerResult | None]:
        with self._lock:
            return self.good, self.control

    # --- GUI ---------------------------------------------------------------------------------------

    def _build_gui(self, design: Design) -> None:
        from studio.optimize_panel import OptimizePanel  # here: these import scipy (see __init__)
        from studio.playback import Playback
        from studio.recording_panel import RecordingPanel
        from studio.region_panel import RegionPanel
        from studio.sweep_panel import SweepPanel
        from studio.walk_panel import WalkPanel
        gui = self.server.gui
        self.gui_status = panels.build_status(gui)
        self.gui_history = panels.build_history(gui)
        self.gui_history.undo.on_click(lambda _e: self.undo())
        self.gui_history.redo.on_click(lambda _e: self.redo())
        self.gui_history.reset.on_click(lambda _e: self.reset())
        tabs = gui.add_tab_group()
        self._tune_tab = tabs.add_tab("Tune", viser.Icon.ADJUSTMENTS)
        ctrl_tab = tabs.add_tab("Control", viser.Icon.STEERING_WHEEL)
        play_tab = tabs.add_tab("Play", viser.Icon.PLAYER_PLAY)
        files_tab = tabs.add_tab("Files", viser.Icon.FILES)
        sweep_tab = tabs.add_tab("Sweep", viser.Icon.GRID_DOTS)
        optimize_tab = tabs.add_tab("Optimise", viser.Icon.TARGET)
        recording_tab = tabs.add_tab("Recording", viser.Icon.WAVE_SINE)
        walk_tab = tabs.add_tab("Walk", viser.Icon.WALK)
        self.structure = StructureButtons(self, self._tune_tab)  # outside the rebuilt slider folders
        with self._tune_tab:  # the tab's refusals (a number out of range, not a number), above the sliders
            self.tune_message = panels.MessageLine(gui, "sq-tune-message")
        self.gui_design = panels.build_design_controls(gui, self._tune_tab, design, self._on_edit)
        self.structure.update(design)
        with ctrl_tab:
            self.gui_ctrl = panels.build_controller(gui, design, self._on_edit)
        self.gui_ctrl.set_choice.on_update(lambda _e: self._rerun_controller())
        self.region_panel = RegionPanel(self, ctrl_tab, self.gui_ctrl.set_choice)
        with play_tab:
            self.gui_play = panels.build_playback(gui)
        with files_tab:
            self.gui_files = panels.build_files(gui)
        self.gui_plots = panels.build_plots(gui)
        self.playback = Playback(self.server, self.scene, self.gui_play, self._lock, self._snapshot,
                                 is_current=self.state.is_current, on_cursor=self.show_cursor)
        self.files = FilesTab(self, self.gui_files, robot_path=self.robot_path, robot_file=self._robot_file_label)
        self.sweep_panel = SweepPanel(self, sweep_tab)
        self.gui_play.source.on_update(  # a walk walks through the map: take it away
            lambda _e: self.sweep_panel.clear_scene_map() if self.gui_play.source.value != "gait" else None)
        self.optimize_panel = OptimizePanel(self, optimize_tab)
        self.recording_panel = RecordingPanel(self, recording_tab)
        self.walk_panel = WalkPanel(self, walk_tab, on_track=self.playback.set_track)
        reason = self._controller_reason
        note = reason or "controller: computing after each edit (background)"
        self.gui_ctrl.info.content = note
        self.gui_plots.controller_note.content = note

    def _on_guard_refused(self, message: str, handle: Any) -> None:
        """A value the page sent that no control allows: the Tune tab's message line for a design
        input (the status line keeps the design's state), the status line for any other control."""
        tune = getattr(self, "tune_message", None)
        design = getattr(self, "gui_design", None)
        if tune is not None and design is not None and any(h is handle for h in design.inputs.values()):
            tune.show(message, "error")
        else:
            self._set_status(message, "error")

    def all_inputs(self) -> dict[str, Any]:
        """Every design input handle by key (sliders, dropdowns)."""
        return {**self.gui_design.inputs, **self.gui_ctrl.inputs}

    def _on_edit(self, key: str, value: Any) -> None:
        """A GUI edit: a slider's raw value (checked: a finite number inside the slider's range) or a
        dropdown's choice; a refused edit changes nothing and puts the control back."""
        if getattr(self._sync, "active", False):
            return
        if not self._ready.is_set():
            self._set_status("edit refused: the studio is still starting", "error")
            return
        handle = self.all_inputs().get(key)
        try:
            if handle is not None and hasattr(handle, "min"):
                value = panels.slider_to_design(key, value, float(handle.min), float(handle.max))
            r = self.state.edit(key, value)
        except DesignError as e:  # the Tune tab's message; the status line keeps the design's state
            self.tune_message.show(f"edit refused: {e}", "error")
            self._sync_controls(self.state.design)
            return
        if self.tune_message.content:
            self.tune_message.show("", "info")  # an accepted edit: the last refusal no longer applies
        if r is not None:
            self._apply(r, sync=key.endswith(".until"))

    def _apply(self, r: tuple[Design, int], *, sync: bool) -> None:
        design, rev = r
        if sync:
            self._sync_controls(design)
        self.structure.update(design)
        self._update_history()
        self._show_autosave_warning()
        if hasattr(self, "sweep_panel"):  # every result on screen checks its stamp (studio.state.Stamp)
            for part in (self.sweep_panel, self.region_panel, self.walk_panel, self.walk_panel.ideal, self.playback):
                part.design_changed()
        self._submit(design, rev)

    def _rerun_controller(self) -> None:
        """Another set chosen in the Control tab: the background part again, for the result on screen."""
        with self._lock:
            good = self.good
        if good is not None and not self.stale:
            self.slow.submit(good)

    def _show_autosave_warning(self) -> None:
        """A failing autosave stays on screen, above the status line, until a write works again."""
        err = self.state.autosave_error
        w = self.gui_status.warning
        panels.assign(w, content=panels.status_html(err, "error") if err else "", visible=err is not None)

    def _submit(self, design: Design, rev: int) -> None:
        self.slow.cancel()
        self._submitted_at[rev] = time.perf_counter()
        self.fast.submit((design, rev))

    def _update_history(self) -> None:
        panels.assign(self.gui_history.undo, disabled=not self.state.can_undo())
        panels.assign(self.gui_history.redo, disabled=not self.state.can_redo())

    def _sync_controls(self, design: Design) -> None:
        """Show ``design`` in the inputs without running their callbacks as edits."""
        self._sync.active = True
        try:
            with self._lock:
                if design.structure() != self.gui_design.structure:
                    self.gui_design.container.remove()
                    self.gui_design = panels.build_design_controls(self.server.gui, self._tune_tab, design,
                                                                   self._on_edit)
                for key, h in self.all_inputs().items():
                    v = panels.to_slider(key, design.value(key))
                    if isinstance(v, float):
                        h.min = min(h.min, v)
                        h.max = max(h.max, v)
                    h.value = v
                    if key.endswith(".theta_switch"):
                        h.disabled = design.value(key.replace("theta_switch", "until")) != "theta"
        finally:
            self._sync.active = False

    def _set_status(self, message: str, kind: str) -> None:
        self.status = (message, kind)
        chart_wire.set_plain(self.gui_status.html, "content", panels.status_html(message, kind))

    def _offer_restore(self, session: Session) -> None:
        gui = self.server.gui
        folder = gui.add_folder("Restore autosaved session?", order=-10)
        with folder:
            gui.add_markdown(f"An autosaved session from {session.when} ({session.source}) differs "
                             "from the loaded file.")
            yes = gui.add_button("Restore it", icon=viser.Icon.RESTORE)
            no = gui.add_button("Discard")

        def close(_e: Any, restore: bool) -> None:
            folder.remove()
            self.gui_status.restore_folder = None
            if restore:
                self._apply(self.state.replace(session.design), sync=True)
                self._announce(f"restored the autosaved session of {session.when}")

        yes.on_click(lambda e: close(e, True))
        no.on_click(lambda e: close(e, False))
        self.gui_status.restore_folder = (folder, yes, no)

    def _frame_camera(self, design: Design) -> None:
        """The initial view framed from the robot's size: its joints at the gait's start."""
        from studio.scene import camera_view
        gait = design.to_gait()
        seg = gait.segments[0]
        start = float(seg.start_theta or 0.0)  # a gait's first segment has its start (Gait checks it)
        position, look_at = camera_view(self.robot.joint_positions(gait.sets[seg.set].q(start)))
        self.server.initial_camera.position = tuple(position)
        self.server.initial_camera.look_at = tuple(look_at)

    def _robot_file_label(self) -> str | None:
        """The robot as a downloaded gait names it, from wherever it is saved: a shipped robot by its
        content hash alone (no file), any other robot by its absolute path (and its hash)."""
        path = self.robot_path.resolve()
        if path.parent == SHIPPED_ROBOTS.resolve():
            return None
        return str(path)
