"""The voxel grid: a fixed physical cube centred on the hub.

The cube's side is 0.64 m. It was chosen by measurement (``docs/compiler.md``): the
thinnest segments are 1 cm wide, and at 128³ a 0.64 m cube has 5 mm voxels, so they stay
two voxels thick; a larger cube would thin them below that, and a smaller one would push
more of the sampled designs out of the grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRID_SIDE_M = 0.64
"""Side of the voxel cube, metres (centred on the hub centre)."""
DEFAULT_RESOLUTION = 128
"""Voxels per side by default (the paper's grid)."""


@dataclass(frozen=True)
class GridSpec:
    """A cubic voxel grid of ``resolution`` voxels per side over ``side_m`` metres."""

    resolution: int = DEFAULT_RESOLUTION
    side_m: float = GRID_SIDE_M

    def __post_init__(self) -> None:
        if not 8 <= self.resolution <= 512:
            raise ValueError(f"resolution must be in [8, 512], got {self.resolution}")

    @property
    def pitch_m(self) -> float:
        """Voxel edge length."""
        return self.side_m / self.resolution

    @property
    def origin_m(self) -> np.ndarray:
        """(3,) centre of voxel (0, 0, 0), world frame."""
        return np.full(3, -self.side_m / 2 + self.pitch_m / 2)

    def centres_m(self, index: np.ndarray) -> np.ndarray:
        """Voxel indices (N, 3) → voxel centres (N, 3), world frame."""
        return self.origin_m + self.pitch_m * np.asarray(index, dtype=np.float64)

    def index_of(self, points_m: np.ndarray) -> np.ndarray:
        """World points (N, 3) → indices (N, 3) of the voxels holding them (unclipped)."""
        return np.floor((np.asarray(points_m) + self.side_m / 2) / self.pitch_m).astype(np.int64)
