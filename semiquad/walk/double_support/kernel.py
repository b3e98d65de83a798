"""The double support's control step in C: the controller's command, the force distribution, the RK4 step.

:func:`semiquad.walk.double_support.force_distribution.distribute` costs ~40 numpy calls per control step and the
RK4 step of :func:`semiquad.walk.double_support.controller.simulate_double_support` four contact solves and a
dozen array operations; at 1226 control steps a gait step, that per-call overhead is most of the
walk's time. This module compiles the same arithmetic once, as C (the system's compiler,
cached and hash-verified like :mod:`semiquad.model.compiled`): the distribution (QR factorizations,
max-min internal force, QP data) and the RK4 step of :mod:`semiquad.walk.double_support.distribute_c`, and the
whole command of a controller (reference, tracking error, distribution, torque limits) of
:mod:`semiquad.walk.double_support.command_c`, bound by :mod:`semiquad.walk.double_support.command`.
The QP, where the cone
margin falls short, is solved by DAQP in Python (:func:`~semiquad.walk.double_support.force_distribution.cone_qp`).

The model's functions are called through its own compiled library's symbols, so this source is
small and needs no sympy. :func:`kernel` returns None without a compiler (or model library); the
callers then run the numpy code, which ``tests/test_double_support.py`` checks against this.
Units: forces [N], torques [N m], accelerations [rad/s^2, m/s^2], dt [s].
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import subprocess
import threading
import weakref

import numpy as np
from numpy.typing import NDArray

from semiquad.errors import CodegenError
from semiquad.model.cache import private_cache_dir, read_verified, write_verified
from semiquad.model.compiled import CompiledModel, build_shared_object, compiler
from semiquad.model.floating import FloatingModel
from semiquad.walk.double_support.command_c import COMMAND_C, QP
from semiquad.walk.double_support.distribute_c import DISTRIBUTE_C

log = logging.getLogger(__name__)

SOURCE = DISTRIBUTE_C + COMMAND_C

W_SIZE = 101  # the C workspace's length (see ds_distribute_c)
QP_SIZE = 80  # the QP data's length (W 16, xc 4, C up to 12 x 4, d up to 12)


class DSKernel:
    """ctypes bindings of the compiled double-support step for one model (thread-safe buffers)."""

    def __init__(self, model: FloatingModel, lib_model: CompiledModel, path):
        self._model_lib = ctypes.CDLL(str(lib_model.path))  # the model's symbols, by their C names
        self.lib = ctypes.CDLL(str(path))  # the kernel's library (its command: semiquad.walk.double_support.command)
        self.terms = ctypes.cast(self._model_lib.sq_step_terms, ctypes.c_void_p)
        self._solve = ctypes.cast(self._model_lib.sq_contact_solve, ctypes.c_void_p)
        lay = lib_model.layout
        self.offsets = tuple(int(lay[k][0]) for k in ("M", "h", "J", "Jd"))  # in the step_terms buffer
        self._offsets = [ctypes.c_int(o) for o in self.offsets]
        self.nterms = lib_model.size  # the step_terms buffer's length
        self._p = np.ascontiguousarray(model.params.vector(), dtype=np.float64)
        self.params = CompiledModel.pointer(self._p)  # the model's parameters (c_void_p)
        self._dist = self.lib.sq_ds_distribute
        self._dist.restype = ctypes.c_int
        self._finish = self.lib.sq_ds_finish
        self._finish.restype = None
        self._rk4 = self.lib.sq_ds_rk4
        self._margins = self.lib.sq_ds_margins
        self._limited = self.lib.sq_ds_limited
        self._rk4.restype = ctypes.c_int
        # the compiled command's entry points (semiquad.walk.double_support.command), typed once for every controller
        self.command = self.lib.sq_ds_command
        self.command.restype = ctypes.c_int
        self.command_qp = self.lib.sq_ds_command_qp
        self.command_qp.restype = ctypes.c_int
        self.reference = self.lib.sq_ds_reference
        self.reference.restype = None
        self.reference.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p]
        self._local = threading.local()

    def _buffers(self):
        b = getattr(self._local, "b", None)
        if b is None:
            names = {"X": 7, "dX": 7, "ddXc": 7, "t": self.nterms, "w": W_SIZE, "qp": QP_SIZE, "out": 17,
                     "a": 3, "tau": 4, "x": 14, "u": 4, "xout": 14, "sol0": 11}
            arrays = {k: np.zeros(v) for k, v in names.items()}
            b = self._local.b = (arrays, {k: ctypes.c_void_p(a.ctypes.data) for k, a in arrays.items()})
        return b

    def distribute(self, X, dX, ddXc, mu: float, margin: float):
        """(status, out (17,) or None, QP data (W, xc, C, d) or None): status 0 done, 1 QP needed."""
        arr, ptr = self._buffers()
        arr["X"][:] = X
        arr["dX"][:] = dX
        arr["ddXc"][:] = ddXc
        st = self._dist(self.terms, ptr["X"], ptr["dX"], ptr["ddXc"], self.params, ctypes.c_double(mu),
                        ctypes.c_double(margin), *self._offsets, ptr["t"], ptr["w"], ptr["qp"], ptr["out"])
        if st == 0:
            return 0, arr["out"].copy(), None
        if st == 1:
            return 1, None, qp_data(arr["qp"], 4)
        raise np.linalg.LinAlgError("the double-support distribution met a singular factorization")

    def limited(self, tau_max: NDArray[np.float64], margin: float):
        """The torque-limited branch after this thread's last :meth:`distribute` (``distribute(tau_max=)``):
        (0, out (17,), None) where the limits hold at the tracking acceleration, else (2, None, the
        12-row QP data (W, xc, C, d)); out as :meth:`finish`."""
        arr, ptr = self._buffers()
        arr["tau"][:] = tau_max
        st = self._limited(ptr["w"], ptr["tau"], ctypes.c_double(margin), ptr["qp"], ptr["out"])
        if st == 0:
            return 0, arr["out"].copy(), None
        return 2, None, qp_data(arr["qp"], 12)

    def margins(self, S: NDArray[np.float64], mu: float) -> NDArray[np.float64]:
        """Both feet's cone margins [N] of states S = [X, dX, ddXc] (n, 21), never relaxed: (n, 2)."""
        (_, ptr), S, m = self._buffers(), np.ascontiguousarray(S, dtype=np.float64), np.empty((len(S), 2))
        if self._margins(self.terms, ctypes.c_int(len(S)), ctypes.c_void_p(S.ctypes.data), self.params,
                         ctypes.c_double(mu), *self._offsets, ptr["t"], ptr["w"], ptr["qp"], ptr["out"],
                         ctypes.c_void_p(m.ctypes.data)):
            raise np.linalg.LinAlgError("the double-support distribution met a singular factorization")
        return m

    def finish(self, a: NDArray[np.float64], z: float) -> NDArray[np.float64]:
        """u, F, ddX, margins (17,) from the last :meth:`distribute` of this thread and the QP's (a, z)."""
        arr, ptr = self._buffers()
        arr["a"][:] = a
        self._finish(ptr["w"], ptr["a"], ctypes.c_double(z), ptr["out"])
        return arr["out"].copy()

    def rk4(self, x: NDArray[np.float64], u: NDArray[np.float64], dt: float):
        """(x after dt (14,), [ddX, F_hind, F_front] at x (11,)), or None if a solve failed."""
        arr, ptr = self._buffers()
        arr["x"][:] = x
        arr["u"][:] = u
        if self._rk4(self._solve, ptr["x"], ptr["u"], self.params, ctypes.c_double(dt), ptr["xout"], ptr["sol0"]):
            return None
        return arr["xout"].copy(), arr["sol0"].copy()


