"""Checkpoint files: a training checkpoint (resumable) and a model file (weights only).

Both are ``torch.save`` dicts of tensors and plain Python values, read back with
``torch.load(weights_only=True)`` (no pickled code runs on load):

- ``format``: ``morpho.genome-checkpoint/1`` or ``morpho.genome-model/1``;
- ``config``: the resolved :class:`~backend.genome.GenomeConfig` as a dict;
- ``model``: the network's ``state_dict``;
- training checkpoints add ``optimizer``, ``scheduler``, ``step``, ``torch_rng``,
  ``train_seconds`` and ``samples``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from backend.jobs import atomic_write

CHECKPOINT_FORMAT = "morpho.genome-checkpoint/1"
MODEL_FORMAT = "morpho.genome-model/1"
SHIPPED_MODEL = Path(__file__).resolve().parents[2] / "models" / "genome-cpu" / "genome.pt"
"""The shipped CPU model, loaded when no path is given."""


def save_atomic(obj: dict[str, Any], path: str | Path) -> None:
    """``torch.save`` to a temporary file, fsync, then rename: a crash never leaves half a file."""
    atomic_write(path, lambda tmp: torch.save(obj, tmp))


def read(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint or model file; ``ValueError`` naming the file if it is not one."""
    p = Path(path)
    if p.is_dir():
        for name in ("genome.pt", "checkpoint.pt"):
            if (p / name).is_file():
                p = p / name
                break
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such genome checkpoint")
    try:
        obj = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a file that is not a checkpoint
        raise ValueError(f"{p}: not a genome checkpoint ({type(exc).__name__})") from None
    if not isinstance(obj, dict) or obj.get("format") not in (CHECKPOINT_FORMAT, MODEL_FORMAT):
        raise ValueError(f"{p}: not a genome checkpoint (no {MODEL_FORMAT!r} format tag)")
    return obj


def export_model(checkpoint: str | Path, out: str | Path, *, extra: dict[str, Any] | None = None) -> Path:
    """Write the weights-only model file of a training checkpoint (no optimizer state)."""
    ck = read(checkpoint)
    obj = {
        "format": MODEL_FORMAT,
        "config": ck["config"],
        "model": ck["model"],
        "step": ck.get("step", 0),
        "train_seconds": ck.get("train_seconds", 0.0),
        "samples": ck.get("samples", 0),
        **(extra or {}),
    }
    save_atomic(obj, out)
    return Path(out)
