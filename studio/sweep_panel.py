"""The Sweep tab: a 2-D grid of two parameters of one linear set, as a heat map, a cell loads its design.

The grid of :func:`semiquad.synthesis.sweep.grid` around the set being edited (its current values are the
base; mu the design's) runs in the background through :func:`semiquad.synthesis.sweep.run_sweep` on a
process pool kept for the session (forkserver: the studio's threads are never forked). The slice
is drawn twice: as an image in the panel (:mod:`studio.heatmap`) and as clickable cells in the 3-D
scene behind the robot (:mod:`studio.heatmap_scene`; viser's GUI images take no clicks). Clicking a
scene cell loads its design; so does choosing a cell with the two index sliders and "Load this
cell". Either replaces the two values as one undoable edit.
"""

from __future__ import annotations

import concurrent.futures as cf
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from semiquad.errors import SemiQuadError
from semiquad.parallel import pool_context
from semiquad.synthesis import sweep
from semiquad.vhc.gaitfile import MAX_ANGLE
from studio import heatmap
from studio.background import BackgroundTask
from studio.design import Design, DesignError
from studio.heatmap_scene import SceneHeatmap
from studio.host import PanelHost, on_click_run

VALUES = ("period", "turning", "feasible") + tuple(c for c in sweep.COLUMNS if c.startswith("margin_"))
MAX_POINTS = 25  # per axis
CHUNK = 4  # designs per task: ~0.1 s of work each, so that Cancel stops the sweep within a second


def design_key(set_name: str, param: str) -> str:
    """The studio's key of a sweep parameter of a set: 'phi0_q3' -> 'C1.phi0.1'."""
    if param in ("theta0", "thetap"):
        return f"{set_name}.{param}"
    field, q = param.split("_q")
    return f"{set_name}.{field}.{int(q) - 2}"


def base_definition(design: Design, set_name: str) -> dict[str, Any]:
    s = next((s for s in design.sets if s.name == set_name), None)
    if s is None:
        raise DesignError(f"the design has no linear set {set_name!r} (sets: {[s.name for s in design.sets]})")
    return {"theta0": s.theta0, "phi0": list(s.phi0), "thetap": s.thetap, "phip": list(s.phip)}


@dataclass
class SweepRun:
    """A finished (or stopped) sweep and what it was run for."""

    set_name: str
    x: str
    y: str
    table: sweep.SweepTable
    elapsed: float


