"""Running independent tasks: in this process, on a local process pool, or on any executor (dask).

One pattern for every study that fans out (sweeps, the MuJoCo robustness study): tasks are
submitted in order, results are handed to ``on_result`` in order as they finish, and ``cancel``
(:mod:`semiquad.progress`) is looked at between results; on cancel the rest is cancelled and what
finished is kept.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import numbers
import threading
from collections.abc import Callable, Sequence
from typing import Any

from semiquad.errors import InputError, SemiQuadError
from semiquad.progress import cancelled

#: most local worker processes a run starts
MAX_WORKERS = 256

#: An executor that cannot run tasks. (the InputError stage's class itself)
ExecutorError = InputError


def pool_context() -> Any:
    """forkserver where the platform has it (forking a process that runs threads can deadlock the
    child, and the caller's threads are not ours to know), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def run_tasks(
    fn: Callable[..., Any],
    tasks: Sequence[tuple[Any, ...]],
    on_result: Callable[[int, Any], None],
    *,
    executor: Any = None,
    workers: int | None = None,
    cancel: threading.Event | None = None,
    error: type[SemiQuadError] = ExecutorError,
) -> bool:
    """``fn(*task)`` for every task; ``on_result(i, result)`` in task order. Returns whether all ran.

    executor: None (a local process pool of ``workers`` processes, made and shut down here),
    ``"serial"`` (this process), or any object with ``submit`` (an Executor, a dask Client).

    Raises:
        ``error`` (default ExecutorError): an executor without ``submit``.
    """
    if executor == "serial":
        for i, task in enumerate(tasks):
            if i > 0 and cancelled(cancel):
                return False
            on_result(i, fn(*task))
        return True
    own = executor is None
    if own and workers is not None and (isinstance(workers, bool) or not isinstance(workers, numbers.Integral)
                                        or not 1 <= workers <= MAX_WORKERS):
        raise error(f"workers: expected a whole number of processes 1..{MAX_WORKERS}, found {workers!r}")
    ex = cf.ProcessPoolExecutor(max_workers=workers or 2, mp_context=pool_context()) if own else executor
    if not hasattr(ex, "submit"):
        raise error(f"executor: expected None, 'serial' or an object with submit(), found {type(ex).__name__}")
    try:
        futures = [ex.submit(fn, *task) for task in tasks]
        for i, fut in enumerate(futures):
            on_result(i, fut.result())
            if i < len(futures) - 1 and cancelled(cancel):
                for f in futures:
                    f.cancel()
                return False
        return True
    finally:
        if own:
            ex.shutdown(wait=True, cancel_futures=True)
