"""The studio's small gallery: valid sampled designs of every appendage count, shipped as
``gallery.json`` beside this module, so that a newcomer has bodies to start from.

With a genome model loaded, each entry's genome is the model's encoding of the design
(what the studio slerps from); without one, the designs themselves are still shown.
Rebuild with ``python -m backend.api._gallery`` (deterministic: same seed, same file).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from backend.compiler import compile_design
from backend.design import Design, sample_design

GALLERY_PATH = Path(__file__).with_name("gallery.json")
"""The shipped gallery file (a JSON list of ``{"id", "design"}``)."""
GALLERY_SEED = 2026
"""Seed of the sampler that made the shipped gallery."""
PER_COUNT = 2
"""Designs per appendage count (1-5)."""
MAX_GALLERY_JOINTS = 14
"""Joint cap for gallery bodies (the paper's built robots had 9-15 joints)."""


@dataclass(frozen=True)
class GalleryItem:
    id: str
    """``a{n_appendages}-{k}``."""
    design: Design


def make_gallery(*, seed: int = GALLERY_SEED, per_count: int = PER_COUNT) -> list[GalleryItem]:
    """``per_count`` fully valid designs (128³ compile) of each appendage count 1-5."""
    rng = np.random.default_rng(seed)
    out = []
    for n in range(1, 6):
        k = 0
        while k < per_count:
            d = sample_design(rng, n_appendages=n)
            if d.n_joints <= MAX_GALLERY_JOINTS and compile_design(d, resolution=128).valid:
                out.append(GalleryItem(id=f"a{n}-{k}", design=d))
                k += 1
    return out


@cache
def load_gallery() -> tuple[GalleryItem, ...]:
    """The shipped gallery (read once)."""
    raw = json.loads(GALLERY_PATH.read_text())
    return tuple(GalleryItem(id=e["id"], design=Design.from_dict(e["design"])) for e in raw)


if __name__ == "__main__":
    items = make_gallery()
    GALLERY_PATH.write_text(
        json.dumps([{"id": g.id, "design": g.design.to_dict()} for g in items], indent=1) + "\n"
    )
    print(f"wrote {len(items)} designs to {GALLERY_PATH}")  # noqa: T201