class SweepPanel:
    """The Sweep tab's handles and logic (see the module docstring)."""

    def __init__(self, studio: PanelHost, tab: Any, *, workers: int = 2):
        self.studio = studio
        self.workers = workers
        self._pool: cf.ProcessPoolExecutor | None = None
        self._pool_lock = threading.Lock()
        self.run: SweepRun | None = None
        self._own_load = False
        gui = studio.server.gui
        design = studio.state.design
        names = sweep.parameter_names(studio.robot.n)
        sets = tuple(s.name for s in design.sets) or ("-",)
        with tab:
            gui.add_markdown("Sweep two parameters of a linear set (eq. 36) around the current design.")
            self.set = gui.add_dropdown("set", sets, initial_value=sets[0])
            self.x = gui.add_dropdown("x parameter", names, initial_value=names[0])
            self.x_lo = gui.add_number("x from [rad]", 0.0, min=-MAX_ANGLE, max=MAX_ANGLE, step=0.001)
            self.x_hi = gui.add_number("x to [rad]", 0.0, min=-MAX_ANGLE, max=MAX_ANGLE, step=0.001)
            self.y = gui.add_dropdown("y parameter", names, initial_value=names[1])
            self.y_lo = gui.add_number("y from [rad]", 0.0, min=-MAX_ANGLE, max=MAX_ANGLE, step=0.001)
            self.y_hi = gui.add_number("y to [rad]", 0.0, min=-MAX_ANGLE, max=MAX_ANGLE, step=0.001)
            self.points = gui.add_slider("points per axis", min=2, max=MAX_POINTS, step=1, initial_value=7)
            self.start = gui.add_button("Run sweep", icon=viser.Icon.PLAYER_PLAY)
            self.stop = gui.add_button("Cancel", icon=viser.Icon.PLAYER_STOP, disabled=True)
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.info = gui.add_markdown("no sweep yet")
            self.value = gui.add_dropdown("colour by", VALUES, initial_value="period")
            self.image = gui.add_image(heatmap.placeholder(), label="heat map", format="png")
            self.cell_x = gui.add_slider("cell x index", min=0, max=1, step=1, initial_value=0, disabled=True)
            self.cell_y = gui.add_slider("cell y index", min=0, max=1, step=1, initial_value=0, disabled=True)
            self.cell = gui.add_markdown("cell: -")
            self.load = gui.add_button("Load this cell's design", icon=viser.Icon.DOWNLOAD, disabled=True)
        self.scene_map = SceneHeatmap(studio.server.scene, self.cell_clicked)
        self.task = BackgroundTask("sweep", on_progress=self._on_progress, on_done=self._on_done,
                                   on_error=self._on_error)
        self.x.on_update(lambda _e: self._default_range(self.x, self.x_lo, self.x_hi))
        self.y.on_update(lambda _e: self._default_range(self.y, self.y_lo, self.y_hi))
        self.set.on_update(lambda _e: self.reset_ranges())
        self.start.on_click(on_click_run(self.start_sweep))
        self.stop.on_click(lambda _e: self.task.cancel())
        self.value.on_update(lambda _e: self._draw())
        self.cell_x.on_update(lambda _e: self._draw())
        self.cell_y.on_update(lambda _e: self._draw())
        self.load.on_click(on_click_run(self.load_cell))
        self.reset_ranges()

    # --- inputs ------------------------------------------------------------------------------------

    def reset_ranges(self) -> None:
        self._default_range(self.x, self.x_lo, self.x_hi)
        self._default_range(self.y, self.y_lo, self.y_hi)

    def _default_range(self, param: Any, lo: Any, hi: Any) -> None:
        """The current value +- 0.1 rad."""
        try:
            v = float(self.studio.state.design.value(design_key(self.set.value, param.value)))
        except (DesignError, ValueError):
            return
        lo.value, hi.value = round(v - 0.1, 4), round(v + 0.1, 4)

    # --- the run -----------------------------------------------------------------------------------

    def _executor(self) -> cf.ProcessPoolExecutor:
        with self._pool_lock:
            if self._pool is None:
                self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=pool_context())
            return self._pool

    def start_sweep(self) -> bool:
        """Start a sweep of the inputs' grid (False, with the reason shown, when they are invalid)."""
        set_name, xp, yp = self.set.value, self.x.value, self.y.value
        k = int(self.points.value)
        try:
            if xp == yp:
                raise sweep.SweepError("choose two different parameters")
            base = base_definition(self.studio.state.design, set_name)
            names, D = sweep.grid({xp: np.linspace(float(self.x_lo.value), float(self.x_hi.value), k),
                                   yp: np.linspace(float(self.y_lo.value), float(self.y_hi.value), k)})
        except SemiQuadError as e:
            self.info.content = f"sweep refused: {e}"
            return False
        D = np.round(D, 6)  # the values a loaded cell gets (load_cell): the verdict is that design's
        design = self.studio.state.design
        robot, mu = self.studio.robot, design.mu
        try:
            gait = design.to_gait()  # each cell is judged as the whole gait it would load
        except SemiQuadError as e:
            self.info.content = f"sweep refused: the current design is not a gait ({e})"
            return False

        def job(progress, cancel):
            import time

            t0 = time.perf_counter()
            progress(0.0, f"0/{len(D)} designs")
            try:
                table = sweep.run_sweep(robot, names, D, base=base, executor=self._executor(),
                                        chunk=CHUNK, mu=mu, cancel=cancel,
                                        progress=progress, gait=gait, set_name=set_name)
            except cf.BrokenExecutor as e:
                self._drop_pool()  # the next run starts fresh worker processes
                raise sweep.SweepError(f"the sweep's worker processes died ({e}); run it again") from None
            return SweepRun(set_name, xp, yp, table, time.perf_counter() - t0)

        self.progress.value, self.progress.visible = 0.0, True  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.stop.disabled = False
        self.info.content = f"sweeping {len(D)} designs of {set_name}: {xp} x {yp} ..."
        self.task.start(job)
        return True

    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.value = 100.0 * fraction  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.info.content = f"sweeping: {message}"

    def _on_done(self, run: SweepRun, cancelled: bool) -> None:
        t = run.table
        done = sum(1 for e in t.errors if e != "not run")
        ok = int(np.sum(t.feasible))
        self.run = run
        with self.studio.server.atomic():
            self.progress.visible = False
            self.stop.disabled = True
            self.info.content = (f"{'cancelled: ' if not t.complete else ''}{done}/{len(t.errors)} designs of "
                                 f"{run.set_name} in {run.elapsed:.2f} s; {ok} feasible (each cell judged as "
                                 f"the whole gait it loads, by the Checks tab's checks)")
            xs, ys, _, _ = t.slice2d(run.x, run.y, "period")
            self.cell_x.max, self.cell_y.max = max(1, len(xs) - 1), max(1, len(ys) - 1)
            self.cell_x.disabled = self.cell_y.disabled = False
            self.load.disabled = False
            self._draw()

    def _on_error(self, message: str) -> None:
        self.progress.visible = False
        self.stop.disabled = True
        self.info.content = f"sweep diagnosis: {message}"

    # --- the slice ---------------------------------------------------------------------------------

    def slice(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(xs, ys, Z, index) of the last run for the chosen colouring."""
        assert self.run is not None
        t, value = self.run.table, self.value.value
        xs, ys, Z, idx = t.slice2d(self.run.x, self.run.y, "period" if value == "feasible" else value)
        if value == "feasible":
            feas = t.feasible.astype(float)
            Z = np.where(idx >= 0, feas[np.maximum(idx, 0)], np.nan)
        return xs, ys, Z, idx

    def selected_row(self) -> int:
        """The sweep row of the chosen cell (-1: none)."""
        if self.run is None:
            return -1
        _, _, _, idx = self.slice()
        i = min(int(self.cell_x.value), idx.shape[1] - 1)
        j = min(int(self.cell_y.value), idx.shape[0] - 1)
        return int(idx[j, i])

    def masks(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(oscillates, feasible) per cell of a slice's index grid."""
        assert self.run is not None
        t = self.run.table
        osc = t.column("oscillates") == 1.0
        feas = t.feasible
        safe = np.maximum(idx, 0)
        return (idx >= 0) & osc[safe], (idx >= 0) & feas[safe]

    def _draw(self) -> None:
        if self.run is None:
            return
        xs, ys, Z, idx = self.slice()
        i = min(int(self.cell_x.value), len(xs) - 1)
        j = min(int(self.cell_y.value), len(ys) - 1)
        osc, feas = self.masks(idx)
        Z = np.where(osc, Z, np.nan)  # no oscillation: grey under every colouring
        rgb, lo, hi = heatmap.colors(Z)
        self.image.image = heatmap.render(xs, ys, Z, osc, feas, x_name=self.run.x, y_name=self.run.y,
                                          value=self.value.value, selected=(i, j))
        rgb[j, i] = heatmap.MARK_RGB
        self.scene_map.show(rgb, x_label=f"{self.run.x} [rad]", y_label=f"{self.run.y} [rad]",
                            title=f"sweep of {self.run.set_name}: {self.value.value} (click a cell)")
        r = int(idx[j, i])
        t = self.run.table
        err = t.errors[r] if r >= 0 else "no design"
        if not err and not osc[j, i]:
            err = "no oscillation: no turning point, nothing to load"
        elif not err and not feas[j, i]:
            failed = t.column("gait_failed")[r]
            first = t.verdicts[r] if t.verdicts else ""
            err = (f"infeasible: the whole gait fails {failed:.0f} check(s); first: {first}" if first
                   else "infeasible")
        elif not err:
            err = "feasible: the whole gait passes every check"
        v = Z[j, i]
        self.cell.content = (f"cell ({i}, {j}): {self.run.x} = {xs[i]:.4f}, {self.run.y} = {ys[j]:.4f}; "
                             f"{self.value.value} = {v:.4g}" + (f" ({err})" if err else "")
                             + f"  \ncolour scale: {lo:.4g} (dark) to {hi:.4g} (yellow); grey = none")

    def clear_scene_map(self) -> None:
        """Take the scene's map away (its design is no longer the one shown); the panel keeps the run."""
        self.scene_map.hide()

    def cell_clicked(self, col: int, row: int) -> None:
        """A click on a scene cell: select it and load its design."""
        if self.run is None:
            return
        self.cell_x.value, self.cell_y.value = col, row  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.load_cell()

    def load_cell(self) -> bool:
        """Load the chosen cell's two values into the design as one undoable edit."""
        r = self.selected_row()
        if r < 0 or self.run is None:
            self.info.content = "sweep: no design in this cell"
            return False
        if self.run.table.column("oscillates")[r] != 1.0:
            self.info.content = "sweep cell refused: it does not oscillate (no turning point); nothing loaded"
            return False
        run = self.run
        try:
            d = self.studio.state.design
            for name, v in zip(run.table.names, run.table.designs[r]):
                d = d.with_value(design_key(run.set_name, name), round(float(v), 6))
        except SemiQuadError as e:
            self.info.content = f"sweep cell refused: {e}"
            return False
        vals = ", ".join(f"{n} = {v:.4f}" for n, v in zip(run.table.names, run.table.designs[r]))
        self._own_load = True  # the map stays: its grid holds the loaded design
        try:
            self.studio.load_design(d, f"loaded sweep cell {run.set_name}: {vals}")
        finally:
            self._own_load = False
        return True

    def design_changed(self) -> None:
        """Any other change of the design (an edit, undo, reset, a load) makes the scene's map stale."""
        if not self._own_load:
            self.clear_scene_map()

    def _drop_pool(self) -> None:
        with self._pool_lock:
            if self._pool is not None:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None

    def close(self) -> None:
        self.task.close()
        self._drop_pool()
