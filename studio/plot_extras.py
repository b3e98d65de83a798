"""What the charts add to the plot data: the playback cursor ('now' line and marker) and an HTML
legend for the phase portrait (whose own legend would list every field arrow and neighbour)."""

from __future__ import annotations

import html

import numpy as np
from numpy.typing import NDArray
from viser import uplot

from studio.pipeline import FastResult
from studio.plots import PlotData, fitted_scales, nice_ceil, nice_range

CURSOR: uplot.Series = {"label": "now", "stroke": "#111111", "width": 1, "dash": (3, 3)}
MARKER: uplot.Series = {"label": "now", "stroke": "rgba(0,0,0,0)", "width": 1,
          "points": {"show": True, "size": 11, "stroke": "#111111", "fill": "#ffd400"}}


def fixed(pd: PlotData) -> PlotData:
    """``pd`` with fixed scales (its own when they fix y, else fitted to its data)."""
    if pd.scales and "y" in pd.scales:
        return pd
    return PlotData(pd.data, pd.series, fitted_scales(pd.data))


def with_cursor(pd: PlotData, t: float | None) -> PlotData:
    """A time chart with a vertical 'now' line at x = t: two points at t are inserted (the other series
    linear between their neighbours there), the cursor series spans the y range; t None (or outside the
    x range) leaves the cursor out of sight (NaN)."""
    pd = fixed(pd)
    x = np.asarray(pd.data[0], dtype=float)
    y_range = pd.scales["y"].get("range") if pd.scales else None
    lo, hi = (float(y_range[0]), float(y_range[1])) if isinstance(y_range, (list, tuple)) else (0.0, 1.0)
    inside = t is not None and len(x) >= 2 and x[0] <= t <= x[-1]
    tt = float(t) if t is not None and inside else float(x[-1])
    i = int(np.clip(np.searchsorted(x, tt, side="right"), 1, len(x) - 1))
    span = x[i] - x[i - 1]
    f = 0.0 if span <= 0 else (tt - x[i - 1]) / span
    Y = np.array(pd.data, dtype=float)  # (columns, k): every column gets the same two points at once
    v = Y[:, i - 1] + f * (Y[:, i] - Y[:, i - 1])
    v[0] = tt
    out = np.empty((len(Y) + 1, len(x) + 2))
    out[:-1, :i], out[:-1, i], out[:-1, i + 1], out[:-1, i + 2:] = Y[:, :i], v, v, Y[:, i:]
    out[-1] = np.nan
    if inside:
        out[-1, i], out[-1, i + 1] = lo, hi
    return PlotData(tuple(out), pd.series + (CURSOR,), pd.scales)


def with_marker(pd: PlotData, x0: float | None, y0: float | None) -> PlotData:
    """The phase portrait with a 'now' marker at (x0, y0) (the nearest grid point of x); None hides it."""
    x = np.asarray(pd.data[0], dtype=float)
    col = np.full(x.shape, np.nan)
    if x0 is not None and y0 is not None and len(x) and x[0] <= x0 <= x[-1]:
        col[int(np.argmin(np.abs(x - x0)))] = y0
    return PlotData(pd.data + (col,), pd.series + (MARKER,), pd.scales)


def portrait_point(fast: FastResult, t: float) -> tuple[float, float] | None:
    """(theta, dtheta) of the gait at time t [s] when a front-step segment runs then, else None."""
    for seg in fast.gait.segments:
        p = seg.profile
        if t <= seg.t_start + seg.swing.duration + 1e-12:
            if seg.segment.mirrored:
                return None
            return float(np.interp(t, p.t, p.theta)), float(np.interp(t, p.t, p.dtheta))
    return None


def legend_html(pd: PlotData) -> str:
    """An HTML legend of a chart's named series (a swatch per line style), for charts whose own legend
    would list every arrow and neighbour; neighbouring orbits of a set are one entry."""
    seen: list[str] = []
    rows = []
    for s in pd.series[1:]:
        label = str(s.get("label", ""))
        if not label or label == "now":
            continue
        if " neighbour " in label:
            label = label.split(" neighbour ")[0] + " neighbouring orbits"
        if label in seen:
            continue
        seen.append(label)
        stroke = s.get("stroke", "#000")
        pts = s.get("points") or {}
        if pts.get("show"):
            sw = ('<span style="display:inline-block;width:9px;height:9px;border-radius:50%;'
                  f'background:{pts.get("fill", stroke)}"></span>')
        else:
            style = "dashed" if s.get("dash") else "solid"
            sw = (f'<span style="display:inline-block;width:18px;border-top:{max(1, int(s.get("width", 1)))}px '
                  f'{style} {stroke};vertical-align:middle"></span>')
        rows.append(f'<span style="margin-right:10px;white-space:nowrap">{sw} {html.escape(label)}</span>')
    rows.append('<span style="white-space:nowrap"><span style="display:inline-block;width:9px;height:9px;'
                'border-radius:50%;background:#ffd400;border:1px solid #111"></span> now (playback)</span>')
    return f'<div class="sq-legend" style="font-size:0.75em;line-height:1.5">{"".join(rows)}</div>'


CONVERGENCE_FLOOR = 1e-12  # [-] the log axis's lowest decade (a converged run reaches ~1e-10)


def convergence(t: NDArray[np.float64], xperp: NDArray[np.float64], I: NDArray[np.float64],
                y: NDArray[np.float64]) -> PlotData:
    """Closed-loop convergence against time: log10 |x_perp| and log10 |y| on the left axis (decades as
    integers, so that convergence below 1e-3 stays visible and every tick label is exact; zeros at the
    floor), I (signed) on its own right axis, scaled by a power of ten named in its legend entry."""
    xp, yn = (np.log10(np.maximum(np.abs(np.asarray(v, float)), CONVERGENCE_FLOOR)) for v in (xperp, y))
    I = np.asarray(I, float)
    both = np.concatenate([xp[np.isfinite(xp)], yn[np.isfinite(yn)]])
    lo = float(np.floor(both.min())) if len(both) else -6.0
    hi = float(np.ceil(both.max())) if len(both) else 0.0
    hi = max(hi, lo + 1.0)
    Imax = float(np.nanmax(np.abs(I))) if np.any(np.isfinite(I)) else 0.0
    k = int(np.floor(np.log10(Imax))) if Imax > 0 else 0
    Is = I / 10.0 ** k
    Ir = nice_ceil(Imax / 10.0 ** k) if Imax > 0 else 1.0
    t = np.asarray(t, float)
    scales: dict[str, uplot.Scale] = {
        "x": {"time": False, "auto": False, "range": nice_range(float(np.nanmin(t)), float(np.nanmax(t)))
              if len(t) else [0.0, 1.0]},
        "y": {"auto": False, "range": [lo, hi]},
        "I": {"auto": False, "range": [-Ir, Ir]}}
    unit = f" [1e{k}]" if k else ""
    return PlotData((t, xp, Is, yn),
                    ({"label": "t [s]"}, {"label": "log10 |x_perp|", "stroke": "#d62728", "width": 2, "scale": "y"},
                     {"label": f"I{unit} (right axis)", "stroke": "#1f77b4", "width": 2, "scale": "I"},
                     {"label": "log10 |y|", "stroke": "#2ca02c", "width": 2, "scale": "y"}), scales)
