"""Studio latencies: in-process slider event to all plot data updated, in the browser slider
change to plot redrawn (Debian chromium, software WebGL), and the command to its first page.

Peers measured in the same run: the library's ``compute_gait`` alone at the studio's sample count
(81) for the in-process edit, the in-process latency for the browser figure, and ``python -c
"import viser"`` for the start. Every timed edit is a design not seen before (the studio's segment
cache would otherwise answer from memory); caches and the generated model are warm before timing;
the in-process rows run with BLAS pinned to one thread and again with the default threads. "All plot
data updated" ends when the fast worker has queued its last chart and status message; the robot's
pose and overlays follow from the background worker in a batch of their own (``studio.publishing``).
"""

from __future__ import annotations

import os
import shutil
import socket
import statistics
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

from semiquad.blas import blas_threads, single_threaded_blas
from studio.headless import ARGS, CHROMIUM

EDITS = 30
WARMUP = 10
BROWSER_EDITS = 10
STARTS = 5
SAMPLES = 81  # what studio.pipeline.compute_fast uses
KEY = "C1.phi0.0"  # a set of both steps: all four segments change (two solved, two mirrored)


def _studio():
    os.environ.setdefault("SEMIQUAD_CACHE", str(Path.home() / ".cache" / "semiquad"))
    import semiquad as sq
    from semiquad.vhc.gaitfile import load_gait
    from studio.app import Studio

    s = Studio(sq.Robot.load(), load_gait(), host="127.0.0.1", port=0, autosave=None, coalesce=0.0,
               with_controller=False)
    assert s.wait_idle(120)
    return s


def _p95(x: list[float]) -> float:
    return float(np.percentile(x, 95))


class _Values:
    """Slider values never used before in this run: v0 +- 0.0002 k, alternating sides."""

    def __init__(self, v0: float):
        self.v0, self.k = v0, 0

    def __call__(self) -> float:
        self.k += 1
        return self.v0 + 0.0002 * self.k * (1 if self.k % 2 else -1)


def in_process(s, values: _Values, edits: int = EDITS) -> tuple[list[float], list[float], list[float]]:
    """(edit -> fast plots published, edit -> background portrait published, compute_gait alone) [s]."""
    from semiquad.vhc.gait import compute_gait

    h = s.all_inputs()[KEY]
    fast, full, lib = [], [], []
    for _ in range(edits):
        t0 = time.perf_counter()
        h.value = values()  # the callback, as a browser event would run it
        assert s.fast.wait_idle(60)
        t1 = time.perf_counter()
        assert s.wait_idle(60)
        t2 = time.perf_counter()
        assert s.published == s.state.revision and not s.stale
        fast.append(t1 - t0)
        full.append(t2 - t0)
        gait = s.state.design.to_gait()
        t3 = time.perf_counter()
        compute_gait(s.robot, gait, samples=SAMPLES)
        lib.append(time.perf_counter() - t3)
    return fast, full, lib


# The chart's options are frozen by the client's state store (no draw hook can be added) and the
# client may rebuild the chart object, so an animation-frame loop started at the key press watches
# whichever chart is registered: the first frame whose chart holds new data is the redraw.
DRAW_HOOK = """(u) => { if (window.__sq) return false;
  window.__sq = {t0: 0, t1: 0};
  const fp = () => { const c = window.__viserTestpoints.uplots[u].chart; let s = 0;
    for (const a of c.data.slice(1)) for (const v of a) if (Number.isFinite(v)) s += v; return s; };
  document.addEventListener('keydown', () => {
    const sq = window.__sq; sq.t0 = performance.now(); sq.t1 = 0; const f0 = fp();
    const tick = () => { if (fp() !== f0) { sq.t1 = performance.now(); } else { requestAnimationFrame(tick); } };
    requestAnimationFrame(tick);
  }, true);
  return true; }"""


def in_browser(s) -> list[float]:
    """Slider key press -> the alpha(theta) chart redrawn with new data [s], in the page's clock; one
    direction only, so that every press is a new design."""
    from playwright.sync_api import sync_playwright

    uuid = s.gui_plots.charts["alpha"]._impl.uuid
    out = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(s.url)
        page.wait_for_function("() => !document.body.innerText.includes('Connecting') && "
                               "!!document.querySelector('canvas')", timeout=60_000)
        page.wait_for_function("(u) => !!(window.__viserTestpoints && window.__viserTestpoints.uplots"
                               " && window.__viserTestpoints.uplots[u])", arg=uuid, timeout=60_000)
        slider = page.locator('[role="slider"]').nth(1)  # C1 phi0 q2
        for k in range(BROWSER_EDITS + 2):  # the first two warm the page up
            page.evaluate(DRAW_HOOK, uuid)
            slider.focus()
            slider.press("ArrowRight")
            page.wait_for_function("() => window.__sq.t1 > window.__sq.t0", timeout=60_000)
            if k >= 2:
                out.append(page.evaluate("() => (window.__sq.t1 - window.__sq.t0) / 1000"))
            assert s.wait_idle(60)  # let the background part finish before the next edit
        browser.close()
    return out


