"""Where jobs run: a thread pool (light jobs), a local process pool (CPU jobs, the default)
or Ray (optional, ``pip install .[ray]``). The same job code runs on each, because each
runs the same top-level function (:func:`~backend.jobs._context.run_job`) with picklable
arguments; each also offers ``map(fn, items)`` so a job (evolution, say) can spread its own
work over the same kind of pool.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

PARENT_WATCH_S = 0.5
"""A process-pool child checks this often that its parent (the worker) is alive and exits
when it is not, so a job orphaned by a killed worker does not run on beside its resumed run."""


class Executor(ABC):
    """Runs callables somewhere; ``capacity`` of them at once."""

    name: str
    capacity: int

    @abstractmethod
    def submit(self, fn: Callable[..., R], /, *args: Any) -> Future[R]:
        """Run ``fn(*args)``; its result or exception comes back through the future."""

    @abstractmethod
    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        """``[fn(x) for x in items]`` in parallel, in order (``fn`` top-level, picklable)."""

    @abstractmethod
    def shutdown(self, *, wait: bool = True) -> None:
        """Release the pool (running calls finish when ``wait``)."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *_: object) -> None:
        self.shutdown()


class ThreadExecutor(Executor):
    """Threads of this process: for light jobs (I/O, short compiles) and tests."""

    name = "thread"

    def __init__(self, max_workers: int = 2) -> None:
        if max_workers < 1:
            raise ValueError(f"max_workers must be >= 1, got {max_workers}")
        self.capacity = max_workers
        self._pool = ThreadPoolExecutor(max_workers=max_workers, thread_name_prefix="morpho-job")

    def submit(self, fn: Callable[..., R], /, *args: Any) -> Future[R]:
        return self._pool.submit(fn, *args)

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        return list(self._pool.map(fn, items))

    def shutdown(self, *, wait: bool = True) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=not wait)


def _watch_parent(parent_pid: int) -> None:
    """Process-pool initializer: exit when the parent process is gone."""

    def loop() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_WATCH_S)
        os._exit(1)

    threading.Thread(target=loop, name="morpho-parent-watch", daemon=True).start()


class ProcessExecutor(Executor):
    """A local pool of ``spawn``-started processes: CPU work off the GIL (the default for CPU
    jobs). A pool broken by a crashed child is replaced on the next submit."""

    name = "process"

    def __init__(self, max_workers: int | None = None) -> None:
        n = (os.cpu_count() or 1) if max_workers is None else max_workers
        if n < 1:
            raise ValueError(f"max_workers must be >= 1, got {n}")
        self.capacity = n
        self._lock = threading.Lock()
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=self.capacity,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_watch_parent,
            initargs=(os.getpid(),),
        )

    def submit(self, fn: Callable[..., R], /, *args: Any) -> Future[R]:
        with self._lock:
            try:
                return self._pool.submit(fn, *args)
            except BrokenProcessPool:
                self._pool.shutdown(wait=False)
                self._pool = self._new_pool()
                return self._pool.submit(fn, *args)

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        seq = list(items)
        chunk = max(1, len(seq) // (4 * self.capacity))
        return list(self._pool.map(fn, seq, chunksize=chunk))

    def shutdown(self, *, wait: bool = True) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=not wait)


class RayExecutor(Executor):
    """Ray tasks (one CPU each), on the cluster at ``address`` or, when none is running, a
    local Ray started here with ``num_cpus`` (shut down again by :meth:`shutdown`).

    Needs the ``ray`` extra (``pip install .[ray]``). The job store is a local SQLite file:
    Ray workers must see it at the same path (same machine, or a shared file system)."""

    name = "ray"

    def __init__(
        self, *, address: str | None = None, num_cpus: int | None = None, **init_kwargs: Any
    ) -> None:
        try:
            import ray
        except ImportError:
            raise ImportError("the Ray executor needs the ray extra: pip install '.[ray]'") from None
        self._ray = ray
        self._owns = not ray.is_initialized()
        if self._owns:
            init_kwargs.setdefault("include_dashboard", False)
            init_kwargs.setdefault("log_to_driver", False)
            # Workers import job code by module path: give them this process's import path.
            env = init_kwargs.setdefault("runtime_env", {}).setdefault("env_vars", {})
            env.setdefault("PYTHONPATH", os.pathsep.join([os.getcwd(), os.environ.get("PYTHONPATH", "")]))
            ray.init(address=address, num_cpus=num_cpus, **init_kwargs)
        self.capacity = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remotes: dict[Callable[..., Any], Any] = {}

    def _remote(self, fn: Callable[..., Any]) -> Any:
        r = self._remotes.get(fn)
        if r is None:
            r = self._remotes[fn] = self._ray.remote(num_cpus=1, max_retries=0)(fn)
        return r

    def submit(self, fn: Callable[..., R], /, *args: Any) -> Future[R]:
        return self._remote(fn).remote(*args).future()

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        remote = self._remote(fn)
        return list(self._ray.get([remote.remote(x) for x in items]))

    def shutdown(self, *, wait: bool = True) -> None:
        if self._owns and self._ray.is_initialized():
            self._ray.shutdown()
            self._owns = False


EXECUTORS: dict[str, Callable[..., Executor]] = {
    "thread": ThreadExecutor,
    "process": ProcessExecutor,
    "ray": RayExecutor,
}
"""Executor classes by the name ``morpho worker --executor`` takes."""


def make_executor(name: str, *, max_workers: int | None = None) -> Executor:
    """The executor called ``name`` (``thread``, ``process`` or ``ray``) with ``max_workers``
    slots (for Ray: ``num_cpus`` of a local Ray it starts)."""
    if name not in EXECUTORS:
        raise ValueError(f"unknown executor {name!r} (one of {', '.join(EXECUTORS)})")
    if name == "ray":
        return RayExecutor(num_cpus=max_workers)
    return EXECUTORS[name](max_workers) if max_workers is not None else EXECUTORS[name]()
