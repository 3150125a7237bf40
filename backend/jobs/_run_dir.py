"""The resumable run directory: what genome training, policy training and evolution share.

A run directory holds

- ``config.json``: the resolved config of the run (written at start, rewritten on resume);
- a checkpoint file (name chosen by the caller, e.g. ``checkpoint.pt``): written to a
  temporary file, fsync'ed, then renamed over the old one (``os.replace``) and the directory
  fsync'ed, so a process killed mid-write leaves the previous checkpoint whole;
- ``metrics.csv``: one row per logged step, appended and flushed as it goes; on resume the
  rows after the checkpoint's step are dropped (they were logged after the state the run
  resumes from), so the file never holds two rows for one step.

:class:`StopOnSigterm` turns SIGTERM into a flag the loop checks at step boundaries, so a
stopped run ends with a checkpoint instead of mid-step. Domain-free: the caller decides what
a checkpoint holds and how it is serialised (``torch.save``, JSON, ``np.savez``).
"""

from __future__ import annotations

import csv
import json
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Write ``path`` all-or-nothing: ``write(tmp)`` fills a temporary file beside it, which
    is fsync'ed and renamed over ``path``; the directory is fsync'ed so the rename survives a
    power cut. A crash at any point leaves either the old file or the new one, never half."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    with tmp.open("rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write` of a text file (UTF-8)."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


class StopOnSigterm:
    """Context manager: while inside, SIGTERM sets :attr:`requested` instead of killing the
    process (the loop stops at its next step boundary and checkpoints). Outside the main
    thread signals cannot be caught; then it only offers the flag (:meth:`request`)."""

    def __init__(self) -> None:
        self.requested = False
        self._old: Any = None

    def __enter__(self) -> StopOnSigterm:
        try:
            self._old = signal.signal(signal.SIGTERM, self._handle)
        except ValueError:  # not the main thread
            self._old = None
        return self

    def _handle(self, *_: object) -> None:
        self.requested = True

    def request(self) -> None:
        """Ask for the same clean stop from code (e.g. a job's cancel)."""
        self.requested = True

    def __exit__(self, *_: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
            self._old = None


class MetricsLog:
    """Appends rows to a run's ``metrics.csv`` (header written once), flushed per row."""

    def __init__(self, fh: IO[str], fields: Sequence[str], *, new_file: bool) -> None:
        self._fh = fh
        self._writer = csv.DictWriter(fh, fieldnames=list(fields))
        if new_file:
            self._writer.writeheader()
            fh.flush()

    def write(self, row: dict[str, Any]) -> None:
        """One row (keys among the fields; missing ones are left empty)."""
        self._writer.writerow(row)
        self._fh.flush()


class RunDir:
    """A resumable run directory at ``path`` with ``metrics.csv`` columns ``metric_fields``
    (the first names the step column used on resume) and checkpoint file ``checkpoint_name``."""

    def __init__(
        self, path: str | Path, *, metric_fields: Sequence[str], checkpoint_name: str = "checkpoint.pt"
    ) -> None:
        if not metric_fields:
            raise ValueError("a run directory needs at least the step column in metric_fields")
        self.path = Path(path)
        self.metric_fields = tuple(metric_fields)
        self.config_path = self.path / "config.json"
        self.checkpoint_path = self.path / checkpoint_name
        self.metrics_path = self.path / "metrics.csv"

    def has_checkpoint(self) -> bool:
        return self.checkpoint_path.is_file()

    def write_config(self, config: dict[str, Any] | str) -> None:
        """Save the resolved config (a dict, or JSON text already rendered), atomically."""
        self.path.mkdir(parents=True, exist_ok=True)
        text = config if isinstance(config, str) else json.dumps(config, indent=2, sort_keys=True)
        atomic_write_text(self.config_path, text.rstrip("\n") + "\n")

    def read_config(self) -> dict[str, Any]:
        return json.loads(self.config_path.read_text(encoding="utf-8"))

    def save_checkpoint(self, write: Callable[[Path], object]) -> None:
        """Write the checkpoint with ``write(tmp_path)`` (e.g. ``lambda p: torch.save(obj, p)``),
        atomically (:func:`atomic_write`)."""
        atomic_write(self.checkpoint_path, write)

    def save_checkpoint_json(self, obj: dict[str, Any]) -> None:
        """The checkpoint as JSON (small states: a counter, an evolution's generation index)."""
        atomic_write_text(self.checkpoint_path, json.dumps(obj))

    def load_checkpoint_json(self) -> dict[str, Any] | None:
        """The JSON checkpoint, or ``None`` when there is none yet."""
        if not self.has_checkpoint():
            return None
        return json.loads(self.checkpoint_path.read_text(encoding="utf-8"))

    def truncate_metrics(self, step: float) -> int:
        """Drop metric rows whose step is > ``step`` (logged after the checkpoint a resume
        starts from); returns how many were dropped.

        A file written before a column was added gets the current header, with the new
        columns 0 in its old rows, so that rows appended now line up with it."""
        if not self.metrics_path.is_file():
            return 0
        key = self.metric_fields[0]
        with self.metrics_path.open(newline="") as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            header = tuple(reader.fieldnames or ())
        kept = [r for r in rows if float(r[key]) <= step]
        if len(kept) == len(rows) and header == self.metric_fields:
            return 0
        atomic_write(self.metrics_path, lambda tmp: self._write_rows(tmp, kept))
        return len(rows) - len(kept)

    def _write_rows(self, path: Path, rows: list[dict[str, Any]]) -> None:
        with path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(self.metric_fields), restval=0, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)

    @contextmanager
    def metrics(self) -> Iterator[MetricsLog]:
        """Open ``metrics.csv`` for appending (call :meth:`truncate_metrics` first on resume)."""
        self.path.mkdir(parents=True, exist_ok=True)
        new_file = not self.metrics_path.exists()
        with self.metrics_path.open("a", newline="") as fh:
            yield MetricsLog(fh, self.metric_fields, new_file=new_file)

    def read_metrics(self) -> list[dict[str, float]]:
        """Rows of ``metrics.csv`` as floats (empty cells are skipped)."""
        if not self.metrics_path.is_file():
            return []
        with self.metrics_path.open(newline="") as fh:
            return [{k: float(v) for k, v in r.items() if v != ""} for r in csv.DictReader(fh)]
