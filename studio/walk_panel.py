"""The Walk tab: walk the current gait on the full 7-DOF dynamics or in MuJoCo, play it, show each step.

:func:`semiquad.walk.design_walk` (the hybrid controller of the whole cycle by default, or one per
segment, ~2-4 s; kept for the design and controller it was made for) and
:func:`semiquad.walk.simulate_walk` (~5 s per step) run on a background task. The library stops
between segments when the task's cancel event is set (the library's progress/cancel convention,
:mod:`semiquad.progress`: it reports each step, a cancel waits for the running segment). The
finished walk becomes the Play tab's "walk" source (the robot's world joint points resampled by
time), a per-step table and chart, and a line on the controller (the hybrid cycle's multipliers).

Engine "MuJoCo" (:func:`semiquad.engine.walk_mujoco`): the same controllers in MuJoCo's loop with
compliant contacts, at 1 kHz, with optional sensor noise and a one-sample delay; phases switch on
the measured contacts; the run ends 'ok', 'fell', 'slipped' or 'diverged' with the reason. It plays
in the same scene, with MuJoCo's contact forces drawn at the feet's centre of pressure.

Below the walk, :class:`~studio.ideal_panel.IdealPanel` checks the same gait on mismatched robots
with its constraints held exactly (no controller, no MuJoCo; milliseconds per robot).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal

import numpy as np
import viser

from semiquad import walk
from studio import panels, plots
from studio.background import BackgroundTask
from studio.host import PanelHost, on_click_run
from studio.ideal_panel import IdealPanel
from studio.state import Stamp, stale_html
from studio.tracks import WalkTrack, make_track, measured_track

__all__ = ["WalkPanel", "WalkTrack"]


def outcome(res: Any) -> str:
    """'ok: <reason>', or '<status> in <where>: <reason>' (steps counted from 1, as in the table)."""
    if res.status == "ok":
        return f"ok: {res.reason}" if res.reason else "ok"
    where = str(res.where) if res.where is not None else ""
    return f"{res.status}{' in ' + where if where else ''}: {res.reason}"


def steps_markdown(res: walk.WalkResult) -> str:
    """The per-step numbers as a markdown table."""
    head = ("| step | stance | single support [s] (nominal) | step length [cm] (nominal) | touchdown speed [mm/s] "
            "| energy loss [mJ] | lift-off error [mrad] | max torque [N m] |\n|---|---|---|---|---|---|---|---|")
    rows = [f"| {r['index'] + 1} | {r['stance']} "
            f"| {r['single_support_time']:.3f} ({r['nominal_single_support_time']:.3f}) "
            f"| {100 * r['step_length']:.2f} ({100 * r['nominal_step_length']:.2f}) | {1e3 * r['touchdown_speed']:.1f} "
            f"| {1e3 * r['energy_loss']:.3f} | {1e3 * r['liftoff_error']:.2f} | {r['max_torque']:.1f} |"
            for r in res.table()]
    return (f"**Each step walked** (from its lift-off to its touchdown; in brackets the gait's nominal): "
            f"{len(res.steps)} step(s), {outcome(res)}\n\n{head}\n" + "\n".join(rows))


def mujoco_steps_markdown(res: Any) -> str:
    """A MuJoCo walk's per-step numbers (:class:`semiquad.walk.WalkResult`) as markdown."""
    head = ("| step | stance | single support [s] | step length [cm] (nominal) | slip [mm] | max abs Fx/Fy "
            "| max torque [N m] | impact speed [mm/s] | lead-in [s] | missed landings |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    rows = [f"| {r.index + 1} | {r.stance} | {r.t_touchdown - r.t_start:.3f} "
            f"| {100 * r.step_length:.2f} ({100 * r.nominal_step_length:.2f}) | {1e3 * r.stance_slip:.2f} "
            f"| {r.max_friction_ratio:.2f} | {r.max_torque:.2f} | {1e3 * r.touchdown_speed:.1f} | {r.lead_in:.3f} "
            f"| {r.missed_landings}{' (reached down)' if r.reached else ''} |" for r in res.steps]
    return (f"**Each step walked in MuJoCo** (from its lift-off to its touchdown): {len(res.steps)} step(s), "
            f"{outcome(res)}; "
            f"{res.real_time_factor:.2g}x real time\n\n{head}\n" + "\n".join(rows))


