"""The Play tab: the robot at a time of the gait, of the closed-loop run or of a walk, and the player.

One thread advances the time at :data:`FPS` while "playing" is on; moving the time slider (by hand
or by the player) poses the robot. The sources: the gait (with its overlays: centre of mass, stance
force, friction cone), the closed-loop run of the Control tab, the walk of the Walk tab (a
:class:`~studio.tracks.WalkTrack` handed over by :meth:`Playback.set_track`). Every source keeps the
overlays (centre of mass, stance force and friction cone) at the current stance foot, and with
"camera follows" on, each browser's camera is moved along with the robot's centre of mass.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import viser

from studio.controller import ControllerResult
from studio.panels import PlaybackPanel, status_html
from studio.pipeline import FastResult
from studio.scene import RobotScene, pose_at
from studio.state import Stamp
from studio.tracks import WalkTrack, make_track

log = logging.getLogger(__name__)
FPS = 30.0
CURSOR_RATE = 8.0  # [1/s] chart cursor updates while playing (each sends every chart)
Snapshot = Callable[[], "tuple[FastResult | None, ControllerResult | None]"]


class Playback:
    """Posing and playing; ``snapshot()`` gives the current (good result, controller result)."""

    def __init__(self, server: viser.ViserServer, scene: RobotScene, gui: PlaybackPanel, lock: threading.RLock,
                 snapshot: Snapshot, *, is_current: Callable[[Stamp | None], bool] = lambda _s: True,
                 on_cursor: Callable[[float | None], None] = lambda _t: None):
        self.server, self.scene, self.gui, self._lock = server, scene, gui, lock
        self._snapshot = snapshot
        self._on_cursor = on_cursor  # the charts' 'now' cursor follows the gait time
        self._cursor_sent = 0.0
        self._cl: tuple[ControllerResult, WalkTrack] | None = None
        self._com_x: float | None = None  # the COM's x at the last pose [m] (camera following)
        self.track: WalkTrack | None = None
        self.track_stamp: Stamp | None = None  # the design the walk was walked for
        self._is_current = is_current
        self.t = 0.0
        self._closed = threading.Event()
        gui.time.on_update(lambda _e: self.show_time(gui.time.value))
        gui.playing.on_update(lambda _e: setattr(gui.time, "disabled", bool(gui.playing.value)))
        gui.source.on_update(lambda _e: self._on_source())
        self.offer()  # no walk yet: not offered
        self._thread = threading.Thread(target=self._loop, name="studio-playback", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._closed.set()

    def gait_time(self) -> float | None:
        """The time [s] of the gait shown (None when the source is not the gait)."""
        return self.t if self.gui.source.value == "gait" else None

    def _cursor(self) -> None:
        """The charts' cursor, at most :data:`CURSOR_RATE` times a second while playing."""
        now = time.monotonic()
        if self.gui.playing.value and now - self._cursor_sent < 1.0 / CURSOR_RATE:
            return
        self._cursor_sent = now
        self._on_cursor(self.gait_time())

    def show_time(self, t: float) -> None:
        """Pose the robot at time t [s] of the source shown (and move the charts' cursor)."""
        self.pose(t)
        self._cursor()

    def pose(self, t: float) -> None:
        """Pose the robot at time t [s] of the source shown (the charts untouched)."""
        with self._lock:
            self.t = float(t)
            good, ctrl = self._snapshot()
            src = self.gui.source.value
            track = self._walk() if src == "walk" else (self._closed_loop(ctrl) if src == "closed loop" else None)
            if good is None and track is None:
                return
            mu = good.design.mu if good is not None else 0.5
            if track is not None:
                P = track.points_at(self.t)
                ov = track.overlays_at(self.t)
            else:
                assert good is not None
                P, com, stance, F = pose_at(good.gait, min(self.t, good.gait.period))
                ov = (com, stance, F)
            with self.server.atomic():
                self.scene.set_pose(P)
                self.scene.show_gait_overlays(track is None)
                if ov is not None:
                    self.scene.set_overlays(ov[0], ov[1], ov[2], mu)
                    if track is not None:
                        self._follow(float(ov[0][0]))

    def _walk(self) -> WalkTrack | None:
        return self.track if self._is_current(self.track_stamp) else None

    def _closed_loop(self, ctrl: ControllerResult | None) -> WalkTrack | None:
        """The closed-loop run as a track (made once per run)."""
        if ctrl is None or ctrl.duration <= 0:
            return None
        if self._cl is None or self._cl[0] is not ctrl:
            points = ctrl.robot.joint_positions(ctrl.q)
            self._cl = (ctrl, make_track(ctrl.robot.params, ctrl.t, points))
        return self._cl[1]

    def _follow(self, x: float) -> None:
        """Move every browser's camera by the COM's x motion since the last pose (when following)."""
        last, self._com_x = self._com_x, x
        if not self.gui.follow.value or last is None or abs(x - last) < 1e-6:
            return
        for client in self.server.get_clients().values():
            try:
                pos = client.camera.position
            except AssertionError:  # the browser has not reported its camera yet
                continue
            client.camera.position = pos + (x - last, 0.0, 0.0)  # look_at moves with it

    def set_track(self, track: WalkTrack | None, stamp: Stamp | None = None) -> None:
        """A walk finished (for the design ``stamp``): play it when the source is 'walk'."""
        self.track, self.track_stamp = track, stamp
        self.offer()
        self.fit_time_slider()
        if self.gui.source.value == "walk":
            self.show_time(self.t)

    def offer(self) -> None:
        """The 'Show' choices: the gait, and the closed loop and the walk only while they are the current
        design's (an older one is not offered; showing it falls back to the gait)."""
        walk_ok = self.track is not None and self._is_current(self.track_stamp)
        _, ctrl = self._snapshot()  # the controller's run is the current design's (None after any change)
        loop_ok = ctrl is not None and ctrl.duration > 0
        options = ("gait",) + (("closed loop",) if loop_ok else ()) + (("walk",) if walk_ok else ())
        if tuple(self.gui.source.options) != options:
            self.gui.source.options = options  # a value no longer offered becomes 'gait' (its callback runs)

    design_changed = offer  # every design change: the walk may have become stale (or current again)

    def fit_time_slider(self) -> None:
        """The time slider spans the source shown."""
        with self._lock:
            good, ctrl = self._snapshot()
            t = self.gui.time
            self._com_x = None  # a new source: the camera follows from where it is
            if self.gui.source.value == "walk" and self._walk() is not None:
                assert self.track is not None
                t.max = max(0.01, round(self.track.duration, 2))
            elif self.gui.source.value == "closed loop" and ctrl is not None and ctrl.duration > 0:
                t.max = max(0.01, round(ctrl.duration, 2))
            elif good is not None:
                t.max = max(0.01, round(good.gait.period, 2))
            t.value = min(t.value, t.max)
            self.t = min(self.t, t.max)

    def _on_source(self) -> None:
        src = self.gui.source.value
        _, ctrl = self._snapshot()
        note = ""
        if src == "closed loop" and ctrl is None:
            note = "closed-loop playback: no closed-loop run (controller not available)"
        if src == "walk" and self._walk() is None:
            note = "walk playback: no walk yet (run one in the Walk tab)"
        self.gui.note.content = status_html(note, "info", element_id="sq-play-note") if note else ""
        self.fit_time_slider()
        self.show_time(self.t)

    def _period(self, good: FastResult, ctrl: ControllerResult | None) -> float:
        src = self.gui.source.value
        if src == "closed loop" and ctrl is not None:
            return ctrl.duration
        if src == "walk" and self.track is not None and self._walk() is not None:
            return self.track.duration
        return good.gait.period

    def _loop(self) -> None:
        last = time.monotonic()
        while not self._closed.wait(1.0 / FPS):
            now = time.monotonic()
            dt, last = now - last, now
            if not self.gui.playing.value:
                continue
            with self._lock:
                good, ctrl = self._snapshot()
            if good is None:
                continue
            t = (self.t + dt * float(self.gui.speed.value)) % max(self._period(good, ctrl), 1e-6)
            try:
                self.t = t
                self.gui.time.value = round(t, 2)  # its callback moves the robot
            except Exception:  # last resort: playback must not die on a closing server
                log.exception("playback step failed")
