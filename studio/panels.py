"""GUI builders: they lay out panels and return dataclasses of handles; no studio logic here.

The main control panel (docked right) holds the status, the history buttons and tabs Tune /
Control / Play / Files; a plots panel (docked left) holds the live uPlot charts and the
feasibility lines. Every value of the :class:`~studio.design.Design` gets a slider with a numeric
entry box (steps of 0.001 rad); Q and R are set by their log10.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser
from viser import uplot

from studio import chart_wire, plot_extras, plots
from studio.design import Design, DesignError

ANGLE_STEP = 1e-3  # [rad]
JOINT_ROOM = 0.25  # [rad] a joint slider's least room on either side of its starting value
EditCallback = Callable[[str, Any], None]


# --- value <-> slider -------------------------------------------------------------------------------


def signed(v: float, digits: int) -> str:
    """``v`` with ``digits`` decimals, never '-0.0' (a value that rounds to zero prints unsigned)."""
    text = f"{v:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def is_log_key(key: str) -> bool:
    return key in ("Q", "R")


def to_slider(key: str, value: Any) -> Any:
    """The slider's value for a design value (log10 for Q and R)."""
    if is_log_key(key):
        return round(math.log10(float(value)), 6)
    return value


def from_slider(key: str, value: Any) -> Any:
    """The design's value for a slider value."""
    if is_log_key(key):
        return 10.0 ** float(value)
    return value


def slider_to_design(key: str, raw: Any, lo: float, hi: float) -> Any:
    """The design's value for a slider's raw value from the page, checked: a finite number (not a
    bool, a string, null or a list) within the slider's range [lo, hi].

    Raises:
        DesignError: saying what was expected and what was found.
    """
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise DesignError(f"{key}: expected a number, found {raw!r}")
    v = float(raw)
    if not math.isfinite(v):
        raise DesignError(f"{key}: expected a finite number, found {raw!r}")
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    if v < lo - tol or v > hi + tol:
        raise DesignError(f"{key}: expected a value in [{lo:.6g}, {hi:.6g}], found {v:.6g}")
    return from_slider(key, v)


def slider_spec(key: str, value: float) -> tuple[str, float, float, float]:
    """(label, min, max, step) of the slider for ``key`` around its current value."""
    _, _, rest = key.partition(".")
    if key == "mu":
        return "mu (friction)", 0.05, 1.5, 0.001
    if key == "Q":
        return "log10 Q (state weight)", -3.0, 3.0, 0.01
    if key == "R":
        return "log10 R (input weight)", -3.0, 3.0, 0.01
    if key == "perturbation":
        return "perturbation |x_perp(0)|", 0.0, 0.1, 0.0005
    if rest == "theta_switch":
        return "theta_s [rad]", value - 0.3, value + 0.3, ANGLE_STEP
    field_, _, idx = rest.partition(".")
    if field_ in ("theta0", "thetap"):
        return f"{field_} [rad]", value - 0.3, value + 0.3, ANGLE_STEP
    j = int(idx) + 2
    label = f"{'phi0' if field_ == 'phi0' else 'phip'} q{j} [rad]"
    # 1 rad either side, within +-pi (where a joint folds onto its link) unless that leaves the value
    # less than JOINT_ROOM from an end (a starter's folded knee at pi: the slider starts movable both ways)
    lo = min(max(-math.pi, value - 1.0), value - JOINT_ROOM)
    hi = max(min(math.pi, value + 1.0), value + JOINT_ROOM)
    return label, lo, hi, ANGLE_STEP


def round_range(lo: float, hi: float, step: float) -> tuple[float, float]:
    """[lo, hi] widened outwards to multiples of ``step`` (the range labels read 2.61, not 2.610006)."""
    k_lo, k_hi = math.floor(lo / step + 1e-9), math.ceil(hi / step - 1e-9)
    digits = max(0, -math.floor(math.log10(step)) + 1)
    return round(k_lo * step, digits), round(k_hi * step, digits)


# --- panels -----------------------------------------------------------------------------------------


