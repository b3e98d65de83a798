"""uPlot data builders: plain numpy in, ``(data, series)`` tuples out, no viser calls.

uPlot (mode 1) draws every series against one ascending x array. The phase portrait's closed
orbits are therefore drawn branch by branch: each branch dtheta(theta) is one series on a shared
sorted theta grid that includes every branch's end points (the turning points, where dtheta = 0),
NaN outside the branch. A vertical switching surface theta = theta_s is two grid points at theta_s.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from semiquad.vhc.portrait import OrbitCurve
from studio.design import Design
from studio.pipeline import NEIGHBOURS, FastResult

if TYPE_CHECKING:
    from viser import uplot

PALETTE = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
Data = tuple[NDArray[np.float64], ...]


@dataclass(frozen=True)
class PlotData:
    """One chart's update: the arrays (x first), the matching series configs and the scales."""

    data: Data
    series: tuple[uplot.Series, ...]
    scales: dict[str, uplot.Scale] | None = None


X_LINEAR: dict[str, uplot.Scale] = {"x": {"time": False}}  # uPlot's x scale is a time axis by default
_NICE = (1.0, 1.25, 1.6, 2.0, 2.5, 3.2, 4.0, 5.0, 6.4, 8.0, 10.0)


def nice_ceil(v: float) -> float:
    """The smallest value of the 1-1.25-1.6-2-2.5-3.2-4-5-6.4-8 series (times a power of ten) >= v > 0."""
    e = 10.0 ** np.floor(np.log10(v))
    return next(float(m * e) for m in _NICE if m * e >= v * (1 - 1e-12))


