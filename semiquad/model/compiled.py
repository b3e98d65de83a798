"""The fused one-state functions compiled to machine code (C through the system's compiler, ctypes).

A simulation step of either model needs, for one state, the fused function of
:func:`semiquad.model.symbolic.fused_spec` (pinned: ``dynamics_terms`` = M, C dq, G of eq. 4;
floating: ``step_terms`` = M, h = C dX + G, the feet's Jacobians and (dJ/dt) dX of eq. 23) and a
dense solve; the reduced dynamics of a constraint set need the same terms at many points of one
curve (``sq_reduced_terms``, pinned: alpha, beta, gamma of eqs. 12-13 in one call). This module
prints those sympy expressions as C99 after one common-subexpression pass,
adds a small Gaussian elimination with partial pivoting, compiles the file once with ``cc -O2``
and caches the shared object in the private code cache (verified by SHA-256 before it is loaded,
see :mod:`semiquad.model.cache`).

Why C and not numba (``python -m benchmarks backends``, same fused expressions, one run on the 2-core
machine): numba's one-state call is faster (1.8 us against 2.7 us through ctypes), but its first
compile costs 1.9 s in every process that has not got numba's own cache (pickle files that numba
manages outside this module's hash check) against 0.4 s for gcc once per machine, and a fresh process
spends 0.76 s importing numba against 0.05 s to load the cached library; ctypes is in the standard
library, so the project takes no new dependency (only a C compiler, optional).

Where no C compiler is found (or ``SEMIQUAD_COMPILE=0``), :func:`load_compiled` returns None and the
models use the generated numpy code, which computes the same expressions.
"""

from __future__ import annotations

import ctypes
import logging
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from semiquad.errors import CodegenError
from semiquad.model.cache import private_cache_dir, read_verified, write_verified
from semiquad.model.codegen import load_model_module, source_hash

log = logging.getLogger(__name__)
_lock = threading.Lock()
_loaded: dict[tuple[str, int], CompiledModel | None] = {}
FUSED = {"pinned": "dynamics_terms", "floating": "step_terms"}

#: the C dense solver every compiled kernel of the project shares (gain_kernel, ds_kernel)
DENSE_SOLVE_C = r"""
/* A x = b in place (A row-major n x n, b becomes x); Gaussian elimination, partial pivoting.
   Returns 0, or 1 for a (numerically) singular matrix. */
static int sq_dense_solve(int n, double *A, double *b) {
  for (int k = 0; k < n; ++k) {
    int piv = k;
    double best = fabs(A[k * n + k]);
    for (int i = k + 1; i < n; ++i) {
      double v = fabs(A[i * n + k]);
      if (v > best) { best = v; piv = i; }
    }
    if (!(best > 1e-300)) return 1;
    if (piv != k) {
      for (int j = 0; j < n; ++j) { double t = A[k * n + j]; A[k * n + j] = A[piv * n + j]; A[piv * n + j] = t; }
      double t = b[k]; b[k] = b[piv]; b[piv] = t;
    }
    for (int i = k + 1; i < n; ++i) {
      double f = A[i * n + k] / A[k * n + k];
      if (f == 0.0) continue;
      for (int j = k; j < n; ++j) A[i * n + j] -= f * A[k * n + j];
      b[i] -= f * b[k];
    }
  }
  for (int k = n - 1; k >= 0; --k) {
    double s = b[k];
    for (int j = k + 1; j < n; ++j) s -= A[k * n + j] * b[j];
    b[k] = s / A[k * n + k];
  }
  return 0;
}
"""

_FORWARD = r"""
/* Eq. (4): ddq = M^-1 (B u - C dq - G), B = [0; I]. Returns 0, or 1 if M is singular. */
int sq_forward(const double *q, const double *dq, const double *u, const double *p, double *ddq) {
  double t[NTERMS];
  sq_dynamics_terms(q, dq, p, t);
  for (int i = 0; i < NDOF; ++i) ddq[i] = (i > 0 ? u[i - 1] : 0.0) - t[OFF_Cdq + i] - t[OFF_G + i];
  return sq_dense_solve(NDOF, t + OFF_M, ddq);
}
"""

