"""The comparison's table (markdown) and figures (PNG) from :func:`semiquad.compare.study.study`'s dict."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from semiquad.atomic_write import atomic_write


def _roa_cell(roa: dict[str, Any]) -> str:
    """How many of the 4n directions converge at the largest offset tried, and the mean converging share."""
    pos, neg, top = (np.asarray(roa[k]) for k in ("positive", "negative", "max_offset"))
    share = float(np.mean(np.r_[pos, neg] / np.r_[top, top]))
    full = int(np.sum(pos >= top) + np.sum(neg >= top))
    return f"{share:.2f} ({full}/{2 * pos.size})"


def summary_table(result: dict[str, Any]) -> str:
    """One row per set and controller: the study's headline numbers."""
    head = ("| set | controller | ROA share (full) | largest multiplier | peak / RMS torque [N m] | "
            "mismatch +-2 % / +-10 %: settled (stayed ok) | noise tolerated [rad] | design [ms] 1 thread / default | "
            "call [us] 1 thread / default |")
    rows = [head, "|" + "---|" * 9]
    for name, s in result["sets"].items():
        for row in s["controllers"].values():
            ref = row["reference"]
            mm = " / ".join(f"{100 * m['share']:.0f} % ({100 * m['ok_share']:.0f} %)" for m in row["mismatch"])
            d, c = row["design_time"], row["call_time"]
            rows.append(
                f"| {name} | {row['label']} | {_roa_cell(row['roa'])} | {row['rate']:.3g}"
                f"{'' if not row['autonomous'] else ' (+1)'} | {ref['peak_torque']:.3g} / {ref['rms_torque']:.3g} | "
                f"{mm} | {row['noise']['tolerated']:g} | {1e3 * d['one_thread']:.0f} / {1e3 * d['default']:.0f} | "
                f"{1e6 * c['one_thread']:.0f} / {1e6 * c['default']:.0f} |")
    return "\n".join(rows)


def roa_table(result: dict[str, Any]) -> str:
    """Per coordinate, +a / -b for every set and controller (the region-of-attraction table)."""
    cols, tabs = [], []
    for name, s in result["sets"].items():
        for row in s["controllers"].values():
            cols.append(f"{name} {row['label']}")
            tabs.append(row["roa"])
    rows = ["| offset | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for i, lab in enumerate(tabs[0]["labels"]):
        rows.append(f"| {lab} | " + " | ".join(f"+{t['positive'][i]:.2g} / -{t['negative'][i]:.2g}" for t in tabs)
                    + " |")
    return "\n".join(rows)


def markdown(result: dict[str, Any], command: str) -> str:
    st = result["settings"]
    dist = st["disturbance"]
    return "\n".join([
        f"Command: `{command}`; wall time {result['wall_time']:.0f} s; load (/proc/loadavg) before "
        f"`{result['load_before']}`, after `{result['load_after']}`; default BLAS threads "
        f"{result['blas_threads_default']}.",
        "",
        summary_table(result),
        "",
        f"ROA share: the mean of (largest converging offset / largest tried) over the 4n directions of "
        f"`joint_offset_limits` ({st['roa_bisections']} bisections, {st['roa_periods']:g} periods, converged = 'ok' "
        "and distance to the orbit < 1e-2); (full): directions converging at the largest offset tried. "
        "Largest multiplier: of the full closed loop's period map (central differences), without the tangent's "
        "1 for the autonomous laws ('(+1)'). Torque: from "
        f"{dist[0]} + {dist[1]:g}, over {st['reference_periods']:g} periods. Mismatch: share of "
        f"{st['mismatch_samples']} robots per size whose loop stays 'ok' and within {st['settle_tol']:g} of the "
        f"nominal orbit over the last of {st['mismatch_periods']:g} periods (in brackets: stayed 'ok', on any "
        "orbit). Noise: the largest std on q "
        f"(10 times on dq) at which every seed stays within {st['settle_tol']:g}, controller sampled every "
        f"{1e3 * st['control_period']:g} ms.",
        "",
        roa_table(result),
        "",
    ])


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figures(result: dict[str, Any], outdir: Path) -> list[Path]:
    """compare_distance.png (reference run), compare_torque.png, compare_roa.png, compare_multipliers.png."""
    plt = _plt()
    out = []
    sets = list(result["sets"])
    for what in ("distance", "torque"):
        fig, ax = plt.subplots(1, len(sets), figsize=(6 * len(sets), 3.8), squeeze=False)
        for j, name in enumerate(sets):
            for row in result["sets"][name]["controllers"].values():
                ref = row["reference"]
                t = np.asarray(ref["t"])
                if what == "distance":
                    ax[0, j].semilogy(t, np.maximum(np.asarray(ref["distance"]), 1e-9), label=row["label"])
                else:
                    u = np.asarray(ref["u"])
                    ax[0, j].plot(t, np.abs(u).max(axis=1) if u.size else t * np.nan, lw=0.8, label=row["label"])
            ax[0, j].set(xlabel="t [s]", ylabel="distance to the orbit" if what == "distance" else "max |u_i| [N m]",
                         title=f"{name}: from {result['settings']['disturbance'][0]} + "
                               f"{result['settings']['disturbance'][1]:g}")
            ax[0, j].legend(fontsize=7)
        fig.tight_layout()
        p = outdir / f"compare_{what}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        out.append(p)
    fig, ax = plt.subplots(1, len(sets), figsize=(7 * len(sets), 3.8), squeeze=False)
    for j, name in enumerate(sets):
        rows = list(result["sets"][name]["controllers"].values())
        labels = rows[0]["roa"]["labels"]
        x = np.arange(len(labels))
        w = 0.8 / len(rows)
        for i, row in enumerate(rows):
            r = row["roa"]
            ax[0, j].bar(x + i * w, r["positive"], w, label=row["label"])
            ax[0, j].bar(x + i * w, -np.asarray(r["negative"]), w, color=ax[0, j].patches[-1].get_facecolor())
        ax[0, j].set_xticks(x + 0.4 - w / 2, labels)
        ax[0, j].set(ylabel="largest converging offset", title=f"{name}: region of attraction per coordinate")
        ax[0, j].legend(fontsize=7)
    fig.tight_layout()
    p = outdir / "compare_roa.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append(p)
    fig, ax = plt.subplots(figsize=(6, 3.8))
    k = 0
    for name in sets:
        for row in result["sets"][name]["controllers"].values():
            mu = np.maximum(np.asarray(row["multipliers_abs"]), 1e-12)
            ax.semilogy(np.full(mu.size, k), mu, "o", ms=4)
            k += 1
    ax.set_xticks(range(k), [f"{n}\n{r['label']}" for n in sets for r in result["sets"][n]["controllers"].values()],
                  fontsize=6, rotation=30)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set(ylabel="|Floquet multiplier| of the period map")
    fig.tight_layout()
    p = outdir / "compare_multipliers.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    out.append(p)
    return out


def write(result: dict[str, Any], outdir: str | Path, command: str) -> list[Path]:
    """results.json, table.md and the figures in ``outdir`` (created)."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "results.json", json.dumps(result, indent=1))
    atomic_write(out / "table.md", markdown(result, command))
    return [out / "results.json", out / "table.md", *figures(result, out)]


__all__ = ["figures", "markdown", "roa_table", "summary_table", "write"]
