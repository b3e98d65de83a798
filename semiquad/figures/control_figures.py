"""Figures 13-15 of this project: the closed loop from a small and a large offset (thesis section 6).

Figure 13: small offset (0.05 rad on q2): theta(t) against the orbit, the (theta, dtheta) phase plot,
distance to the orbit. Figure 14: offset of 1 rad on q2, same panels. Figure 15: the error coordinates
y, dy over time for the large offset, a close-up, and the general integral I(t).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from semiquad.atomic_write import save_figure
from semiquad.control.closed_loop import ClosedLoopRun, simulate, start_state
from semiquad.control.controller import design_controller
from semiquad.model.robot import Robot
from semiquad.vhc.gait import thesis_sets


def _convergence_figure(plt, run: ClosedLoopRun, orbit, title: str):
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ts = np.linspace(0, run.t[-1] if run.t.size else orbit.period, 800)
    ax[0].plot(ts, orbit.at(ts)[0], "k--", lw=1, label="orbit (time)")
    ax[0].plot(run.t, run.q[:, 0], label="closed loop")
    ax[0].set(xlabel="t [s]", ylabel="theta = q1 [rad]", title="phase variable")
    ax[0].legend(fontsize=8)
    ax[1].plot(orbit.theta, orbit.dtheta, "k--", lw=1.5, label="orbit")
    ax[1].plot(run.q[:, 0], run.dq[:, 0], lw=0.8, label="closed loop")
    ax[1].set(xlabel="theta [rad]", ylabel="dtheta [rad/s]", title="(theta, dtheta) plane")
    ax[1].legend(fontsize=8)
    ax[2].semilogy(run.t, np.maximum(run.distance, 1e-12))
    ax[2].set(xlabel="t [s]", ylabel="distance to orbit", title=f"status: {run.status}")
    fig.suptitle(title if run.status == "ok" else f"{title}\n{run.summary}", fontsize=10 if run.reason else None)
    fig.tight_layout()
    return fig


def _error_figure(plt, run: ClosedLoopRun, title: str):
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    m = run.y.shape[1]
    for j in range(m):
        ax[0].plot(run.t, run.y[:, j], label=f"y{j + 2}")
        ax[0].plot(run.t, run.dy[:, j], ":", lw=0.8)
    ax[0].set(xlabel="t [s]", ylabel="y [rad], dy [rad/s] (dotted)", title="error coordinates")
    ax[0].legend(fontsize=8)
    late = run.t > 0.25 * (run.t[-1] if run.t.size else 1.0)
    for j in range(m):
        ax[1].plot(run.t[late], run.y[late, j])
    ax[1].set(xlabel="t [s]", ylabel="y [rad]", title="close-up")
    ax[2].plot(run.t, run.I)
    ax[2].set(xlabel="t [s]", ylabel="I [rad^2/s^2]", title="general integral (eq. 20)")
    fig.suptitle(title if run.status == "ok" else f"{title}\n{run.summary}", fontsize=10 if run.reason else None)
    fig.tight_layout()
    return fig


def render_control_figures(outdir: Path, robot: Robot | None = None, *, periods: float = 4.0) -> list[Path]:
    """Write Figures 13, 14, 15 as PNG and SVG into ``outdir``; returns the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    robot = Robot.load() if robot is None else robot
    ctl = design_controller(robot, thesis_sets()["C1"], 2.895)
    o = ctl.orbit
    n = robot.n
    small = np.zeros(n)
    small[1] = 0.05
    large = np.zeros(n)
    large[1] = 1.0
    run_s = simulate(o, ctl, *start_state(o, q_offset=small), periods=periods)
    run_l = simulate(o, ctl, *start_state(o, q_offset=large), periods=periods)
    figs = {
        "figure13_closed_loop_small_offset": _convergence_figure(plt, run_s, o, "Figure 13: C1, 0.05 rad offset on q2"),
        "figure14_closed_loop_large_offset": _convergence_figure(plt, run_l, o, "Figure 14: C1, 1 rad offset on q2"),
        "figure15_error_coordinates": _error_figure(plt, run_l, "Figure 15: error coordinates, 1 rad offset on q2"),
    }
    paths = []
    for name, fig in figs.items():
        for ext in ("png", "svg"):
            p = outdir / f"{name}.{ext}"
            save_figure(fig, p, dpi=110)
            paths.append(p)
        plt.close(fig)
    return paths
