"""``semiquad figures OUTDIR``: this project's versions of the thesis's figures (PNG and SVG).

* Figure 7 / 8: C1 / C2 from rest: gamma(theta) with alpha and beta, the stance force (Fx, Fy) and
  friction ratio over time, and the phase portrait with the set's neighbouring orbits.
* Figure 9: the gait's phase portraits: each set for a range of initial conditions, run for half a
  period, with the switching surface dtheta = 0 drawn thick.
* Figures 13-15 (closed loop) come from :mod:`semiquad.figures.control_figures` when it is available.

Everything is computed from the shipped files (or the files given on the command line).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from semiquad.atomic_write import save_figure
from semiquad.vhc import reduced as rd
from semiquad.vhc.gait import GaitResult, SegmentResult, compute_gait
from semiquad.vhc.gaitfile import load_gait_and_robot
from semiquad.vhc.portrait import orbit_family

log = logging.getLogger(__name__)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, outdir: Path, stem: str) -> list[Path]:
    paths = []
    for ext in ("png", "svg"):
        p = outdir / f"{stem}.{ext}"
        save_figure(fig, p, dpi=130, bbox_inches="tight")
        paths.append(p)
    return paths


def figure_set(result: GaitResult, k: int, outdir: Path, stem: str) -> list[Path]:
    """Figure 7 (k = 0, C1) or 8 (k = 1, C2): gamma, forces, phase portrait of one set."""
    plt = _plt()
    seg = result.segments[k]
    robot, cs, sw, p = seg.robot, seg.constraints, seg.swing, seg.profile
    lo, hi = sorted((sw.theta0, sw.theta_end))
    pad = 0.3 * (hi - lo)
    th = np.linspace(lo - pad, hi + pad, 300)
    a, b, g = rd.coefficients(robot, cs, th).unactuated
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].plot(th, g, label=r"$\gamma(\theta)$", lw=2)
    ax[0].plot(th, a, "--", label=r"$\alpha(\theta)$")
    ax[0].plot(th, b, ":", label=r"$\beta(\theta)$")
    ax[0].axvspan(lo, hi, color="0.9", label="motion")
    ax[0].axhline(0, color="k", lw=0.5)
    ax[0].set_xlabel(r"$\theta$ [rad]")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"{cs.name}: reduced dynamics coefficients")
    t = p.t - p.t[0]
    ax[1].plot(t, p.F[:, 1], label=r"$F_y$ [N]")
    ax[1].plot(t, p.F[:, 0], "r", lw=2.5, label=r"$F_x$ [N]")
    ax1 = ax[1].twinx()
    ax1.plot(t, p.friction_ratio, "g--", label=r"$|F_x|/F_y$")
    ax1.axhline(result.gait.mu, color="g", lw=0.5)
    ax1.set_ylabel(r"$|F_x|/F_y$ (line: $\mu$)")
    ax[1].set_xlabel("t [s] (half period)")
    ax[1].legend(fontsize=8, loc="center left")
    ax[1].set_title("stance foot reaction")
    fam = orbit_family(robot, cs, np.linspace(sw.theta0 - 0.6 * (sw.theta_end - sw.theta0), sw.theta0, 5))
    for o in fam:
        ax[2].plot(o.theta, o.dtheta, color="0.6", lw=0.8)
    ax[2].plot(np.r_[sw.theta, sw.theta[::-1]], np.r_[sw.dtheta, -sw.dtheta[::-1]], "b", lw=2,
               label=f"{cs.name} from rest, T = {sw.period:.4f} s")
    for e in rd.equilibria(robot, cs, lo - pad, hi + pad):
        ax[2].plot(e.theta, 0, "o" if e.stable else "x", color="k",
                   label="equilibrium (stable)" if e.stable else "equilibrium (unstable)")
    ax[2].set_xlabel(r"$\theta$ [rad]")
    ax[2].set_ylabel(r"$\dot\theta$ [rad/s]")
    ax[2].legend(fontsize=8)
    ax[2].set_title("phase portrait")
    fig.tight_layout()
    out = _save(fig, outdir, stem)
    plt.close(fig)
    return out


def figure_gait_portraits(result: GaitResult, outdir: Path, stem: str = "figure9_gait_phase_portraits") -> list[Path]:
    """Figure 9: each step's sets for a range of initial conditions, half a period each, clockwise,
    with the switching surface dtheta = 0 (thick)."""
    plt = _plt()
    steps: dict[bool, list[SegmentResult]] = {}
    for s in result.segments:
        steps.setdefault(s.segment.mirrored, []).append(s)
    fig, axes = plt.subplots(1, len(steps), figsize=(6.5 * len(steps), 4.2), squeeze=False)
    palette = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    color_of = {name: palette[i % len(palette)] for i, name in enumerate(result.gait.sets)}
    for ax, (mirrored, segs) in zip(axes[0], steps.items()):
        for s in segs:
            c = color_of[s.segment.set]
            sw = s.swing
            span = sw.theta_end - sw.theta0
            for th0 in np.linspace(sw.theta0 - 0.5 * span, sw.theta0 + 0.3 * span, 7):
                try:
                    o = rd.half_swing(s.robot, s.constraints, float(th0), samples=81)
                except rd.ReducedDynamicsError:
                    continue
                if o.end == "turning":
                    ax.plot(o.theta, o.dtheta, color=c, lw=0.7, alpha=0.6)
            ax.plot(sw.theta, sw.dtheta, color=c, lw=2.2,
                    label=f"{s.label}: {sw.theta0:.4f} -> {sw.theta_end:.4f} rad, {sw.duration:.3f} s")
        lo = min(min(s.swing.theta.min() for s in segs), min(s.swing.theta0 for s in segs))
        hi = max(s.swing.theta.max() for s in segs)
        ax.plot([lo - 0.02, hi + 0.02], [0, 0], "k", lw=3.5, label=r"switching surface $\dot\theta = 0$")
        ax.set_xlabel(r"$\theta$ [rad]")
        ax.set_ylabel(r"$\dot\theta$ [rad/s]")
        ax.set_title("hind step (mirrored)" if mirrored else "front step")
        ax.legend(fontsize=7)
    fig.suptitle(f"{result.gait.name}: period {result.period:.3f} s, step {1e3 * result.step_lengths[0]:.1f} mm")
    fig.tight_layout()
    out = _save(fig, outdir, stem)
    plt.close(fig)
    return out


def render_figures(outdir: str | Path, gait_path: str | Path | None = None,
                   robot_path: str | Path | None = None, notes: list[str] | None = None) -> list[Path]:
    """Render Figures 7, 8, 9 (and 13-15 when the controller is available) into ``outdir``.

    Figures 7 and 8 show the gait's first and second segments (Figure 8 is left out for a gait of
    one segment); Figures 13-15 are the thesis's controller on its C1, for 5-link robots only. What
    is left out is said in ``notes`` (appended to, when given)."""
    notes = [] if notes is None else notes
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    doc, robot = load_gait_and_robot(gait_path, robot_path)
    result = compute_gait(robot, doc.gait)
    paths = figure_set(result, 0, out, "figure7_C1")
    if len(result.segments) > 1:
        paths += figure_set(result, 1, out, "figure8_C2")
    else:
        notes.append("Figure 8 left out: the gait has one segment (Figure 8 shows the second)")
    paths += figure_gait_portraits(result, out)
    try:
        from semiquad.figures.control_figures import render_control_figures
    except ImportError:
        log.info("semiquad.figures.control_figures not available: skipping Figures 13-15")
    else:
        if robot.n == 5:
            paths += render_control_figures(out, robot=robot)
        else:
            notes.append(f"Figures 13-15 left out: they are the thesis's controller on its C1, for a 5-link robot, "
                         f"and this robot has {robot.n} links")
    for note in notes:
        log.info(note)
    return paths
