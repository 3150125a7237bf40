"""A thread-safe LRU cache whose concurrent misses on one key compute once."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from concurrent.futures import Future
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LRU(Generic[K, V]):
    """Keeps the ``size`` most recently used values; a key asked for by several threads
    before its value exists is computed by the first and waited for by the others."""

    def __init__(self, size: int) -> None:
        self._size = size
        self._done: OrderedDict[K, V] = OrderedDict()
        self._pending: dict[K, Future[V]] = {}
        self._lock = threading.Lock()

    def get_or_make(self, key: K, make: Callable[[], V]) -> V:
        """The value of ``key``, computed by ``make()`` on a miss (once, whoever asks)."""
        with self._lock:
            if key in self._done:
                self._done.move_to_end(key)
                return self._done[key]
            pending = self._pending.get(key)
            if pending is None:
                fut: Future[V] = Future()
                self._pending[key] = fut
        if pending is not None:
            return pending.result()
        try:
            value = make()
        except BaseException as exc:
            with self._lock:
                self._pending.pop(key, None)
            fut.set_exception(exc)
            raise
        with self._lock:
            self._pending.pop(key, None)
            self._done[key] = value
            while len(self._done) > self._size:
                self._done.popitem(last=False)
        fut.set_result(value)
        return value

    def peek(self, key: K) -> V | None:
        """The finished value for ``key``, or None (never computes)."""
        with self._lock:
            return self._done.get(key)