@dataclass
class StatusPanel:
    html: Any
    progress: Any
    warning: Any  # a persistent warning (a failing autosave), hidden while there is none
    busy: Any = None  # what the background is computing, beside the progress bar
    restore_folder: Any = None


@dataclass
class HistoryPanel:
    undo: Any
    redo: Any
    reset: Any


@dataclass
class DesignControls:
    """The sliders of one design structure; rebuilt when the structure changes."""

    structure: tuple
    container: Any
    inputs: dict[str, Any] = field(default_factory=dict)


@dataclass
class ControllerPanel:
    inputs: dict[str, Any]
    info: Any
    set_choice: Any = None  # which constraint set's orbit the controller stabilises (mirrored ones too)


@dataclass
class PlaybackPanel:
    playing: Any
    time: Any
    speed: Any
    source: Any
    follow: Any
    note: Any  # the tab's message (no run to show)


@dataclass
class FilesPanel:
    gait_json: Any
    motion_csv: Any
    motion_mat: Any
    upload: Any
    info: Any
    message: Any  # the tab's last message (a refusal, a download note)


@dataclass
class PlotsPanel:
    charts: dict[str, Any]
    feasibility: Any
    multipliers: Any
    controller_note: Any
    portrait_legend: Any = None  # the phase portrait's legend (HTML: one entry per kind of line)


def build_status(gui: viser.GuiApi) -> StatusPanel:
    w = gui.add_html("", visible=False)
    h = gui.add_html(status_html("computing ...", "busy"))
    p = gui.add_progress_bar(0.0, visible=False, animated=True)
    busy = gui.add_html("", visible=False)
    return StatusPanel(h, p, w, busy=busy)


def status_html(message: str, kind: str, *, element_id: str = "sq-status") -> str:
    """The status line: kind 'ok' (green), 'busy' (grey), 'error' (red, results stale), 'info'."""
    color = {"ok": "#1b7f2a", "busy": "#666", "error": "#b00020", "info": "#1f4f99"}.get(kind, "#333")
    text = html.escape(message).replace("\n", "<br>")
    # the right padding keeps the last word clear of the panel's overlaid scrollbar; long words wrap
    return (f'<div id="{element_id}" data-kind="{kind}" style="font-size:0.85em;color:{color};'
            f'padding:2px 14px 2px 4px;white-space:normal;overflow-wrap:anywhere">{text}</div>')


class MessageLine:
    """A tab's message line: one message at a time, each replacing the last, in the status line's
    colours (:func:`status_html`: errors red). ``content`` is the message's text; assigning it shows
    an 'info' message."""

    def __init__(self, gui: viser.GuiApi, element_id: str, text: str = ""):
        self.element_id = element_id
        self.kind = "info"
        self._text = text
        self.handle = gui.add_html(status_html(text, "info", element_id=element_id))

    @property
    def content(self) -> str:
        return self._text

    @content.setter
    def content(self, text: str) -> None:
        self.show(text, "info")

    def show(self, text: str, kind: str) -> None:
        self._text, self.kind = text, kind
        chart_wire.set_plain(self.handle, "content", status_html(text, kind, element_id=self.element_id))


def build_history(gui: viser.GuiApi) -> HistoryPanel:
    return HistoryPanel(
        gui.add_button("Undo", icon=viser.Icon.ARROW_BACK_UP, disabled=True),
        gui.add_button("Redo", icon=viser.Icon.ARROW_FORWARD_UP, disabled=True),
        gui.add_button("Reset to file", icon=viser.Icon.RESTORE),
    )


def _add_slider(gui: viser.GuiApi, key: str, value: float, on_edit: EditCallback) -> Any:
    label, lo, hi, step = slider_spec(key, float(value))
    v = float(to_slider(key, value))
    lo, hi = round_range(min(lo, v), max(hi, v), step)
    h = gui.add_slider(label, min=lo, max=hi, step=step, initial_value=v, hint=key)

    def changed(_event: object) -> None:
        on_edit(key, h.value)  # the raw value: the studio checks it (slider_to_design)

    h.on_update(changed)
    return h


