import threading
import time

import pytest

from backend.service import LRU


def test_concurrent_misses_on_one_key_compute_once():
    cache: LRU[str, int] = LRU(4)
    started, release = threading.Event(), threading.Event()
    calls: list[int] = []

    def make() -> int:
        calls.append(1)
        started.set()
        assert release.wait(5)  # hold the computation open while the others ask
        return 42

    results: list[int] = []
    owner = threading.Thread(target=lambda: results.append(cache.get_or_make("k", make)))
    owner.start()
    assert started.wait(5)
    ask = lambda: results.append(cache.get_or_make("k", make))  # noqa: E731
    waiters = [threading.Thread(target=ask) for _ in range(7)]
    for t in waiters:
        t.start()
    time.sleep(0.2)  # all seven are inside get_or_make, the value still being made
    release.set()
    for t in [owner, *waiters]:
        t.join(5)
    assert len(calls) == 1 and results == [42] * 8
    assert cache.peek("k") == 42


def test_a_failed_computation_reaches_every_waiter_and_is_not_cached():
    cache: LRU[str, int] = LRU(4)
    started, release = threading.Event(), threading.Event()

    def fail() -> int:
        started.set()
        assert release.wait(5)
        raise RuntimeError("boom")

    errors: list[str] = []

    def ask() -> None:
        try:
            cache.get_or_make("k", fail)
        except RuntimeError as exc:
            errors.append(str(exc))

    first = threading.Thread(target=ask)
    first.start()
    assert started.wait(5)
    second = threading.Thread(target=ask)
    second.start()
    release.set()
    first.join(5)
    second.join(5)
    assert errors == ["boom", "boom"] and cache.peek("k") is None
    assert cache.get_or_make("k", lambda: 7) == 7  # a failure is not remembered


def test_least_recently_used_is_evicted_first():
    cache: LRU[str, int] = LRU(2)
    cache.get_or_make("a", lambda: 1)
    cache.get_or_make("b", lambda: 2)
    cache.get_or_make("a", lambda: pytest.fail("a is cached"))
    cache.get_or_make("c", lambda: 3)  # evicts b
    assert (cache.peek("a"), cache.peek("b"), cache.peek("c")) == (1, None, 3)
