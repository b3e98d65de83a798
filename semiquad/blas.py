"""BLAS pinned to one thread around small-matrix linear algebra (threadpoolctl).

OpenBLAS starts one thread per core for every call. On matrices of a few dozen rows (``expm``, ``qr``
and ``solve`` of the Riccati and walk code) the threads cost more than they save, and on a loaded
machine they fight over the cores: calls slow down several times. Wrap such work in
:func:`single_threaded_blas`, as a context manager or a decorator::

    from semiquad.blas import single_threaded_blas

    with single_threaded_blas():
        X = scipy.linalg.expm(A)

    @single_threaded_blas()
    def one_shot(...): ...

The limit is process-wide while the block runs (BLAS has no per-thread setting), applies to every
BLAS library loaded (numpy's and scipy's OpenBLAS are separate), and the previous thread counts are
restored on exit; nesting is fine. Entering costs ~20 us once the libraries are known (a new import
triggers one rescan, ~0.5 ms).

``python -m benchmarks blas`` (benchmarks/bench_model.py) measures the effect on an expm/qr loop.
"""

from __future__ import annotations

import contextlib
import sys
import threading
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController

__all__ = ["blas_limit", "blas_threads", "single_threaded_blas"]

_lock = threading.Lock()
_controller: tuple[int, ThreadpoolController] | None = None


def _blas() -> ThreadpoolController:
    """The controller of the loaded BLAS libraries, rescanned when modules were imported since."""
    global _controller
    with _lock:
        n = len(sys.modules)
        if _controller is None or _controller[0] != n:
            _controller = (n, ThreadpoolController().select(user_api="blas"))
        return _controller[1]


def blas_threads() -> int:
    """The largest thread count among the loaded BLAS libraries (1 inside :func:`single_threaded_blas`)."""
    return max((lib.num_threads for lib in _blas().lib_controllers), default=1)


class single_threaded_blas(contextlib.ContextDecorator):  # lower case: used like a function
    """Context manager and decorator: every loaded BLAS library limited to one thread inside."""

    def _recreate_cm(self) -> single_threaded_blas:  # a fresh limiter per decorated call
        return type(self)()

    def __enter__(self) -> single_threaded_blas:
        self._limit = _blas().limit(limits=1)
        self._limit.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self._limit.__exit__(*exc)


@contextlib.contextmanager
def blas_limit(threads: int) -> Iterator[None]:
    """Every loaded BLAS library limited to ``threads`` inside the block (for benchmarks)."""
    with _blas().limit(limits=threads):
        yield