def _forward_edits(handle: viser.GuiDropdownHandle[Any], key: str, on_edit: EditCallback) -> None:
    """Every change of ``handle`` becomes ``on_edit(key, value)``."""

    def changed(_event: object) -> None:
        on_edit(key, handle.value)

    handle.on_update(changed)


def build_design_controls(gui: viser.GuiApi, tab: Any, design: Design, on_edit: EditCallback) -> DesignControls:
    """Folders per constraint set (theta0, phi0, thetap, phip), the switching surfaces and mu."""
    with tab:
        box = gui.add_folder("Constraint sets (eq. 36)", expand_by_default=True)
    dc = DesignControls(design.structure(), box)
    with box:
        for s in design.sets:
            with gui.add_folder(f"{s.name}", expand_by_default=s is design.sets[0]):
                gui.add_markdown("initial configuration")
                for key in [f"{s.name}.theta0"] + [f"{s.name}.phi0.{i}" for i in range(len(s.phi0))]:
                    dc.inputs[key] = _add_slider(gui, key, design.value(key), on_edit)
                gui.add_markdown("midpoint configuration")
                for key in [f"{s.name}.thetap"] + [f"{s.name}.phip.{i}" for i in range(len(s.phip))]:
                    dc.inputs[key] = _add_slider(gui, key, design.value(key), on_edit)
        for name, _, _ in design.fixed_sets:
            gui.add_markdown(f"{name}: polynomial set from the file (no sliders)")
        if design.switches:
            with gui.add_folder("Switching surfaces", expand_by_default=True):
                for w in design.switches:
                    seg = design.segments[w.segment]
                    nxt = design.segments[w.segment + 1]
                    gui.add_markdown(f"segment {w.segment}: {seg.set}{'m' if seg.mirrored else ''} -> "
                                     f"{nxt.set}{'m' if nxt.mirrored else ''}")
                    key = f"seg{w.segment}.until"
                    d = gui.add_dropdown("switch at", ("turning", "theta"), initial_value=w.until, hint=key)
                    _forward_edits(d, key, on_edit)
                    dc.inputs[key] = d
                    key = f"seg{w.segment}.theta_switch"
                    dc.inputs[key] = _add_slider(gui, key, w.theta_switch, on_edit)
                    dc.inputs[key].disabled = w.until != "theta"
        dc.inputs["mu"] = _add_slider(gui, "mu", design.mu, on_edit)
    return dc


def build_controller(gui: viser.GuiApi, design: Design, on_edit: EditCallback) -> ControllerPanel:
    info = gui.add_markdown("Controller (transverse linearization, section 5): checking ...")
    first = design.segments[0].set if design.segments else "C1"
    choice = gui.add_dropdown("controller for set", (first,), initial_value=first,
                              hint="each constraint set's rocking orbit has its own controller (thesis section 6)")
    inputs = {k: _add_slider(gui, k, design.value(k), on_edit) for k in ("Q", "R", "perturbation")}
    return ControllerPanel(inputs, info, choice)


def build_playback(gui: viser.GuiApi) -> PlaybackPanel:
    playing = gui.add_checkbox("Playing", False)
    t = gui.add_slider("Time [s]", min=0.0, max=1.0, step=0.01, initial_value=0.0)
    speed = gui.add_slider("Speed", min=0.1, max=4.0, step=0.1, initial_value=1.0)
    source = gui.add_dropdown("Show", ("gait", "closed loop", "walk"), initial_value="gait")
    follow = gui.add_checkbox("Camera follows", True, hint="move the view with the robot's centre of mass")
    return PlaybackPanel(playing, t, speed, source, follow, gui.add_html(""))


def build_files(gui: viser.GuiApi) -> FilesPanel:
    return FilesPanel(
        gui.add_button("Download gait (.json)", icon=viser.Icon.DOWNLOAD),
        gui.add_button("Download motion (.csv)", icon=viser.Icon.DOWNLOAD),
        gui.add_button("Download motion (.mat)", icon=viser.Icon.DOWNLOAD),
        gui.add_upload_button("Load gait (.json)", icon=viser.Icon.UPLOAD, mime_type="application/json"),
        gui.add_markdown("Uploads: gait JSON (schema 1), at most 1 MB."),
        gui.add_html(""),
    )


