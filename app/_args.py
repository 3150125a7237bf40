"""Argument types shared by every ``morpho`` command (argparse turns their errors into a
one-line usage error with exit code 2)."""

from __future__ import annotations

import argparse


def positive_int(text: str) -> int:
    """An integer > 0."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v}")
    return v


def resolution(text: str) -> int:
    """Voxels per side of a grid: an integer in [8, 256]."""
    v = positive_int(text)
    if not 8 <= v <= 256:
        raise argparse.ArgumentTypeError(f"resolution must be in [8, 256], got {v}")
    return v
