"""A one-thread worker that runs only the most recent job it was given."""

from __future__ import annotations

import threading
from collections.abc import Callable


class LatestWorker:
    """Runs submitted jobs one at a time in its own thread; a job still waiting when a
    newer one arrives is dropped. A slider dragged faster than bodies decode then shows
    the latest position instead of working through a backlog."""

    def __init__(self, name: str, *, on_error: Callable[[BaseException], None]) -> None:
        self._cv = threading.Condition()
        self._job: Callable[[], None] | None = None
        self._busy = False
        self._closed = False
        self._on_error = on_error
        self.dropped = 0
        """Jobs superseded before they ran."""
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        with self._cv:
            if self._job is not None:
                self.dropped += 1
            self._job = job
            self._cv.notify_all()

    def wait_idle(self, timeout_s: float | None = None) -> bool:
        """Block until no job is waiting or running; False on timeout."""
        with self._cv:
            return self._cv.wait_for(lambda: self._job is None and not self._busy, timeout=timeout_s)

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._job = None
            self._cv.notify_all()

    def _run(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._job is not None or self._closed)
                if self._closed:
                    return
                job = self._job
                assert job is not None  # wait_for's condition: a job, or closed
                self._job, self._busy = None, True
            try:
                job()
            except Exception as exc:  # reported to the person, the worker lives on
                self._on_error(exc)
            finally:
                with self._cv:
                    self._busy = False
                    self._cv.notify_all()
