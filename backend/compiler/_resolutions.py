"""The named grid resolutions of the project, each with the reason it is what it is.

A compile's verdict depends on its resolution (a thin segment can pass at 64³ and touch
its neighbour at 128³), so every place that compiles for a purpose names the purpose
here instead of writing a number.
"""

from __future__ import annotations

from backend.compiler._grid import DEFAULT_RESOLUTION

VALIDITY_RESOLUTION = DEFAULT_RESOLUTION
"""The paper's 128³ grid: the validity verdict of ``morpho compile``, the genome's
training data and evaluation, and the gallery."""
FIT_RESOLUTION = 64
"""The fabrication stage's compile (its fit check and the sampler's filter): 64³ keeps
the 5 mm-class joint hardware two voxels wide while costing an eighth of 128³."""
STUDIO_RESOLUTION = VALIDITY_RESOLUTION
"""The studio's and the API's report: the CLI's verdict, so both say the same."""
MIN_API_RESOLUTION = 16
"""Coarsest compile the API accepts (below it a 1 cm segment is under one voxel)."""