def nice_range(lo: float, hi: float) -> list[float]:
    """[lo, hi] widened outwards to multiples of a tenth of a nice span, so that small edits keep the
    same range (a new range rebuilds the chart in the page); never NaN, never empty."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return [0.0, 1.0]
    if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):
        pad = 0.5 if lo == 0 else 0.1 * abs(lo)
        lo, hi = lo - pad, hi + pad
    step = nice_ceil(hi - lo) / 10.0
    return [float(np.floor(lo / step) * step), float(np.ceil(hi / step) * step)]


def fitted_scales(data: Data, *, y: list[float] | None = None) -> dict[str, uplot.Scale]:
    """Fixed x and y scales that fit the finite data (uPlot in viser keeps a chart's first scales on
    data updates, so a chart created empty would keep NaN scales and draw nothing)."""
    x = np.asarray(data[0], dtype=float)
    xf = x[np.isfinite(x)]
    xr = nice_range(float(xf.min()), float(xf.max())) if len(xf) else [0.0, 1.0]
    if y is None:
        ys = [np.asarray(d, dtype=float).ravel() for d in data[1:]]
        v = np.concatenate(ys) if ys else np.zeros(0)
        v = v[np.isfinite(v)]  # every column's finite values at once
        y = nice_range(float(v.min()), float(v.max())) if len(v) else [0.0, 1.0]
    return {"x": {"time": False, "auto": False, "range": xr}, "y": {"auto": False, "range": y}}


def symmetric_scales(ymax: float, xlo: float = 0.0, xhi: float = 1.0) -> dict:
    """x fixed to [xlo, xhi] widened to a nice range; y fixed to [-y, y] (uPlot's auto range does not
    skip NaN gaps), with y rounded up to a 1-2-5 step so that small edits keep the same scales (new
    scales rebuild the chart in the page)."""
    if not (np.isfinite(ymax) and ymax > 0):
        ymax = 1.0
    y = nice_ceil(ymax)
    return {"x": {"time": False, "auto": False, "range": nice_range(xlo, xhi)}, "y": {"auto": False, "range": [-y, y]}}


def _color(k: int) -> str:
    return PALETTE[k % len(PALETTE)]


def front_segments(design: Design) -> list[int]:
    return [i for i, s in enumerate(design.segments) if not s.mirrored]


def front_set_names(design: Design) -> list[str]:
    out: list[str] = []
    for i in front_segments(design) or [0]:
        if design.segments[i].set not in out:
            out.append(design.segments[i].set)
    return out


def set_colors(design: Design) -> dict[str, str]:
    names = [s.name for s in design.sets] + [f[0] for f in design.fixed_sets]
    return {n: _color(k) for k, n in enumerate(names)}


# --- phase portrait ------------------------------------------------------------------------------

FIELD_LABEL = "field of eq. (12) (dot: arrow head)"
FIELD_RGBA = "rgba(90,90,90,0.75)"
FIELD_GRID = (7, 4)  # arrows along theta, along dtheta


def field_arrows(fast: FastResult, lo: float, hi: float, ymax: float) -> NDArray[np.float64]:
    """Direction arrows (k, 2 ends, (theta, dtheta)) of eq. (12) of the first front set:
    d/dt (theta, dtheta) = (dtheta, -(beta dtheta^2 + gamma) / alpha), on a grid inside the chart, each
    of one length on screen (a fraction of the axes' spans). uPlot draws one series against one
    ascending x and joins NaN gaps, so each arrow is a series of its two ends (and the heads one
    series of points); a vertical arrow is tilted by a hair so that its ends have two x values."""
    names = front_set_names(fast.design)
    abg = fast.abg.get(names[0]) if names else None
    if abg is None or not (hi > lo):
        return np.zeros((0, 2, 2))
    xr, yr = hi - lo, 2.0 * ymax
    nx, ny = FIELD_GRID
    th = lo + xr * (np.arange(nx) + 0.5) / nx
    a, b, g = (np.interp(th, fast.theta, c) for c in abg[:3])
    ok = np.isfinite(a) & np.isfinite(b) & np.isfinite(g) & (np.abs(a) >= 1e-12)
    th, a, b, g = th[ok], a[ok], b[ok], g[ok]
    dth = np.broadcast_to(ymax * np.linspace(-0.8, 0.8, ny), (len(th), ny))
    thg = np.broadcast_to(th[:, None], dth.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = dth / xr  # per unit of each axis
        v = -(b[:, None] * dth * dth + g[:, None]) / a[:, None] / yr
        n = np.hypot(u, v)
        keep = np.isfinite(n) & (n != 0)
        u, v = 0.05 * u / n, 0.05 * v / n
    u = np.where(np.abs(u) > 1e-4, u, 1e-4)
    thg, dth, u, v = thg[keep], dth[keep], u[keep], v[keep]
    tail = np.stack([thg - 0.5 * u * xr, dth - 0.5 * v * yr], axis=-1)
    head = np.stack([thg + 0.5 * u * xr, dth + 0.5 * v * yr], axis=-1)
    return np.stack([tail, head], axis=1).astype(float).reshape(-1, 2, 2)


def portrait(fast: FastResult, neighbours: dict[str, list[OrbitCurve]] | None = None) -> PlotData:
    """Phase portrait (theta, dtheta) of the front step: the gait's path segment by segment, each
    set's closed orbit (its return branch), neighbouring orbits, the switching surfaces, equilibria."""
    design = fast.design
    res = fast.gait
    colors = set_colors(design)
    curves: list[tuple[uplot.Series, NDArray[np.float64], NDArray[np.float64]]] = []
    for i in front_segments(design):
        sw = res.segments[i].swing
        curves.append(({"label": f"seg {i}: {design.segments[i].set}", "stroke": colors[design.segments[i].set],
                        "width": 3}, sw.theta, sw.dtheta))
    for name in front_set_names(design):
        seg = next(s for s in res.segments if s.segment.set == name and not s.segment.mirrored) \
            if any(s.segment.set == name and not s.segment.mirrored for s in res.segments) else res.segments[0]
        sw = seg.swing
        curves.append(({"label": f"{name} orbit", "stroke": colors[name], "width": 1, "dash": (6, 4)},
                       sw.theta, -sw.dtheta))
        orbits = (neighbours or {}).get(name, [])
        for k in range(NEIGHBOURS):
            for b in ("upper", "lower"):
                style: uplot.Series = {"label": f"{name} neighbour {k + 1} {b}", "stroke": colors[name] + "55",
                                       "width": 1}
                if k < len(orbits):
                    o = orbits[k]
                    half = len(o.theta) // 2
                    curves.append((style, o.theta[:half], o.dtheta[:half]))
                else:
                    curves.append((style, np.array([]), np.array([])))
    lo, hi = float(fast.theta[0]), float(fast.theta[-1])
    ys = [np.max(np.abs(c[2])) for c in curves if len(c[2])]
    ymax = 1.15 * max(ys) if ys else 1.0
    specials = [float(e.theta) for eqs in fast.equilibria.values() for e in eqs]
    vertical = []
    turning = False
    for w in design.switches:
        if design.segments[w.segment].mirrored:
            continue
        if w.until == "theta":
            vertical.append(float(w.theta_switch))
        else:
            turning = True
    ends = [float(v) for _, t, _ in curves if len(t) for v in (t[0], t[-1])]
    arrows = field_arrows(fast, lo, hi, ymax)
    x = np.concatenate([fast.theta, ends, specials, np.repeat(vertical, 2), arrows.reshape(-1, 2)[:, 0]])
    x = np.sort(x, kind="stable")
    data: list[NDArray[np.float64]] = [x]
    series: list[uplot.Series] = [{"label": "theta [rad]"}]
    blank = np.full((len(curves) + len(arrows) + 1, len(x)), np.nan)  # a column per curve, arrow, heads
    for c, (style, t, y) in enumerate(curves):
        col = blank[c]
        if len(t) >= 2:
            order = np.argsort(t, kind="stable")
            ts, ysorted = t[order], y[order]
            m = (x >= ts[0]) & (x <= ts[-1])
            col[m] = np.interp(x[m], ts, ysorted)
        data.append(col)
        series.append(style)
    sw = np.full(x.shape, np.nan)
    if turning:
        sw[:] = 0.0
    for v in vertical:
        idx = np.flatnonzero(x == v)
        if len(idx) >= 2:
            sw[idx[0]], sw[idx[-1]] = -ymax, ymax
    data.append(sw)
    series.append({"label": "switching surface", "stroke": "#333333", "width": 3})
    heads = blank[-1]
    cols = blank[len(curves):-1]
    if len(arrows) and np.isfinite(x[-1]):  # both ends are points of x: the first equal one of the sorted x
        ia, ib = np.searchsorted(x, arrows[:, 0, 0]), np.searchsorted(x, arrows[:, 1, 0])
    else:
        ia, ib = (np.array([int(np.argmin(np.abs(x - v))) for v in arrows[:, e, 0]], dtype=int) for e in (0, 1))
    rows = np.arange(len(arrows))
    cols[rows, ia] = arrows[:, 0, 1]  # one (row, index) pair per arrow and end: no repeated index
    cols[rows, ib] = arrows[:, 1, 1]  # after the tails, as the heads win where both ends coincide
    for j, v in zip(ib.tolist(), arrows[:, 1, 1].tolist()):  # in order: a later head wins a shared point
        heads[j] = v
    data.extend(cols)
    series += [{"label": FIELD_LABEL if k == 0 else "", "stroke": FIELD_RGBA, "width": 1} for k in range(len(arrows))]
    data.append(heads)
    series.append({"label": "", "stroke": "rgba(0,0,0,0)", "width": 1,
                   "points": {"show": True, "size": 4, "stroke": FIELD_RGBA, "fill": FIELD_RGBA}})
    for stable in (True, False):
        col = np.full(x.shape, np.nan)
        for eqs in fast.equilibria.values():
            for e in eqs:
                if e.stable == stable and lo <= e.theta <= hi:
                    col[np.argmin(np.abs(x - e.theta))] = 0.0
        data.append(col)
        c = "#2ca02c" if stable else "#ff7f0e"
        # a transparent line: canvas skips NaN points, so a visible line would join the markers
        series.append({"label": "stable equilibrium" if stable else "unstable equilibrium",
                       "stroke": "rgba(0,0,0,0)", "width": 1,
                       "points": {"show": True, "size": 10, "stroke": c, "fill": c}})
    return PlotData(tuple(data), tuple(series), symmetric_scales(ymax, float(x[0]), float(x[-1])))


# --- alpha, beta, gamma ----------------------------------------------------------------------------


def coefficient(fast: FastResult, which: int) -> PlotData:
    """alpha (0), beta (1) or gamma (2) of eq. (12) against theta, one series per front-step set."""
    colors = set_colors(fast.design)
    label = ("alpha", "beta", "gamma")[which]
    data = [fast.theta]
    series: list[uplot.Series] = [{"label": "theta [rad]"}]
    for name in front_set_names(fast.design):
        vals = fast.abg.get(name)
        data.append(vals[which] if vals is not None else np.full(fast.theta.shape, np.nan))
        series.append({"label": f"{label} {name}", "stroke": colors.get(name, "#000"), "width": 2})
    return PlotData(tuple(data), tuple(series))


# --- time histories of the whole gait ---------------------------------------------------------------


DECIMATE = 2  # every 2nd sample of each segment (and its last): less to send on every edit


@functools.lru_cache(maxsize=16)
def _keep(k: int) -> NDArray[np.int64]:
    """Every DECIMATE-th index of k samples and the last one (cached; read-only)."""
    idx = np.arange(0, k, DECIMATE)
    if k and idx[-1] != k - 1:
        idx = np.r_[idx, k - 1]
    idx.setflags(write=False)
    return idx


def _time(fast: FastResult) -> NDArray[np.float64]:
    return np.concatenate([s.profile.t[_keep(len(s.profile.t))] for s in fast.gait.segments])


def _stack(fast: FastResult, f) -> NDArray[np.float64]:
    return np.concatenate([np.asarray(f(s.profile), dtype=float)[_keep(len(s.profile.t))]
                           for s in fast.gait.segments])


def same_plot(a: PlotData, b: PlotData) -> bool:
    """Whether two chart updates would draw the same (data equal, NaN where NaN; same series, scales)."""
    if a is b:
        return True
    if len(a.data) != len(b.data) or a.series != b.series or a.scales != b.scales:
        return False
    return all(x.shape == y.shape and np.array_equal(x, y, equal_nan=True) for x, y in zip(a.data, b.data))


def forces(fast: FastResult) -> PlotData:
    """Stance foot reaction Fx, Fy [N] against time over the gait."""
    t = _time(fast)
    return PlotData((t, _stack(fast, lambda p: p.F[:, 0]), _stack(fast, lambda p: p.F[:, 1])),
                    ({"label": "t [s]"}, {"label": "Fx [N]", "stroke": "#d62728", "width": 2},
                     {"label": "Fy [N]", "stroke": "#1f77b4", "width": 2}))


def friction(fast: FastResult) -> PlotData:
    """|Fx| / Fy against the friction coefficient mu."""
    t = _time(fast)
    r = _stack(fast, lambda p: p.friction_ratio)
    r = np.where(np.isfinite(r), r, np.nan)
    return PlotData((t, r, np.full(t.shape, fast.design.mu)),
                    ({"label": "t [s]"}, {"label": "|Fx|/Fy", "stroke": "#2ca02c", "width": 2},
                     {"label": "mu", "stroke": "#d62728", "width": 1, "dash": (6, 4)}))


def torques(fast: FastResult) -> PlotData:
    """Nominal torques tau_2..tau_n (eq. 13) [N m] against time."""
    t = _time(fast)
    n1 = fast.gait.segments[0].profile.tau.shape[1]
    data = [t] + [_stack(fast, lambda p, j=j: p.tau[:, j]) for j in range(n1)]
    series: list[uplot.Series] = [{"label": "t [s]"}]
    series += [{"label": f"tau{j + 2} [N m]", "stroke": _color(j), "width": 2} for j in range(n1)]
    return PlotData(tuple(data), tuple(series))


def swing_height(fast: FastResult) -> PlotData:
    """The swing foot's height [mm] against time (the front foot, then the hind foot)."""
    t = _time(fast)
    return PlotData((t, 1e3 * _stack(fast, lambda p: p.swing_foot[:, 1])),
                    ({"label": "t [s]"}, {"label": "swing foot height [mm]", "stroke": "#9467bd", "width": 2}))


def time_plots(fast: FastResult) -> dict[str, PlotData]:
    """All plots that depend on the fast result only (the portrait is separate)."""
    return {
        "alpha": coefficient(fast, 0), "beta": coefficient(fast, 1), "gamma": coefficient(fast, 2),
        "forces": forces(fast), "friction": friction(fast), "torques": torques(fast),
        "swing": swing_height(fast),
    }


def empty_plot(labels: tuple[str, ...]) -> PlotData:
    """A placeholder chart with the given series labels (x first) and two points."""
    x = np.array([0.0, 1.0])
    series: list[uplot.Series] = [{"label": labels[0]}]
    series += [{"label": lab, "stroke": _color(k), "width": 2} for k, lab in enumerate(labels[1:])]
    return PlotData(tuple([x] + [np.full(2, np.nan) for _ in labels[1:]]), tuple(series))


def recording_vs_reduced(t: NDArray[np.float64], q: NDArray[np.float64],
                         compared: list[tuple[NDArray[np.float64], NDArray[np.float64]]]) -> PlotData:
    """Recorded joint angles q_j(t) (solid) and the reduced dynamics' q_j (dashed) over the recording.

    ``compared``: per segment, (times (k,), angles (k, n)) of the integrated reduced dynamics; they are
    drawn on the recording's times within each segment's compared span (NaN elsewhere).
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    n = q.shape[1]
    red = np.full(q.shape, np.nan)
    for tc, qc in compared:
        if len(tc) < 2:
            continue
        m = (t >= tc[0]) & (t <= tc[-1])
        for j in range(n):
            red[m, j] = np.interp(t[m], tc, qc[:, j])
    data = [t] + [q[:, j] for j in range(n)] + [red[:, j] for j in range(n)]
    series: list[uplot.Series] = [{"label": "t [s]"}]
    series += [{"label": f"q{j + 1} recorded", "stroke": _color(j), "width": 2} for j in range(n)]
    series += [{"label": f"q{j + 1} reduced", "stroke": _color(j), "width": 1, "dash": (5, 4)} for j in range(n)]
    return PlotData(tuple(data), tuple(series))


def walk_steps(steps: list[dict]) -> PlotData:
    """Per step of a walk: step length [cm] on the left axis (scale 'y') and single-support time [s]
    on the right (scale 'T'), one unit per axis, each with its nominal value from the gait (dashed)
    inside its axis's range, against the step number."""
    k = np.arange(1, len(steps) + 1, dtype=float)

    def col(key: str, f: float = 1.0) -> NDArray[np.float64]:
        return np.array([f * r[key] for r in steps], float)

    L, Ln = col("step_length", 100.0), col("nominal_step_length", 100.0)
    T, Tn = col("single_support_time"), col("nominal_single_support_time")
    if not steps:  # a placeholder of two empty points (uPlot draws no lines)
        k, L, Ln, T, Tn = np.array([1.0, 2.0]), *(np.full(2, np.nan) for _ in range(4))

    def span(*a: NDArray[np.float64]) -> list[float]:
        v = np.concatenate([x[np.isfinite(x)] for x in a])
        return nice_range(float(v.min()), float(v.max())) if len(v) else [0.0, 1.0]

    data = (k, L, Ln, T, Tn)
    series: tuple[uplot.Series, ...] = (
        {"label": "step"},
        {"label": "step length [cm]", "stroke": PALETTE[0], "width": 2, "points": {"show": True}, "scale": "y"},
        {"label": "nominal [cm]", "stroke": PALETTE[0], "width": 1, "dash": (5, 4), "scale": "y"},
        {"label": "single support [s] (right axis)", "stroke": PALETTE[1], "width": 2, "points": {"show": True},
         "scale": "T"},
        {"label": "nominal [s]", "stroke": PALETTE[1], "width": 1, "dash": (5, 4), "scale": "T"},
    )
    scales: dict[str, uplot.Scale] = {
        "x": {"time": False, "auto": False, "range": [0.5, max(1.5, len(steps) + 0.5)]},
        "y": {"auto": False, "range": span(L, Ln)}, "T": {"auto": False, "range": span(T, Tn)}}
    return PlotData(data, series, scales)
