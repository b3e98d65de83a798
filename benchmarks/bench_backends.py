"""How the compiled backend was chosen: numba on the generated one-state code vs C (gcc, ctypes).

Both compile the same fused 7-DOF ``step_terms`` expressions. Rows: the call of one state, the first
compile in a process, and a process's start-up cost to have the compiled function ready (numba's import
and its own on-disk cache vs loading the cached shared object). Needs numba, which is not a
dependency: without it this module reports nothing. Run: ``python -m benchmarks backends``.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

import semiquad as sq
from benchmarks import per_call
from semiquad.model import compiled


def run() -> list[dict]:
    try:
        import numba
    except ImportError:
        return []
    model = sq.FloatingModel(sq.Robot.load().params)
    lib = model.compiled
    cc = compiled.compiler()
    if lib is None or cc is None:
        return []
    rng = np.random.default_rng(0)
    X, dX = rng.uniform(-3, 3, 7), rng.uniform(-3, 3, 7)
    p = model.params.vector()
    t = time.perf_counter()
    nb = numba.njit(model._gen.step_terms_1)  # the generated module, on purpose
    nb(X, dX, p)
    t_nb_compile = time.perf_counter() - t
    source = compiled.render_c("floating", 5)
    t = time.perf_counter()
    compiled.build_shared_object(cc, source)
    t_cc = time.perf_counter() - t
    np.testing.assert_allclose(nb(X, dX, p), lib.terms(X, dX, lib.pointer(p)), rtol=0, atol=1e-12)
    p_ptr = lib.pointer(p)
    t_nb = per_call(lambda: nb(X, dX, p), k=5000)
    t_c = per_call(lambda: lib.terms(X, dX, p_ptr), k=5000)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import numba"], check=True)
    t_numba_import = time.perf_counter() - t
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", f"import ctypes; ctypes.CDLL({str(lib.path)!r})"], check=True)
    t_ctypes_load = time.perf_counter() - t
    return [
        dict(name="step_terms one state, C via ctypes", value=1e6 * t_c, unit="us",
             baseline="numba njit of the generated one-state code", baseline_value=1e6 * t_nb,
             ratio=t_nb / t_c),
        dict(name="first compile, gcc -O2 (once per machine, cached)", value=t_cc, unit="s",
             baseline="numba first compile (per process without numba's cache)",
             baseline_value=t_nb_compile, ratio=t_nb_compile / t_cc),
        dict(name="fresh process: python + ctypes.CDLL(cached .so)", value=t_ctypes_load, unit="s",
             baseline="fresh process: python + import numba (before its cache is read)",
             baseline_value=t_numba_import, ratio=t_numba_import / t_ctypes_load),
    ]
