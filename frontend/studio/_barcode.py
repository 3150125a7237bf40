"""The genome as the paper's double barcode: for each of the 32 dimensions, the upper row
shows the positive part and the lower row the negative part, darker for larger magnitude."""

from __future__ import annotations

import numpy as np

from backend.genome import LATENT_DIM


def barcode_rows(z: np.ndarray) -> np.ndarray:
    """(2, 32): row 0 ``max(z, 0)``, row 1 ``max(−z, 0)``."""
    z = np.asarray(z, dtype=np.float64).reshape(LATENT_DIM)
    return np.stack([np.maximum(z, 0.0), np.maximum(-z, 0.0)])


BARCODE_VMAX = 0.5
"""Magnitude drawn darkest: the colour scale is fixed at [0, 0.5] (a unit vector's entries
are rarely larger) so that two barcodes side by side compare; larger entries saturate."""
_STOPS = np.array([0.0, 0.5, 1.0])
_COLOURS = np.array([[255, 255, 255], [107, 127, 153], [11, 26, 46]], dtype=np.float64)
"""White (0) through slate blue (0.25) to near-black (0.5)."""


def barcode_colours(z: np.ndarray) -> np.ndarray:
    """(2, 32, 3) uint8 colour of each cell of :func:`barcode_rows` (white 0 → near-black
    at :data:`BARCODE_VMAX`)."""
    x = np.clip(barcode_rows(z) / BARCODE_VMAX, 0.0, 1.0)
    rgb = np.stack([np.interp(x, _STOPS, _COLOURS[:, c]) for c in range(3)], axis=-1)
    return np.round(rgb).astype(np.uint8)


def barcode_image(z: np.ndarray, *, cell_w_px: int = 10, cell_h_px: int = 16, gap_px: int = 1) -> np.ndarray:
    """(2·cell_h + 3·gap, 32·cell_w + 33·gap, 3) uint8: the double barcode as a picture, one
    cell per dimension and sign, grey gaps between cells and a darker tick every 4 dims.

    A picture (sent as a small PNG) instead of a plot: the page redraws an image in well
    under a millisecond, a plotly heatmap in tens of milliseconds on every slider step.
    """
    cells = barcode_colours(z)
    h = 2 * cell_h_px + 3 * gap_px
    w = LATENT_DIM * cell_w_px + (LATENT_DIM + 1) * gap_px
    img = np.full((h, w, 3), 215, dtype=np.uint8)
    ys = gap_px + np.arange(2)[:, None] * (cell_h_px + gap_px) + np.arange(cell_h_px)[None, :]
    xs = gap_px + np.arange(LATENT_DIM)[:, None] * (cell_w_px + gap_px) + np.arange(cell_w_px)[None, :]
    img[ys.reshape(2, cell_h_px, 1, 1), xs.reshape(1, 1, LATENT_DIM, cell_w_px)] = cells[:, None, :, None, :]
    ticks = np.arange(0, LATENT_DIM + 1, 4) * (cell_w_px + gap_px)
    img[:, ticks] = 120
    return img
