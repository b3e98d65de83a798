"""Figure of the MuJoCo robustness study: success vs perturbation size.

Takes the reports of :func:`semiquad.engine.robustness.robustness` (JSON-ready dicts, one per size)
and plots, against the size of the mismatch (+-size on masses, inertias, COMs), the share of robots
that walked all their steps and the share that reached the first touchdown.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from semiquad.atomic_write import save_figure
from semiquad.errors import InputError

#: The reports cannot be drawn (none given, or not robustness reports). (the InputError stage's class
#: itself)
FigureError = InputError


#: largest robustness report read [bytes]
MAX_REPORT_BYTES = 16 * 1024 * 1024


def load_report(path: str | Path) -> Any:
    """A ``semiquad robustness --json`` report read through the input boundary (a regular file of at
    most :data:`MAX_REPORT_BYTES`, strict JSON but for NaN, nesting <= 32); :func:`check_reports` checks its fields."""
    from semiquad import inputs

    raw = inputs.read_bytes(path, limit=MAX_REPORT_BYTES, what="robustness report", error=FigureError)
    return inputs.loads_json(raw, source=str(path), error=FigureError, nonfinite=True)  # NaN: no samples


def _is_number(v: Any, lo: float, hi: float) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and lo <= v <= hi


def check_reports(reports: Sequence[Any]) -> None:
    """Raise :class:`FigureError` unless ``reports`` are one or more robustness reports."""
    if not reports:
        raise FigureError("expected at least one robustness report (semiquad robustness --json), found none")
    for i, r in enumerate(reports):
        if not (isinstance(r, dict) and isinstance(r.get("settings"), dict) and "size" in r["settings"]
                and "success_rate" in r and "first_touchdown_rate" in r):
            found = sorted(r) if isinstance(r, dict) else type(r).__name__
            raise FigureError(f"report {i}: expected a robustness report with settings.size, success_rate and "
                              f"first_touchdown_rate, found {found}")
        for key, v, lo, hi in (("settings.size", r["settings"]["size"], 0.0, 1e6),
                               ("success_rate", r["success_rate"], 0.0, 1.0),
                               ("first_touchdown_rate", r["first_touchdown_rate"], 0.0, 1.0)):
            if not _is_number(v, lo, hi):
                raise FigureError(f"report {i}: {key}: expected a number in [{lo:g}, {hi:g}], found {v!r}")


def robustness_figure(reports: Sequence[dict[str, Any]], path: str | Path):
    """Write the figure to ``path`` (PNG or SVG by suffix); returns the path.

    Raises:
        FigureError: no reports, or a report without the study's settings and rates.
    """
    check_reports(reports)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reps = sorted(reports, key=lambda r: r["settings"]["size"])
    x = [100 * r["settings"]["size"] for r in reps]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(x, [100 * r["success_rate"] for r in reps], "o-", label="walked all steps")
    ax.plot(x, [100 * r["first_touchdown_rate"] for r in reps], "s--", label="reached the first touchdown")
    ax.set_xlabel("mismatch of masses, inertias, COMs [+- %] (lengths a fifth)")
    ax.set_ylabel("robots [%]")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend()
    steps = reps[0]["settings"]["steps"] if reps else 0
    ax.set_title(f"MuJoCo walk, {reps[0]['samples'] if reps else 0} robots per size, {steps} steps")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
    return Path(path)
