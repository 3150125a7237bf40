"""Tiny job kinds for the job-system tests (module top level, so process and Ray workers
import them by path)."""

from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path

from backend.jobs import Cancelled, JobContext, register_kind


def echo(ctx: JobContext, params: dict) -> dict:
    """Returns its params and where it ran."""
    ctx.progress("echo", 1.0, "done")
    return {"params": params, "pid": os.getpid(), "attempt": ctx.attempt}


def fail(ctx: JobContext, params: dict) -> dict:
    raise RuntimeError(params.get("message", "boom"))


def crash(ctx: JobContext, params: dict) -> dict:
    """Dies as a segfaulting extension would: no exception, no cleanup."""
    os._exit(3)


def square(x: int) -> int:
    """For ``Executor.map``."""
    return x * x


def counter(ctx: JobContext, params: dict) -> dict:
    """Counts to ``params["n"]``, sleeping ``params["sleep_s"]`` per step, checkpointing the
    count into ``run_dir/count.json`` atomically after every step; resumes from it.

    Each step appends ``attempt:count`` to ``steps.log`` and holds an flock on
    ``overlap.lock`` while it runs: a second run of the same job at the same time writes
    ``OVERLAP`` (the test asserts it never appears)."""
    n, sleep_s = int(params["n"]), float(params.get("sleep_s", 0.0))
    ck = ctx.run_dir / "count.json"
    start = json.loads(ck.read_text())["count"] if ck.is_file() else 0
    resumed_from = start
    with (ctx.run_dir / "overlap.lock").open("a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            (ctx.run_dir / "OVERLAP").write_text(str(os.getpid()))
            raise
        for count in range(start + 1, n + 1):
            time.sleep(sleep_s)
            tmp = ck.with_name("count.json.tmp")
            tmp.write_text(json.dumps({"count": count}))
            os.replace(tmp, ck)
            with (ctx.run_dir / "steps.log").open("a") as fh:
                fh.write(f"{ctx.attempt}:{count}:{os.getpid()}\n")
            ctx.progress("count", count / n, f"{count}/{n}")
            if ctx.cancel_requested():
                raise Cancelled(ctx.job_id)
    return {"count": n, "resumed_from": resumed_from, "attempt": ctx.attempt}


def read_steps(run_dir: Path) -> list[tuple[int, int, int]]:
    """(attempt, count, pid) of each step ``counter`` logged."""
    path = run_dir / "steps.log"
    if not path.is_file():
        return []
    rows = [line.split(":") for line in path.read_text().split()]
    return [(int(a), int(c), int(p)) for a, c, p in rows]


register_kind("test.echo", "tests.jobs._kinds:echo")
register_kind("test.fail", "tests.jobs._kinds:fail")
register_kind("test.counter", "tests.jobs._kinds:counter")
register_kind("test.crash", "tests.jobs._kinds:crash")


def probe(ctx: JobContext, params: dict) -> dict:
    """Marks itself active in ``params["dir"]`` for ``params["sleep_s"]`` and returns how many
    jobs were active at once while it ran (for the CPU-cap test)."""
    d = Path(params["dir"])
    mark = d / ctx.job_id
    mark.write_text("")
    try:
        seen = 0
        end = time.monotonic() + float(params["sleep_s"])
        while time.monotonic() < end:
            seen = max(seen, len(list(d.iterdir())))
            time.sleep(0.01)
    finally:
        mark.unlink()
    return {"max_active": seen}


register_kind("test.probe", "tests.jobs._kinds:probe")
