"""The studio's small gallery: sampled designs of every appendage count, shipped as
``gallery.json`` beside this module, so that a newcomer has bodies to start from.

For each appendage count ``n`` there are two: ``a{n}-0`` has few joints and is buildable
where a bounded search finds one (the fabrication stage accepts it, so its kit downloads;
with fabrication's real hardware that is ``a1-0`` only, see :data:`BUILDABLE_DRAWS`),
``a{n}-1`` is valid with more joints (at least ``2n``).

With a genome model loaded, each entry's genome is the model's encoding of the design
(what the studio slerps from); without one, the designs themselves are still shown.
Rebuild with ``python -m backend.service._gallery`` (deterministic: same seed, same file).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from backend.compiler import FIT_RESOLUTION, VALIDITY_RESOLUTION, compile_design
from backend.design import Design, sample_design

GALLERY_PATH = Path(__file__).with_name("gallery.json")
"""The shipped gallery file (a JSON list of ``{"id", "design"}``)."""
GALLERY_SEED = 2026
"""Seed of the sampler that made the shipped gallery."""
MAX_GALLERY_JOINTS = 14
"""Joint cap for gallery bodies (the paper's built robots had 9-15 joints)."""


@dataclass(frozen=True)
class GalleryItem:
    id: str
    """``a{n_appendages}-{k}``."""
    design: Design


def buildable(design: Design) -> bool:
    """Accepted by the fabrication stage (its fit check, then the kit) and valid at the
    validity resolution (128³); cheapest verdict first, since most sampled designs fail."""
    from backend.fabrication import build_kit, plan_mounts

    if any(
        m.reasons
        for m in plan_mounts(compile_design(design, resolution=FIT_RESOLUTION), stop_at_failure=True)
    ):
        return False
    if not compile_design(design, resolution=VALIDITY_RESOLUTION).valid:
        return False
    return not build_kit(design).rejected


def gallery_pair(n: int, *, seed: int = GALLERY_SEED) -> tuple[GalleryItem, GalleryItem]:
    """The two gallery designs with ``n`` appendages, each from its own seeded stream (so
    each can be rebuilt alone, or all at once in parallel): ``a{n}-0``, the first sampled
    design with at most ``n + 1`` joints that is :func:`buildable` (longer chains almost
    never pass the fit check, ``docs/fabrication.md``), then ``a{n}-1``, the first valid one
    with at least two joints per appendage (at most :data:`MAX_GALLERY_JOINTS`)."""
    return buildable_entry(n, seed=seed), rich_entry(n, seed=seed)


BUILDABLE_DRAWS = 150
"""Designs of at most ``n + 1`` joints tried per appendage count for a buildable one.
Fabrication's hardware (real servo case, frames, walled inserts, cable slots) accepts almost
no sampled body beyond one joint (``docs/fabrication.md``: 0 of 300 valid designs pass its
fit check), so the search is bounded and falls back to the first valid one."""


def buildable_entry(n: int, *, seed: int = GALLERY_SEED) -> GalleryItem:
    """``a{n}-0`` of :func:`gallery_pair` (stream ``[seed, n]``): the first of
    :data:`BUILDABLE_DRAWS` draws with at most ``n + 1`` joints that is :func:`buildable`,
    else the first of them that is valid (its kit is then rejected, with its reasons)."""
    rng = np.random.default_rng([seed, n])
    fallback: Design | None = None
    tried = 0
    while tried < BUILDABLE_DRAWS or fallback is None:
        d = sample_design(rng, n_appendages=n)
        if d.n_joints > n + 1:
            continue
        tried += 1
        if tried <= BUILDABLE_DRAWS and buildable(d):
            return GalleryItem(id=f"a{n}-0", design=d)
        if fallback is None and compile_design(d, resolution=VALIDITY_RESOLUTION).valid:
            fallback = d
    return GalleryItem(id=f"a{n}-0", design=fallback)


def rich_entry(n: int, *, seed: int = GALLERY_SEED) -> GalleryItem:
    """``a{n}-1`` of :func:`gallery_pair` (stream ``[seed, n, 1]``)."""
    rng = np.random.default_rng([seed, n, 1])
    while True:
        d = sample_design(rng, n_appendages=n)
        joints_ok = 2 * n <= d.n_joints <= MAX_GALLERY_JOINTS
        if joints_ok and compile_design(d, resolution=VALIDITY_RESOLUTION).valid:
            return GalleryItem(id=f"a{n}-1", design=d)


def make_gallery(*, seed: int = GALLERY_SEED) -> list[GalleryItem]:
    """Per appendage count 1-5, :func:`gallery_pair`."""
    return [g for n in range(1, 6) for g in gallery_pair(n, seed=seed)]


def write_gallery(items: list[GalleryItem], path: Path = GALLERY_PATH) -> None:
    """``items`` as the shipped gallery file."""
    path.write_text(json.dumps([{"id": g.id, "design": g.design.to_dict()} for g in items], indent=1) + "\n")


@cache
def load_gallery() -> tuple[GalleryItem, ...]:
    """The shipped gallery (read once)."""
    raw = json.loads(GALLERY_PATH.read_text())
    return tuple(GalleryItem(id=e["id"], design=Design.from_dict(e["design"])) for e in raw)


if __name__ == "__main__":
    items = make_gallery()
    print("\n".join(f"{g.id}: topology {g.design.topology}" for g in items))  # noqa: T201
    write_gallery(items)
    print(f"wrote {len(items)} designs to {GALLERY_PATH}")  # noqa: T201