def mujoco_step_rows(res: Any, plan: walk.WalkPlan) -> list[dict]:
    """The rows :func:`studio.plots.walk_steps` draws, from a MuJoCo walk (nominal single support from the gait)."""
    out = []
    for r in res.steps:
        gs = r.index % len(plan.steps)
        nominal = plan.nominal_single_support_time(gs)
        out.append({"step_length": r.step_length, "nominal_step_length": r.nominal_step_length,
                    "single_support_time": r.t_touchdown - r.t_start, "nominal_single_support_time": nominal})
    return out


ENGINES = ("own 7-DOF model", "MuJoCo (compliant contacts)")
CONTROLLERS = ("hybrid (whole cycle)", "per segment")
CONTROLLER_KINDS: dict[str, Literal["hybrid", "segments"]] = {"hybrid (whole cycle)": "hybrid",
                                                               "per segment": "segments"}
AIMS = ("knee", "vertical (hip and knee)")
AIM_DIRECTIONS: dict[str, Literal["knee", "vertical"]] = {"knee": "knee", "vertical (hip and knee)": "vertical"}


def controller_summary(plan: walk.WalkPlan) -> str:
    """One markdown line on the plan's controller: the hybrid cycle's multipliers, or per segment."""
    hyb = plan.hybrid
    if hyb is None:
        return "controller: one periodic Riccati gain per segment (each over its full rocking orbit)"
    sol = hyb.solution
    mu = ", ".join(f"{abs(z):.2g}" for z in sol.multipliers[:2])
    return (f"controller: one for the whole cycle (hybrid transverse linearization, jumps: "
            f"{', '.join(hyb.kinds)}); cycle multipliers |mu| {mu}; Riccati residual "
            f"{max(sol.residuals):.1g}, {sol.sweeps} sweeps")


def walkable(n: int) -> str | None:
    """None when the Walk tab can walk a robot of ``n`` links, else why not: both engines walk
    SemiQuad's floating model (:class:`semiquad.model.floating.FloatingModel`, 5 links) only, and the
    robot check varies SemiQuad's five links."""
    from semiquad.model.floating import FloatingModel

    if n == FloatingModel.n:
        return None
    return (f"This tab walks and checks robots of {FloatingModel.n} links only (SemiQuad's 7-DOF floating "
            f"model); this robot has {n}: Walk and Check robots are off.")