_REDUCED = r"""
/* alpha = M a, beta = M b + C(q, a) a, gamma = G (3 x NDOF into o) from sq_dynamics_terms' t at (q, a). */
static void sq_abg(const double *t, const double *a, const double *b, double *o) {
  for (int i = 0; i < NDOF; ++i) {
    double ma = 0.0, mb = 0.0;
    for (int j = 0; j < NDOF; ++j) {
      ma += t[OFF_M + i * NDOF + j] * a[j];
      mb += t[OFF_M + i * NDOF + j] * b[j];
    }
    o[i] = ma;
    o[NDOF + i] = mb + t[OFF_Cdq + i];
    o[2 * NDOF + i] = t[OFF_G + i];
  }
}

/* Eqs. (12)-(13) at k points of a constraint set: with q = Phi(theta), d1 = Phi', d2 = Phi'' (each
   k x NDOF, row-major), out (k x 3 x NDOF) holds alpha = M d1, beta = M d2 + C(q, d1) d1, gamma = G. */
void sq_reduced_terms(int k, const double *q, const double *d1, const double *d2, const double *p, double *out) {
  double t[NTERMS];
  for (int s = 0; s < k; ++s) {
    const double *a = d1 + s * NDOF, *b = d2 + s * NDOF;
    double *o = out + s * 3 * NDOF;
    sq_dynamics_terms(q + s * NDOF, a, p, t);
    sq_abg(t, a, b, o);
  }
}
"""

#: the pinned model's fused kinematics of a motion profile (semiquad.model.symbolic)
CURVE = "curve_kinematics"

_CURVE = r"""
/* Everything a motion profile needs at k points of a constraint set, functions of theta only
   (q = Phi, d1 = Phi', d2 = Phi'', each k x NDOF row-major). out (k x (3 NDOF + 10)) holds per point
   alpha, beta, gamma as sq_reduced_terms, then the swing foot P_n (2), its rate J_f d1 (2), the total
   COM (2), the linear momentum's J_m d1 (2) and J_m d2 + (dJ_m/dt)(q, d1) d1 (2), J_m = sum_k m_k J_k:
   on the motion dq = d1 dtheta, ddq = d1 ddtheta + d2 dtheta^2, so the swing foot's velocity is
   J_f d1 dtheta and the stance force (eq. 8) J_m d1 ddtheta + (J_m d2 + dJ_m/dt d1) dtheta^2 + m g e_y. */
void sq_curve_terms(int k, const double *q, const double *d1, const double *d2, const double *p, double *out) {
  double t[NTERMS], u[NKIN];
  const int w = 3 * NDOF + 10;
  for (int s = 0; s < k; ++s) {
    const double *qs = q + s * NDOF, *a = d1 + s * NDOF, *b = d2 + s * NDOF;
    double *o = out + s * w;
    sq_dynamics_terms(qs, a, p, t);
    sq_curve_kinematics(qs, a, p, u);
    sq_abg(t, a, b, o);
    double *r = o + 3 * NDOF;
    for (int c = 0; c < 2; ++c) {
      double fa = 0.0, pa = 0.0, pb = 0.0;
      for (int j = 0; j < NDOF; ++j) {
        fa += u[OFFK_Jfoot + c * NDOF + j] * a[j];
        pa += u[OFFK_Jmom + c * NDOF + j] * a[j];
        pb += u[OFFK_Jmom + c * NDOF + j] * b[j];
      }
      r[c] = u[OFFK_foot + c];
      r[2 + c] = fa;
      r[4 + c] = u[OFFK_com + c];
      r[6 + c] = pa;
      r[8 + c] = pb + u[OFFK_Jdmom + c];
    }
  }
}
"""

