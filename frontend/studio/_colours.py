"""Part colours: the root in one neutral tone, each appendage in its own hue, shaded by
the segment's position along the appendage (proximal dark, distal light)."""

from __future__ import annotations

import colorsys

ROOT_RGB: tuple[int, int, int] = (150, 156, 168)
"""The root (hub, spokes, webs): a neutral grey-blue."""
APPENDAGE_HUES: tuple[float, ...] = (0.02, 0.13, 0.36, 0.55, 0.78)
"""Hue (0-1) of appendages 0-4: red, amber, green, sky blue, violet."""


def part_rgb(appendage: int, segment: int, count: int) -> tuple[int, int, int]:
    """Colour of a part: ``appendage`` −1 is the root; else segment ``segment`` of ``count``.

    Lightness runs from 0.38 at the first segment to 0.72 at the last, so the order along
    a chain reads at a glance; a one-segment appendage takes the middle shade.
    """
    if appendage < 0:
        return ROOT_RGB
    hue = APPENDAGE_HUES[appendage % len(APPENDAGE_HUES)]
    t = 0.5 if count <= 1 else segment / (count - 1)
    r, g, b = colorsys.hls_to_rgb(hue, 0.38 + 0.34 * t, 0.72)
    return (round(255 * r), round(255 * g), round(255 * b))