class WalkPanel:
    """The Walk tab's handles and logic (see the module docstring)."""

    def __init__(self, studio: PanelHost, tab: Any, *,
                 on_track: Callable[[WalkTrack | None, Stamp | None], None] = lambda _t, _s: None):
        self.studio = studio
        self._on_track = on_track  # the Play tab takes each finished walk with the design it walked
        self.result: walk.WalkResult | None = None
        self.track: WalkTrack | None = None
        self.stamp: Stamp | None = None  # the design the walk on the tab was walked for
        self._plan: tuple[Any, walk.WalkPlan] | None = None  # (design, plan)
        self.simulate = walk.simulate_walk  # tests may swap in a smaller simulation
        self.mujoco_result: Any = None  # the last MuJoCo walk (semiquad.walk.WalkResult)
        self.simulate_mujoco: Callable[..., Any] | None = None  # semiquad.engine.walk_mujoco, imported on first use
        self.design = walk.design_walk
        gui = studio.server.gui
        with tab:
            gui.add_markdown("Walk the current gait on the full 7-DOF dynamics (controllers, impacts, double "
                             "supports) or in MuJoCo (compliant contacts, control from measurements; its "
                             "result gives the real-time factor). Play it in the Play tab "
                             "(Show: walk).")
            self.walkable = walkable(studio.robot.n)
            if self.walkable is not None:  # said before any click; the Walk button is off
                gui.add_html(panels.status_html(self.walkable, "error", element_id="sq-walk-robots"))
            self.steps = gui.add_slider("steps", min=1, max=20, step=1, initial_value=4)
            self.perturbation = gui.add_slider("start perturbation of q2..q5 [rad] (lifting the foot)", min=0.0,
                                               max=0.05, step=0.001, initial_value=0.0)
            self.controller = gui.add_dropdown("controller", options=CONTROLLERS, initial_value=CONTROLLERS[0])
            self.engine = gui.add_dropdown("engine", options=ENGINES, initial_value=ENGINES[0],
                                           hint="MuJoCo: contacts, 1 kHz control from measurements only")
            self.noise = gui.add_slider("MuJoCo: sensor noise std [rad]", min=0.0, max=0.005, step=0.0005,
                                        initial_value=0.0)
            self.delay = gui.add_checkbox("MuJoCo: one-sample delay", False)
            self.landing = gui.add_slider("landing aim below the ground [mm]", min=0.0, max=5.0, step=0.5,
                                          initial_value=0.0,
                                          hint="each step's last segment aims its swing foot this far down, so "
                                               "that it lands before its grazing turning point (semiquad.walk."
                                               "landing); 0: the gait's own touchdown")
            self.aim = gui.add_dropdown("landing aim", options=AIMS, initial_value=AIMS[0],
                                        hint="knee: the swing knee lowers the foot (it also moves it along the ground, "
                                             "up to 1.6 mm per mm down); vertical: hip and knee, straight down. With "
                                             "sensor noise "
                                             "in MuJoCo (the controller then reads a state estimate) 1 mm vertical "
                                             "walks best (docs/mujoco.md)")
            self.start = gui.add_button("Walk", icon=viser.Icon.WALK)
            self.stop = gui.add_button("Cancel", icon=viser.Icon.PLAYER_STOP, disabled=True)
            self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
            self.marker = gui.add_html("", visible=False)  # the walk below is an older design's
            self.info = panels.MessageLine(gui, "sq-walk-message", "no walk yet")
            self.table = gui.add_markdown("")
            pd = plots.walk_steps([])
            self.chart = gui.add_uplot(pd.data, pd.series, title="per step (dashed: the gait's nominal)",
                                       aspect=1.6, legend=panels.LEGEND, scales=pd.scales, padding=panels.PADDING,
                                       axes=panels.two_axes("step", "step length [cm]", "single support [s]", "T"))
            self.chart.visible = False  # no empty chart before the first walk
            self.ideal = IdealPanel(studio, gui)  # the same gait on mismatched robots, perfect tracking
        self.task = BackgroundTask("walk", on_progress=self._on_progress, on_done=self._on_done,
                                   on_error=self._on_error)
        self.start.disabled = self.ideal.start.disabled = self.walkable is not None
        self.ideal.refusal = self.walkable
        self.start.on_click(on_click_run(self.start_walk))
        self.stop.on_click(lambda _e: self.task.cancel())

    def start_walk(self) -> bool:
        if self.walkable is not None:
            self.info.show(f"walk refused: {self.walkable}", "error")
            return False
        good = self.studio.good
        if good is None or self.studio.stale:
            self.info.show("walk refused: the current design has no computed gait", "error")
            return False
        steps, eps = int(self.steps.value), float(self.perturbation.value)
        kind = CONTROLLER_KINDS[self.controller.value]
        in_mujoco = self.engine.value == ENGINES[1]
        noise, delay = float(self.noise.value), bool(self.delay.value)
        if in_mujoco and eps > 0:
            self.info.show("walk refused: the start perturbation applies to the own model only; set it to 0 "
                           "for MuJoCo (its perturbations: sensor noise and delay)", "error")
            return False
        if not in_mujoco and (noise > 0 or delay):
            self.info.show("walk refused: sensor noise and delay apply to MuJoCo only; choose that engine or "
                           "set them off", "error")
            return False
        robot = self.studio.robot
        offset = np.r_[0.0, np.full(robot.n - 1, eps)] if eps > 0 else None  # signed in the job
        cached = self._plan
        depth = 1e-3 * float(self.landing.value)
        direction = AIM_DIRECTIONS[self.aim.value]
        key = (good.design, kind, depth, direction)
        stamp = Stamp(good.revision, good.design)

        def job(progress, cancel):
            if cached is not None and cached[0] == key:
                plan = cached[1]
            else:
                progress(0.02, f"designing the {self.controller.value} controller")
                plan = self.design(robot, good.gait, controller=kind, landing_depth=depth,
                                   landing_direction=direction)
                self._plan = (key, plan)
            if cancel.is_set():
                return None
            if in_mujoco:
                if self.simulate_mujoco is None:
                    from semiquad.engine import walk_mujoco

                    self.simulate_mujoco = walk_mujoco
                mres = self.simulate_mujoco(plan, steps, noise=noise, delay=delay, cancel=cancel,
                                            progress=lambda f, msg: progress(0.1 + 0.9 * f, f"MuJoCo: {msg}"))
                return None if mres.status == "cancelled" else (mres, plan, stamp)
            q_off = None if offset is None else walk.lifting_offset(plan, offset)  # the foot rises
            res = self.simulate(plan, steps, q_offset=q_off, cancel=cancel,
                                progress=lambda f, msg: progress(0.1 + 0.9 * f, msg))
            return None if res.status == "cancelled" else (res, plan, stamp)

        self.progress.value, self.progress.visible = 0.0, True  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.stop.disabled = False
        self.info.content = f"walking {steps} step(s){' in MuJoCo' if in_mujoco else ''} ..."
        self.task.start(job)
        return True

    def _on_progress(self, fraction: float, message: str) -> None:
        self.progress.value = 100.0 * fraction  # type: ignore[misc]  # viser setter: python/mypy#1465
        self.info.content = f"walking: {message} ..."

    def _on_done(self, out: tuple[Any, walk.WalkPlan, Stamp] | None, cancelled: bool) -> None:
        with self.studio.server.atomic():
            self.progress.visible = False
            self.stop.disabled = True
            if out is None:
                kept = self.result is not None or self.mujoco_result is not None
                self.info.content = "walk cancelled" + ("; the last walk is kept" if kept else "")
                return
            res, plan, stamp = out
            if len(res.t) < 2:
                raise walk.WalkError(f"the walk produced no motion ({res.status})")
            self.stamp = stamp
            if res.plant == "mujoco":
                self._show_mujoco(res, plan)
            else:
                self._show_model(res, plan)
            self.design_changed()  # the design may have changed while it walked
        self._on_track(self.track, self.stamp)

    def design_changed(self) -> None:
        """The design changed (or a walk finished): the walk on the tab is shown as current only while it
        is the current design's (:meth:`StudioState.is_current`); else it is marked and its table and
        chart hidden (the Play tab stops offering it)."""
        has = self.track is not None
        current = has and self.studio.state.is_current(self.stamp)
        with self.studio.server.atomic():
            marker = stale_html("this walk was", "walk") if has and not current else ""
            panels.assign(self.marker, content=marker, visible=bool(marker))
            panels.assign(self.table, visible=current)
            panels.assign(self.chart, visible=current)

    def _show_model(self, res: walk.WalkResult, plan: walk.WalkPlan) -> None:
        """A walk on the own model on the tab (called inside the server's atomic block)."""
        self.result, self.mujoco_result = res, None
        self.track = make_track(self.studio.robot.params, np.asarray(res.t, float), np.asarray(res.points, float))
        hint = ""
        if res.status != "ok" and plan.hybrid is not None:
            hint = " To compare, walk the same start with the per-segment controller."
        self.info.show(f"walked {len(res.steps)} step(s) in {self.track.duration:.2f} s of motion "
                       f"({outcome(res)}); play it in the Play tab, Show: walk.{hint}\n\n"
                       f"{controller_summary(plan)}", "ok" if res.status == "ok" else "error")
        self.table.content = steps_markdown(res)
        panels.set_chart(self.chart, plots.walk_steps(res.table()))  # none: never the last walk's steps

    def _show_mujoco(self, res: Any, plan: walk.WalkPlan) -> None:
        """A MuJoCo walk on the tab and as the Play tab's walk (called inside the server's atomic block)."""
        points = plan.model.joint_positions(res.X)
        self.result, self.mujoco_result = None, res
        self.track = measured_track(self.studio.robot.params, np.asarray(res.t, float), points,
                                    np.asarray(res.F_hind, float), np.asarray(res.F_front, float))
        self.info.show(f"walked {len(res.steps)} step(s) in MuJoCo in {self.track.duration:.2f} s of motion "
                       f"({outcome(res)}); play it in the Play tab, Show: walk (the arrow: "
                       f"MuJoCo's contact force at the feet's centre of pressure).\n\n{controller_summary(plan)}",
                       "ok" if res.status == "ok" else "error")
        self.table.content = mujoco_steps_markdown(res)
        rows = mujoco_step_rows(res, plan)
        panels.set_chart(self.chart, plots.walk_steps(rows))

    def _on_error(self, message: str) -> None:
        self.progress.visible = False
        self.stop.disabled = True
        self.info.show(f"walk diagnosis: {message}", "error")

    def close(self) -> None:
        self.task.close()
        self.ideal.close()

