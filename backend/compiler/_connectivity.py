"""Connectivity: the body is one solid piece, and so is every part.

A printed body is its parts joined at their knuckles; a part whose solid falls apart, or
a body whose parts do not touch, cannot be built as drawn and shows as floating pieces.
Two voxels are connected when they share a face (6-connectivity, scipy's default): at
the validity resolution a contact along a voxel edge or corner only has no cross-section
to print through. Both checks label the voxel grid with ``scipy.ndimage.label``.

The verdict depends on the voxel size, so it is given only on grids as fine as the
validity resolution's (5 mm at 128³, :func:`checks_connectivity`); a coarser compile
leaves it out. Measured on sampled designs: at 64³ (1 cm voxels, a thin segment one voxel
across) 89 % of bodies fall apart against 17-23 % at 128³ and 4 % at 192³, so a 64³
verdict would mostly judge the voxels, not the design.

Reason codes:

- ``body_disconnected``: the occupied voxels (every part together) form more than one
  piece; the parts away from the root's piece are named.
- ``part_disconnected``: a part's own solid (its SDF < 0, whether or not a deeper part
  claims the voxel) is in more than one piece.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from backend.compiler._grid import GridSpec
from backend.compiler._parts import Part
from backend.compiler._report import Reason
from backend.compiler._resolutions import VALIDITY_RESOLUTION

CONNECTIVITY_CODES = ("body_disconnected", "part_disconnected")
"""Reason codes of the connectivity check."""

_FACE_NEIGHBOURS = np.array(
    [[[0, 0, 0], [0, 1, 0], [0, 0, 0]], [[0, 1, 0], [1, 1, 1], [0, 1, 0]], [[0, 0, 0], [0, 1, 0], [0, 0, 0]]],
    dtype=bool,
)
"""6-connectivity: voxels that share a face."""


def checks_connectivity(grid: GridSpec) -> bool:
    """Is ``grid`` fine enough for the connectivity verdict (pitch ≤ the validity grid's)?"""
    return grid.pitch_m <= GridSpec(resolution=VALIDITY_RESOLUTION).pitch_m * (1 + 1e-9)


def count_pieces(occupied: np.ndarray) -> tuple[np.ndarray, int]:
    """Face-connected pieces of a boolean grid (R, R, R) → (piece ids int32, 0 = empty; count)."""
    from scipy import ndimage

    ids, n = ndimage.label(occupied, structure=_FACE_NEIGHBOURS)
    return ids, int(n)


def connectivity_reasons(
    labels: np.ndarray, parts: Sequence[Part], solids: Sequence[tuple[Part, np.ndarray]]
) -> list[Reason]:
    """Reasons the body or a part is not one face-connected piece (empty: connected).

    ``labels`` (R, R, R) int: the compiler's part labels (0 empty, ``part_id`` else);
    ``parts``: every part, for names; ``solids``: each part with its own occupancy inside
    its window (bool, any shape), the voxels where its SDF is negative.
    """
    reasons: list[Reason] = []
    split = [p.name for p, occ in solids if count_pieces(occ)[1] > 1]
    ids, n = count_pieces(labels > 0)
    if n > 1:
        # The root's piece: the one holding most root voxels (the largest piece without a root).
        on_root = ids[labels == 1]
        counts = np.bincount(on_root if on_root.size else ids.ravel(), minlength=n + 1)
        counts[0] = 0
        main = int(counts.argmax())
        away = set(np.unique(labels[(ids != main) & (ids > 0)]).tolist())
        names = tuple(p.name for p in parts if p.part_id in away)
        reasons.append(
            Reason(
                "body_disconnected",
                f"the body is {n} separate pieces: {', '.join(names)} do(es) not touch the root's piece",
                names,
            )
        )
    if split:
        reasons.append(
            Reason("part_disconnected", f"{', '.join(split)} fall(s) apart into pieces", tuple(split))
        )
    return reasons