def _free_port() -> int:
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        return int(sk.getsockname()[1])


def studio_command() -> list[str]:
    """``semiquad-studio`` beside this interpreter (else ``python -m studio``, the same entry point)."""
    exe = shutil.which("semiquad-studio", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "studio"]


def first_page(timeout: float = 60.0) -> tuple[float, float]:
    """(command -> first HTTP 200 with the page, command -> its 'SemiQuad Studio: URL' line) [s]."""
    port = _free_port()
    url = f"http://127.0.0.1:{port}/"
    t0 = time.perf_counter()
    proc = subprocess.Popen(studio_command() + ["--no-autosave", "--port", str(port)], stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        page = None
        while page is None:
            if proc.poll() is not None:
                raise RuntimeError(f"the studio exited with {proc.returncode} before serving its page")
            if time.perf_counter() - t0 > timeout:
                raise TimeoutError(f"no page from the studio within {timeout} s")
            try:
                with urllib.request.urlopen(url, timeout=2) as r:
                    if r.status == 200 and b"<html" in r.read().lower():
                        page = time.perf_counter() - t0
            except (urllib.error.URLError, ConnectionError, OSError):
                time.sleep(0.005)
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("SemiQuad Studio:"):
                return page, time.perf_counter() - t0
        raise RuntimeError("the studio did not print its URL")
    finally:
        proc.terminate()
        proc.wait(30)


def python_start(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - t0


def startup_rows() -> list[dict]:
    first_page()  # warm: generated model, compiled code, the OS's file cache
    python_start("import viser")
    pages, built, viser_, bare = [], [], [], []
    for _ in range(STARTS):
        p, b = first_page()
        pages.append(p)
        built.append(b)
        viser_.append(python_start("import viser"))
        bare.append(python_start("pass"))
    med = statistics.median
    return [
        {"name": "studio command -> first page served (median, warm cache)", "value": med(pages), "unit": "s",
         "baseline": "python -c 'import viser' (median)", "baseline_value": med(viser_),
         "ratio": med(pages) / med(viser_), "target": "<= 1.5 s", "python -c pass": med(bare)},
        {"name": "studio command -> studio built, URL printed (median, warm cache)", "value": med(built), "unit": "s",
         "baseline": "python -c 'import viser' (median)", "baseline_value": med(viser_),
         "ratio": med(built) / med(viser_)},
    ]


def _edit_rows(label: str, fast: list[float], full: list[float], lib: list[float]) -> list[dict]:
    med = statistics.median
    return [
        {"name": f"studio edit -> all plot data updated (median, {label})", "value": 1e3 * med(fast), "unit": "ms",
         "baseline": f"compute_gait alone, {SAMPLES} samples (median)", "baseline_value": 1e3 * med(lib),
         "ratio": med(fast) / med(lib), "target": "<= 6 ms"},
        {"name": f"studio edit -> all plot data updated (p95, {label})", "value": 1e3 * _p95(fast), "unit": "ms",
         "baseline": f"compute_gait alone, {SAMPLES} samples (p95)", "baseline_value": 1e3 * _p95(lib),
         "ratio": _p95(fast) / _p95(lib)},
        {"name": f"studio edit -> neighbouring orbits drawn too (median, {label})", "value": 1e3 * med(full),
         "unit": "ms", "baseline": "edit -> fast plots (median)", "baseline_value": 1e3 * med(fast),
         "ratio": med(full) / med(fast)},
    ]


def run() -> list[dict]:
    s = _studio()
    rows: list[dict] = []
    try:
        values = _Values(float(s.state.design.value(KEY)))
        in_process(s, values, WARMUP)
        with single_threaded_blas():
            rows += _edit_rows("BLAS 1 thread", *in_process(s, values))
        rows += _edit_rows(f"BLAS default, {blas_threads()} threads", *in_process(s, values))
        if CHROMIUM.exists():
            fast = [r for r in rows if r["name"].startswith("studio edit -> all plot data updated (median")][0]
            br = in_browser(s)
            rows.append({"name": "browser slider change -> plot redrawn (median)", "value": 1e3 * statistics.median(br),
                         "unit": "ms", "baseline": "in-process edit -> plot data (median, BLAS 1 thread)",
                         "baseline_value": fast["value"], "ratio": 1e3 * statistics.median(br) / fast["value"],
                         "target": "<= 120 ms calm"})
            rows.append({"name": "browser slider change -> plot redrawn (p95)", "value": 1e3 * _p95(br), "unit": "ms"})
    finally:
        s.close()
    rows += startup_rows()
    return rows


if __name__ == "__main__":
    for r in run():
        print(r)
