"""Long studio jobs (a sweep, an optimisation, a reparameterisation, a walk) on a worker thread.

A :class:`BackgroundTask` wraps one :class:`~studio.worker.LatestWorker`: :meth:`BackgroundTask.start`
returns at once (GUI callbacks never run the work), a newer start supersedes the running job (its
cancel event is set and its result dropped), and :meth:`BackgroundTask.cancel` asks the running
job to stop early while still publishing what it returns (an optimisation's best so far, a
sweep's rows so far). The job reports progress through the callable it is given; the task calls
``on_done`` / ``on_error`` only for the newest job. A :class:`~semiquad.errors.SemiQuadError` is a
diagnosis shown as is; anything else is logged and reported without a traceback.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

from semiquad.errors import SemiQuadError
from studio.worker import LatestWorker, Token

log = logging.getLogger(__name__)
Progress = Callable[[float, str], None]  # (fraction 0..1, message)
Job = Callable[[Progress, threading.Event], Any]


class BackgroundTask:
    """One kind of long job, newest wins.

    Args:
        name: thread name and log label.
        on_progress(fraction, message), on_done(result, cancelled), on_error(message): called from the
            worker thread, only for the newest job.
    """

    def __init__(self, name: str, *, on_progress: Callable[[float, str], None],
                 on_done: Callable[[Any, bool], None], on_error: Callable[[str], None]):
        self.name = name
        self._on_progress, self._on_done, self._on_error = on_progress, on_done, on_error
        self._lock = threading.Lock()
        self._event = threading.Event()
        self._running = 0  # generation of the job being run (0: none)
        self.done = threading.Event()  # set whenever the newest job has finished (tests wait on it)
        self.done.set()
        self._worker = LatestWorker(self._run, name=f"studio-{name}")

    @property
    def running(self) -> bool:
        return not self.done.is_set()

    def start(self, job: Job) -> int:
        """Run ``job(progress, cancel_event)`` in the background in place of any older job."""
        with self._lock:
            self._event.set()  # the older job stops at its next cancellation point
            self._event = threading.Event()
            self.done.clear()
            return self._worker.submit((job, self._event))

    def cancel(self) -> None:
        """Ask the running job to stop early (its partial result is still published)."""
        with self._lock:
            self._event.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the newest job has finished and published; False on timeout."""
        return self.done.wait(timeout)

    def close(self) -> None:
        self.cancel()
        self._worker.close(timeout=2.0)

    def _run(self, item: tuple[Job, threading.Event], token: Token) -> None:
        job, event = item

        def progress(fraction: float, message: str = "") -> None:
            if token.current():
                self._on_progress(min(1.0, max(0.0, float(fraction))), message)

        try:
            try:
                result = job(progress, event)
            except SemiQuadError as e:
                if token.current():
                    self._on_error(str(e))
                return
            except Exception as e:  # last resort: no traceback reaches the UI
                log.exception("%s job failed", self.name)
                if token.current():
                    self._on_error(f"internal error ({type(e).__name__}); see the studio's log")
                return
            if token.current():
                try:
                    self._on_done(result, event.is_set())
                except SemiQuadError as e:
                    self._on_error(str(e))
                except Exception as e:
                    log.exception("%s: publishing the result failed", self.name)
                    self._on_error(f"internal error ({type(e).__name__}); see the studio's log")
        finally:
            with self._lock:  # atomic with start(): a superseded job never marks the newer one done
                if token.current():
                    self.done.set()
