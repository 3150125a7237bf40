"""Background decoding of the genomes a slider can reach next, out of the way of the
decodes a person is waiting for."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

DecodeBatch = Callable[[list[np.ndarray], bool], None]
"""``decode_batch(genomes, geometric_masking)``: decode (32,) genomes into a cache."""
Finish = Callable[[np.ndarray, bool], None]
"""``finish(genome, geometric_masking)``: the per-genome work after its decode (the view)."""


class Prefetcher:
    """A background thread that decodes (in small batches) and finishes a list of genomes,
    the most recent list replacing the last. It holds back while any interactive decode
    is in progress (:meth:`interactive`), however many run at once."""

    def __init__(self, decode_batch: DecodeBatch, finish: Finish, *, batch: int) -> None:
        self._decode_batch = decode_batch
        self._finish = finish
        self._batch = batch
        self._cv = threading.Condition()
        self._todo: list[np.ndarray] = []
        self._masking = True
        self._busy = False
        self._closed = False
        self._interactive = 0
        self._owner: object = None
        self._thread: threading.Thread | None = None
        self.done = 0
        """Genomes prefetched so far."""
        self.last_error: BaseException | None = None
        """The last failure (a prefetch is a guess: failures are kept, not raised)."""

    @contextmanager
    def interactive(self) -> Iterator[None]:
        """Hold the prefetcher back for the duration (an interactive decode waits inside).
        Counted, so two tabs decoding at once both keep it back until the last finishes."""
        with self._cv:
            self._interactive += 1
        try:
            yield
        finally:
            with self._cv:
                self._interactive -= 1
                self._cv.notify_all()

    def cancel(self, owner: object) -> None:
        """Drop what waits (the batch in flight finishes); with ``owner``, only its own."""
        with self._cv:
            if owner is None or owner is self._owner:
                self._todo = []
                self._cv.notify_all()

    def replace(self, zs: list[np.ndarray], masking: bool, *, owner: object = None) -> None:
        """Prefetch ``zs`` in this order instead of whatever waits."""
        with self._cv:
            if self._closed:
                return
            self._owner = owner
            self._todo = list(zs)
            self._masking = masking
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="studio-prefetch", daemon=True)
                self._thread.start()
            self._cv.notify_all()

    def wait_idle(self, timeout_s: float | None) -> bool:
        """Block until nothing waits or runs; False on timeout."""
        with self._cv:
            return self._cv.wait_for(lambda: not self._todo and not self._busy, timeout=timeout_s)

    def close(self, timeout_s: float = 30.0) -> None:
        """Drop what is left and wait for the batch in flight (a thread killed inside torch
        at interpreter exit aborts the process)."""
        with self._cv:
            self._closed = True
            self._todo = []
            self._cv.notify_all()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def _hold_back(self) -> bool:
        """Wait while an interactive decode runs; False once closed."""
        with self._cv:
            self._cv.wait_for(lambda: self._interactive == 0 or self._closed)
            return not self._closed

    def _run(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: bool(self._todo) or self._closed)
                if self._closed:
                    return
                batch, self._todo = self._todo[: self._batch], self._todo[self._batch :]
                masking = self._masking
                self._busy = True
            try:
                if self._hold_back():
                    self._decode_batch(batch, masking)
                    for z in batch:
                        if not self._hold_back():
                            break
                        self._finish(z, masking)
                    self.done += len(batch)
            except Exception as exc:  # the interactive path meets the same error and reports it
                self.last_error = exc
            finally:
                with self._cv:
                    self._busy = False
                    self._cv.notify_all()