_CONTACT = r"""
/* Eq. (23)/(24): [M A^T; A 0] [ddX; lam] = -[h - tau; Adot dX] for the feet in mask (1 hind, 2 front);
   out = [ddX (7), F_hind (2), F_front (2)], F = -lam. Returns 0, or 1 if the system is singular. */
int sq_contact_solve(const double *q, const double *dq, const double *u, const double *p, int mask,
                     double *out) {
  double t[NTERMS], K[121], b[11];
  int feet[2], k = 0;
  sq_step_terms(q, dq, p, t);
  if (mask & 1) feet[k++] = 0;
  if (mask & 2) feet[k++] = 1;
  const int n = 7 + 2 * k;
  for (int i = 0; i < n * n; ++i) K[i] = 0.0;
  for (int i = 0; i < 7; ++i) {
    for (int j = 0; j < 7; ++j) K[i * n + j] = t[OFF_M + 7 * i + j];
    b[i] = -(t[OFF_h + i] - (i >= 3 ? u[i - 3] : 0.0));
  }
  for (int f = 0; f < k; ++f) {
    for (int c = 0; c < 2; ++c) {
      const int r = 7 + 2 * f + c, row = 2 * feet[f] + c;
      for (int j = 0; j < 7; ++j) { K[r * n + j] = t[OFF_J + 7 * row + j]; K[j * n + r] = K[r * n + j]; }
      b[r] = -t[OFF_Jd + row];
    }
  }
  int err = sq_dense_solve(n, K, b);
  for (int i = 0; i < 7; ++i) out[i] = b[i];
  for (int i = 7; i < 11; ++i) out[i] = 0.0;
  for (int f = 0; f < k; ++f) { out[7 + 2 * feet[f]] = -b[7 + 2 * f]; out[8 + 2 * feet[f]] = -b[8 + 2 * f]; }
  return err;
}
"""


Layout = dict[str, tuple[int, tuple[int, ...]]]


def layout_of(parts) -> Layout:
    """Block label -> (offset, shape) in a fused function's flat output."""
    layout, off = {}, 0
    for label, shape in parts:
        layout[label] = (off, tuple(shape))
        off += int(np.prod(shape, dtype=int))
    return layout


def _render_fused(spec, syms) -> list[str]:
    """One fused spec as ``void sq_<name>(q, dq, p, out)`` after one common-subexpression pass."""
    import sympy as sp
    from sympy.printing.c import C99CodePrinter

    repl, reduced = sp.cse(list(spec.exprs), symbols=sp.numbered_symbols("x"))
    pr = C99CodePrinter()
    lines = [f"/* {spec.doc} */",
             f"void sq_{spec.name}(const double *q, const double *dq, const double *p, double *out) {{"]
    used = set().union(*(e.free_symbols for e in spec.exprs))
    for arr, names in (("q", syms.q), ("dq", syms.dq), ("p", syms.params)):
        lines += [f"  const double {s} = {arr}[{i}];" for i, s in enumerate(names) if s in used]
    lines += [f"  const double {s} = {pr.doprint(e)};" for s, e in repl]
    lines += [f"  out[{k}] = {pr.doprint(e)};" for k, e in enumerate(reduced)]
    return lines + ["}"]


def render_c(kind: str, n: int) -> str:
    """C source of a model's fused function and its solver (see the module docstring); the pinned
    model also gets the curve kernels (``sq_reduced_terms``, ``sq_curve_terms``)."""
    from semiquad.model import symbolic

    specs = {s.name: s for s in symbolic.derive(kind, n)}
    spec = specs[FUSED[kind]]
    ndof = 7 if kind == "floating" else n
    syms = symbolic.pinned_symbols(n, ndof=ndof)
    layout = layout_of(spec.parts)
    off = sum(int(np.prod(s, dtype=int)) for _, s in layout.values())
    lines = [
        f"/* Generated by semiquad.model.compiled for the {kind} model, n = {n}. Do not edit. */",
        "#include <math.h>",
        "#ifndef M_PI",
        "#define M_PI 3.14159265358979323846",
        "#endif",
        f"#define NDOF {ndof}",
        f"#define NTERMS {off}",
        *(f"#define OFF_{label} {o}" for label, (o, _) in layout.items()),
        DENSE_SOLVE_C,
        *_render_fused(spec, syms),
    ]
    if kind == "pinned":
        kin = specs[CURVE]
        klayout = layout_of(kin.parts)
        lines += [f"#define NKIN {sum(int(np.prod(s, dtype=int)) for _, s in klayout.values())}",
                  *(f"#define OFFK_{label} {o}" for label, (o, _) in klayout.items()),
                  *_render_fused(kin, syms), _FORWARD + _REDUCED + _CURVE]
    else:
        lines.append(_CONTACT)
    return "\n".join(lines) + "\n"