def qp_data(qp: NDArray[np.float64], rows: int):
    """(W (4, 4), xc (4,), C (rows, 4), d (rows,)) copied from the C QP data (layout QP of ds_command_c)."""
    c, d = QP["C"], QP["D"]
    return (qp[:16].reshape(4, 4).copy(), qp[16:20].copy(), qp[c:c + 4 * rows].reshape(rows, 4).copy(),
            qp[d:d + rows].copy())


_lock = threading.Lock()
_UNSET = object()
_kernels: weakref.WeakKeyDictionary[FloatingModel, DSKernel | None] = weakref.WeakKeyDictionary()


def _library():
    """The compiled kernel's path (built and cached on first use), or None."""
    cc = compiler()
    if cc is None:
        return None
    key = hashlib.sha256(SOURCE.encode()).hexdigest()[:16]
    path = private_cache_dir() / f"ds_kernel_{key}.so"
    try:
        if read_verified(path) is None:
            log.info("compiling the double-support kernel (cached at %s)", path)
            write_verified(path, build_shared_object(cc, SOURCE))
    except (CodegenError, OSError, subprocess.SubprocessError) as e:
        log.warning("the compiled double-support kernel is unavailable (%s); using numpy", e)
        path = None
    return path


def kernel(model: FloatingModel) -> DSKernel | None:
    """The compiled double-support step of a model (made once per model), or None: no compiler, no
    compiled model, or ``SEMIQUAD_COMPILE=0``."""
    k = _kernels.get(model, _UNSET)
    if k is not _UNSET:  # made before (the control loop's path: no lock)
        return k  # type: ignore[return-value]
    with _lock:
        if model in _kernels:
            return _kernels[model]
        k = None
        lib_model = model.compiled
        if lib_model is not None and all(s in lib_model.layout for s in ("M", "h", "J", "Jd")):
            path = _library()
            if path is not None:
                k = DSKernel(model, lib_model, path)
        _kernels[model] = k
        return k