# name, title, (x axis title, y axis title) (units in brackets), initial series labels
CHARTS = (
    ("portrait", "phase portrait of the front step (eq. 12)", ("theta [rad]", "dtheta [rad/s]"),
     ("theta [rad]", "dtheta")),
    ("alpha", "alpha(theta), eq. (12)", ("theta [rad]", "alpha [kg m^2]"), ("theta [rad]", "alpha")),
    ("beta", "beta(theta), eq. (12)", ("theta [rad]", "beta [kg m^2]"), ("theta [rad]", "beta")),
    ("gamma", "gamma(theta), eq. (12)", ("theta [rad]", "gamma [N m]"), ("theta [rad]", "gamma")),
    ("forces", "stance foot reaction", ("t [s]", "force [N]"), ("t [s]", "Fx", "Fy")),
    ("friction", "friction ratio |Fx|/Fy vs mu", ("t [s]", "ratio [-]"), ("t [s]", "|Fx|/Fy", "mu")),
    ("torques", "nominal torques, eq. (13)", ("t [s]", "torque [N m]"), ("t [s]", "tau")),
    ("swing", "swing foot height", ("t [s]", "height [mm]"), ("t [s]", "height")),
    ("convergence", "closed loop: log10 |x_perp|, log10 |y| (left), I (right)", ("t [s]", "norm [-]"),
     ("t [s]", "|x_perp|", "I", "|y|")),
)
TAB_OF = {"portrait": 0, "alpha": 0, "beta": 0, "gamma": 0, "forces": 1, "friction": 1, "torques": 1,
          "swing": 1, "convergence": 3}
PADDING = (14, 16, 0, 0)  # [px] top, right (room for the top and last tick labels), bottom, left (axes)
LEGEND: uplot.Legend = {"show": True, "live": True}  # each series named; values at the cursor on hover


def axes(x_title: str, y_title: str) -> tuple[uplot.Axis, uplot.Axis]:
    """uPlot axes with titles (the y axis wide enough for 5-character ticks)."""
    font = "11px sans-serif"
    return ({"label": x_title, "labelSize": 18, "labelFont": font, "font": font, "size": 34},
            {"label": y_title, "labelSize": 18, "labelFont": font, "font": font, "size": 52})


def two_axes(x_title: str, left: str, right: str, right_scale: str) -> tuple[uplot.Axis, ...]:
    """uPlot axes with titles: x, a left y axis on scale 'y' and a right one on ``right_scale``."""
    font = "11px sans-serif"
    return (axes(x_title, left)[0],
            {"scale": "y", "label": left, "size": 56, "labelSize": 18, "labelFont": font, "font": font},
            {"scale": right_scale, "side": 1, "label": right, "size": 52, "grid": {"show": False}, "labelSize": 18,
             "labelFont": font, "font": font})


def assign(handle: Any, **props: Any) -> None:
    """Set a handle's properties that differ from what it holds (reading one costs ~0.5 us, assigning
    even an equal value ~12 us through viser's cast)."""
    for name, value in props.items():
        if getattr(handle, name) != value:
            chart_wire.set_plain(handle, name, value)


def set_chart(h: Any, pd: plots.PlotData) -> None:
    """Update a uPlot handle to ``pd``: series and scales only when they changed (either rebuilds the
    chart in the page), then the data. Scales are always fixed ones (:func:`plots.fitted_scales` when
    ``pd`` has none): viser's uPlot keeps a chart's first scales across data updates."""
    if tuple(h.series) != pd.series:
        h.series = pd.series
    scales = pd.scales if pd.scales and "y" in pd.scales else plots.fitted_scales(pd.data)
    if h.scales != scales:
        chart_wire.set_scales(h, scales)
    chart_wire.set_data(h, pd.data)