def compiler() -> str | None:
    """The C compiler to use ($CC, cc or gcc), or None if there is none or SEMIQUAD_COMPILE=0."""
    if os.environ.get("SEMIQUAD_COMPILE", "1") == "0":
        return None
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def build_shared_object(cc: str, source: str) -> bytes:
    """Compile ``source`` to a shared object in a private temporary directory; its bytes."""
    with tempfile.TemporaryDirectory(prefix="semiquad-cc-") as d:
        src, lib = Path(d) / "model.c", Path(d) / "model.so"
        src.write_text(source, encoding="utf-8")
        cmd = [cc, "-O2", "-fPIC", "-shared", "-fno-fast-math", "-o", lib.name, src.name, "-lm"]
        # relative paths: a reproducible build
        r = subprocess.run(cmd, cwd=d, capture_output=True, text=True, timeout=300, check=False)
        if r.returncode != 0:
            raise CodegenError(f"compiling the generated model failed ({cc}): {r.stderr.strip()[:500]}")
        return lib.read_bytes()


class CompiledModel:
    """ctypes bindings of one model's compiled library. Thread-safe (buffers are per thread)."""

    def __init__(self, kind: str, path: Path, layout: Layout):
        self.kind = kind
        self.path = path
        self.layout = layout
        self.size = sum(int(np.prod(s, dtype=int)) for _, s in layout.values())
        self._lib = ctypes.CDLL(str(path))
        # No argtypes: every pointer is passed as a prebuilt c_void_p (ctypes' cheapest call), the
        # contact mask as a Python int (C int).
        self._terms = getattr(self._lib, f"sq_{FUSED[kind]}")
        self._terms.restype = None
        self._solve = self._lib.sq_forward if kind == "pinned" else self._lib.sq_contact_solve
        self._solve.restype = ctypes.c_int
        self._reduced = getattr(self._lib, "sq_reduced_terms", None)
        if self._reduced is not None:
            self._reduced.restype = None
        self._curve = getattr(self._lib, "sq_curve_terms", None)
        if self._curve is not None:
            self._curve.restype = None
        self._local = threading.local()

    @staticmethod
    def pointer(p: NDArray[np.float64]) -> ctypes.c_void_p:
        """The pointer to pass for a parameter vector (C-contiguous float64; keep ``p`` alive)."""
        if p.dtype != np.float64 or not p.flags.c_contiguous:
            raise CodegenError(f"parameters: expected a C-contiguous float64 vector, found {p.dtype}")
        return ctypes.c_void_p(p.ctypes.data)

    def _buffers(self, ndof: int):
        b = getattr(self._local, "b", None)
        if b is None:
            arrays = [np.zeros(ndof), np.zeros(ndof), np.zeros(ndof), np.zeros(max(self.size, 11))]
            b = self._local.b = (arrays, [ctypes.c_void_p(a.ctypes.data) for a in arrays])
        return b

    def terms(self, q: NDArray[np.float64], dq: NDArray[np.float64], p: ctypes.c_void_p) -> NDArray[np.float64]:
        """The fused output (flat, a fresh array) for one state; ``p`` from :meth:`pointer`."""
        (bq, bdq, _, out), (aq, adq, _, aout) = self._buffers(q.shape[-1])
        bq[:] = q
        bdq[:] = dq
        self._terms(aq, adq, p, aout)
        return out[: self.size].copy()

    def solve(self, q, dq, u, p: ctypes.c_void_p, mask: int = 0) -> NDArray[np.float64] | None:
        """Pinned: ddq (n,); floating: [ddX, F_hind, F_front] (11,). None if the matrix is singular.

        ``u``: (n-1,) or (4,) joint torques [N m], None = 0; ``mask``: floating feet (1 hind, 2 front).
        """
        (bq, bdq, bu, out), (aq, adq, au, aout) = self._buffers(q.shape[-1])
        bq[:] = q
        bdq[:] = dq
        m = q.shape[-1] - 1 if self.kind == "pinned" else 4
        if u is None:
            bu[:m] = 0.0
        else:
            bu[:m] = u
        if self.kind == "pinned":
            err = self._solve(aq, adq, au, p, aout)
            res = out[: q.shape[-1]].copy()
        else:
            err = self._solve(aq, adq, au, p, int(mask), aout)
            res = out[:11].copy()
        return None if err else res

    def reduced_terms(self, q: NDArray[np.float64], d1: NDArray[np.float64], d2: NDArray[np.float64],
                      p: ctypes.c_void_p) -> NDArray[np.float64]:
        """Pinned only: alpha, beta, gamma of eqs. (12)-(13) at k points, shape (k, 3, n), from
        q = Phi, d1 = Phi', d2 = Phi'' (each (k, n)); one call into C for the whole batch."""
        q, d1, d2 = (np.ascontiguousarray(a, dtype=np.float64) for a in (q, d1, d2))
        k, n = q.shape
        out = np.empty((k, 3, n))
        if self._reduced is None:
            raise CodegenError(f"the compiled {self.kind} model has no reduced-terms kernel (pinned only)")
        self._reduced(ctypes.c_int(k), ctypes.c_void_p(q.ctypes.data), ctypes.c_void_p(d1.ctypes.data),
                      ctypes.c_void_p(d2.ctypes.data), p, ctypes.c_void_p(out.ctypes.data))
        return out


    def curve_terms(self, q: NDArray[np.float64], d1: NDArray[np.float64], d2: NDArray[np.float64],
                    p: ctypes.c_void_p) -> NDArray[np.float64]:
        """Pinned only: the per-point terms of ``sq_curve_terms`` (see its comment), shape (k, 3 n + 10),
        from q = Phi, d1 = Phi', d2 = Phi'' (each (k, n)); one call into C for the whole batch."""
        q, d1, d2 = (np.ascontiguousarray(a, dtype=np.float64) for a in (q, d1, d2))
        k, n = q.shape
        out = np.empty((k, 3 * n + 10))
        if self._curve is None:
            raise CodegenError(f"the compiled {self.kind} model has no curve-terms kernel (pinned only)")
        self._curve(ctypes.c_int(k), ctypes.c_void_p(q.ctypes.data), ctypes.c_void_p(d1.ctypes.data),
                    ctypes.c_void_p(d2.ctypes.data), p, ctypes.c_void_p(out.ctypes.data))
        return out


def load_compiled(kind: str, n: int) -> CompiledModel | None:
    """The compiled model for a kind and size (built and cached on first use), or None without a compiler.

    A failed build logs a warning and returns None (the numpy path is used). A cache directory writable
    by others raises CodegenError.
    """
    key = (kind, n)
    with _lock:
        if key in _loaded:
            return _loaded[key]
        cc = compiler()
        model = None
        if cc is None:
            log.info("no C compiler found: the %s model uses the numpy code", kind)
        else:
            path = private_cache_dir() / f"{kind}_n{n}_{source_hash(kind, n, ('compiled.py',))}.so"
            try:
                layout = layout_of(load_model_module(kind, n).PARTS[FUSED[kind]])
                if read_verified(path) is None:
                    log.info("compiling the %s model for n = %d (cached at %s)", kind, n, path)
                    write_verified(path, build_shared_object(cc, render_c(kind, n)))
                model = CompiledModel(kind, path, layout)
            except (CodegenError, OSError, subprocess.SubprocessError) as e:
                log.warning("the compiled %s model is unavailable (%s); using the numpy code", kind, e)
        _loaded[key] = model
        return model
