"""Figure: a gait on mismatched robots under perfect tracking, against the size of the mismatch.

For each spread (masses, inertias, COMs +-size, lengths +-size/5; the robustness study's robots),
:func:`semiquad.engine.ideal_study.ideal_tracking_study` of the gait: left, the share of robots whose
every step switched and landed, and the share whose first landing turned within ``absorbed`` [m] of
the ground (the gap the MuJoCo walk absorbed, docs/mujoco.md "The gait under perfect tracking"); right, the median and
the 90th percentile of the first landing's gap [mm] over the robots whose first step got to land.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from semiquad.atomic_write import save_figure
from semiquad.engine.ideal_study import ideal_tracking_study
from semiquad.figures.robustness_figure import FigureError
from semiquad.model.robot import Robot
from semiquad.vhc.gait import GaitResult
from semiquad.vhc.ideal_tracking import GAP_ABSORBED as ABSORBED  # [m]

SIZES = (0.0025, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2)


def ideal_curves(robot: Robot, nominal: GaitResult, sizes: Sequence[float] = SIZES, n: int = 50,
                 absorbed: float = ABSORBED) -> list[dict[str, Any]]:
    """Per size: size, success rate, share of first landings within ``absorbed``, and the first
    landing gap's median and 90th percentile [m] (nan when no first step landed)."""
    if not sizes or any(not (np.isfinite(s) and 0 < s <= 0.5) for s in sizes):
        raise FigureError(f"sizes: expected spreads in (0, 0.5], found {list(sizes)}")
    out = []
    for s in sizes:
        rep = ideal_tracking_study(n, size=float(s), robot=robot, nominal=nominal)
        gaps = np.array([r["landing_gaps_m"][0] for r in rep["rows"] if r["landing_gaps_m"]])
        out.append({
            "size": float(s), "success_rate": rep["success_rate"],
            "landed_within": float(np.sum(gaps <= absorbed)) / rep["samples"],
            "gap_median": float(np.median(gaps)) if gaps.size else float("nan"),
            "gap_p90": float(np.percentile(gaps, 90)) if gaps.size else float("nan"),
        })
    return out


def ideal_tracking_figure(robot: Robot, nominal: GaitResult, path: str | Path, *,
                          sizes: Sequence[float] = SIZES, n: int = 50) -> Path:
    """Write the figure (module docstring) to ``path`` (PNG or SVG by suffix); returns the path."""
    curves = ideal_curves(robot, nominal, sizes, n)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [100 * c["size"] for c in curves]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    a.plot(x, [100 * c["success_rate"] for c in curves], "o-", label="every step switched and landed")
    a.plot(x, [100 * c["landed_within"] for c in curves], "s--",
           label=f"first landing within {1e3 * ABSORBED:g} mm")
    a.set_ylabel("robots [%]")
    a.set_ylim(-5, 105)
    b.plot(x, [1e3 * c["gap_median"] for c in curves], "o-", label="median")
    b.plot(x, [1e3 * c["gap_p90"] for c in curves], "s--", label="90th percentile")
    b.axhline(1e3 * ABSORBED, color="k", lw=0.8, ls=":", label="absorbed in MuJoCo")
    b.set_ylabel("first landing's gap [mm]")
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_xlabel("mismatch [+- %] (lengths a fifth)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(f"{nominal.gait.name or 'gait'} under perfect tracking, {n} robots per size")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return Path(path)