def add_chart(gui: viser.GuiApi, pd: plots.PlotData, *, title: str, axis_titles: tuple[str, str],
              aspect: float, legend: uplot.Legend | None = None) -> Any:
    """A uPlot chart with axis titles, a legend and fixed scales."""
    scales = pd.scales if pd.scales and "y" in pd.scales else plots.fitted_scales(pd.data)
    return gui.add_uplot(pd.data, pd.series, title=title, aspect=aspect, legend=legend or LEGEND, scales=scales,
                         axes=axes(*axis_titles), padding=PADDING)


def build_plots(gui: viser.GuiApi) -> PlotsPanel:
    """A left-docked panel with tabs Reduced / Forces / Checks / Controller."""
    panel = gui.add_panel()
    tabs = [panel.add_tab("Reduced", viser.Icon.CHART_DOTS), panel.add_tab("Forces", viser.Icon.CHART_LINE),
            panel.add_tab("Checks", viser.Icon.CHECKLIST), panel.add_tab("Controller", viser.Icon.STEERING_WHEEL)]
    charts: dict[str, Any] = {}
    feas = mult = note = legend = None
    for k, tab in enumerate(tabs):
        with tab:
            if k == 2:
                feas = gui.add_html(feasibility_html([], stale=False))
            if k == 3:
                note = gui.add_markdown("controller: checking ...")
            for name, title, axis_titles, labels in CHARTS:
                if TAB_OF[name] != k:
                    continue
                portrait = name == "portrait"
                if name == "convergence":  # two y axes: |x_perp|, |y| in decades (left), I signed (right)
                    pd = plot_extras.convergence(np.array([0.0, 1.0]), np.full(2, np.nan), np.full(2, np.nan),
                                           np.full(2, np.nan))
                    font = "11px sans-serif"
                    charts[name] = gui.add_uplot(
                        pd.data, pd.series, title=title, aspect=1.6, legend=LEGEND, scales=pd.scales, padding=PADDING,
                        axes=(axes(*axis_titles)[0],
                              {"scale": "y", "label": "log10 |x_perp|, log10 |y|", "labelSize": 18,
                               "labelFont": font, "font": font, "size": 56},
                              {"scale": "I", "side": 1, "label": "I (signed, scale in legend)", "labelSize": 18,
                               "labelFont": font, "font": font, "size": 52, "grid": {"show": False}}))
                    charts[name].visible = False  # shown with a controller of the current design
                    continue
                charts[name] = add_chart(gui, plots.empty_plot(labels), title=title, axis_titles=axis_titles,
                                         aspect=1.1 if portrait else 1.6,
                                         legend={"show": False} if portrait else None)
                if portrait:
                    legend = gui.add_html("")
            if k == 3:
                mult = gui.add_markdown("Floquet multipliers: -")
    panel.dock_left()
    panel.set_width(460)
    return PlotsPanel(charts, feas, mult, note, legend)


def feasibility_html(checks: list, *, stale: bool) -> str:
    """One line per check, green (ok) or red (failed), with where and by how much."""
    rows = []
    for c in checks:
        color = "#1b7f2a" if c.ok else "#b00020"
        mark = "&#10004;" if c.ok else "&#10008;"
        margin = f"{c.margin:+.4g} {c.unit}".strip()
        rows.append(f'<div class="sq-check" data-ok="{str(c.ok).lower()}" style="color:{color};font-size:0.8em;'
                    f'overflow-wrap:anywhere;margin-bottom:2px">'
                    f'{mark} <b>{html.escape(c.where)}</b> {html.escape(c.name)}: {html.escape(c.message)} '
                    f'(margin {html.escape(margin)})</div>')
    head = ('<div style="color:#b00020;font-weight:bold">stale: these are the last good results</div>'
            if stale else "")
    n_bad = sum(1 for c in checks if not c.ok)
    summary = f'<div style="font-weight:bold">{len(checks) - n_bad} passed, {n_bad} failed</div>' if checks else ""
    return f'<div id="sq-feasibility" style="padding-right:14px">{head}{summary}{"".join(rows)}</div>'
