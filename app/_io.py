"""Reading user-supplied designs for every command (one way to do it)."""

from __future__ import annotations

import json
from pathlib import Path

from app._errors import CliError
from backend.design import MAX_JSON_BYTES, Design, DesignError


def load_design(path: str | Path, index: int | None = None) -> Design:
    """Design from ``path``: a ``.json`` design, or line ``index`` (0-based) of a ``.jsonl``.

    Every failure (missing file, broken JSON, invalid design) raises :class:`CliError`
    naming the file and the problem.
    """
    p = Path(path)
    if not p.is_file():
        raise CliError(f"{p}: no such file")
    if p.stat().st_size > MAX_JSON_BYTES and index is None:
        raise CliError(f"{p}: {p.stat().st_size} bytes is too large for one design")
    try:
        if index is None and p.suffix != ".jsonl":
            return Design.from_json(p.read_bytes())
        if index is None:
            index = 0
        if index < 0:
            raise CliError(f"--index must be ≥ 0, got {index}")
        n_lines = 0
        with p.open("rb") as fh:
            for n_lines, line in enumerate(fh, start=1):
                if n_lines - 1 == index:
                    return Design.from_json(line)
        raise CliError(f"{p}: has no line {index} (it has {n_lines} lines)")
    except DesignError as exc:
        raise CliError(f"{p}: {exc}") from None
    except OSError as exc:
        raise CliError(f"{p}: {exc.strerror}") from None


def write_json(path: Path, obj: object) -> None:
    """Pretty JSON to ``path`` (parents created)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2) + "\n")
