"""The design parameters as one fixed-length vector in [0, 1]^D: the raw-CMA-ES baseline.

CMA-ES needs a vector of fixed length, a design has a variable topology. The layout:

- 39 root parameters (hub 4, spoke 0..4 × 7), each mapped linearly from its range
  (:data:`~backend.design.HUB_PARAMS`, ``SPOKE_PARAMS``) onto [0, 1];
- per appendage slot (one per spoke, :data:`N_SLOTS`): one count gene in [0, 1] mapped
  to 1..:data:`SLOT_SEGMENTS` segments, then :data:`SLOT_SEGMENTS` × 12 segment genes
  (the hinge axis is ``lateral`` below 0.5).

A slot is used iff its spoke is built (activation > 0, the design's own rule), in spoke
order. When the counts add up to more than 25 segments, the longest chains lose one
segment at a time until they fit. D = 39 + 5 × (1 + 10 × 12) = 644.
Each parameter is snapped to the centre of its token bin (the paper's table), like a
decoded genome's. Every value of the vector decodes to a valid :class:`~backend.design.Design` (out-of-range
entries are clipped), so the baseline never loses an evaluation to a malformed design.
"""

from __future__ import annotations

import numpy as np

from backend.design import (
    HINGE_AXES,
    HUB_PARAMS,
    MAX_SEGMENTS,
    N_SPOKES,
    SEGMENT_PARAMS,
    SPOKE_PARAMS,
    Design,
)
from backend.design._design import Hub, Segment, Spoke

N_SLOTS = N_SPOKES
"""One appendage slot per spoke."""
SLOT_SEGMENTS = 10
"""Segments a slot can hold: 10 × 5 = 50 ≥ 25 leaves every topology with ≤ 10 segments per
appendage reachable (a 25-segment single appendage is not; at 12 genes per segment every
extra slot segment adds 60 dimensions to a search that already has 644)."""
N_ROOT = len(HUB_PARAMS) + N_SPOKES * len(SPOKE_PARAMS)
SLOT_DIM = 1 + SLOT_SEGMENTS * len(SEGMENT_PARAMS)
RAW_DIM = N_ROOT + N_SLOTS * SLOT_DIM
"""644: the raw search space's dimension."""


def _value(spec, u: float):
    u = float(np.clip(u, 0.0, 1.0))
    if spec.kind == "categorical":
        return HINGE_AXES[0] if u < 0.5 else HINGE_AXES[1]
    # Snapped to its token bin's centre, as every decoded genome's parameters are: both
    # searches then move in the same discrete design space, and repeats hit the cache.
    return float(spec.bin_centre(spec.bin_of(spec.low + u * (spec.high - spec.low))))


def _unit(spec, value) -> float:
    if spec.kind == "categorical":
        return 0.25 if value == HINGE_AXES[0] else 0.75
    return (float(value) - spec.low) / (spec.high - spec.low)


def _counts(x: np.ndarray, built: tuple[int, ...]) -> list[int]:
    """Segment counts of the built slots, trimmed (longest first) to ≤ MAX_SEGMENTS in all."""
    genes = np.clip(x[[N_ROOT + s * SLOT_DIM for s in built]], 0.0, 1.0)
    counts = np.minimum(1 + np.floor(genes * SLOT_SEGMENTS).astype(int), SLOT_SEGMENTS)
    while counts.sum() > MAX_SEGMENTS:
        counts[int(np.argmax(counts))] -= 1
    return [int(c) for c in counts]


def vector_to_design(x: np.ndarray) -> Design:
    """The design of a raw vector (RAW_DIM,) (entries clipped to [0, 1])."""
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (RAW_DIM,):
        raise ValueError(f"raw design vector must have {RAW_DIM} entries, got shape {x.shape}")
    hub = Hub(**{s.name: _value(s, x[i]) for i, s in enumerate(HUB_PARAMS)})
    spokes = []
    for k in range(N_SPOKES):
        off = len(HUB_PARAMS) + k * len(SPOKE_PARAMS)
        vals = {s.name: _value(s, x[off + i]) for i, s in enumerate(SPOKE_PARAMS)}
        spokes.append(Spoke(**vals))
    probe = Design(hub=hub, spokes=tuple(spokes), appendages=_placeholder(spokes))
    built = probe.built_spokes
    chains = []
    for slot, n in zip(built, _counts(x, built), strict=True):
        base = N_ROOT + slot * SLOT_DIM + 1
        chain = []
        for j in range(n):
            off = base + j * len(SEGMENT_PARAMS)
            chain.append(Segment(**{s.name: _value(s, x[off + i]) for i, s in enumerate(SEGMENT_PARAMS)}))
        chains.append(tuple(chain))
    return Design(hub=hub, spokes=tuple(spokes), appendages=tuple(chains))


def _placeholder(spokes: list[Spoke]) -> tuple[tuple[Segment, ...], ...]:
    """One-segment chains for every built spoke, only to ask the design which are built."""
    seg = Segment(**{s.name: _value(s, 0.5) for s in SEGMENT_PARAMS})
    n_built = max(sum(s.activation > 0 for s in spokes), 1)  # none built: the largest one is
    return ((seg,),) * n_built


def design_to_vector(design: Design) -> np.ndarray:
    """A raw vector (RAW_DIM,) that decodes to ``design`` (chains longer than
    :data:`SLOT_SEGMENTS` are cut); unused genes are 0.5."""
    x = np.full(RAW_DIM, 0.5)
    for i, s in enumerate(HUB_PARAMS):
        x[i] = _unit(s, getattr(design.hub, s.name))
    for k, sp in enumerate(design.spokes):
        off = len(HUB_PARAMS) + k * len(SPOKE_PARAMS)
        for i, s in enumerate(SPOKE_PARAMS):
            x[off + i] = _unit(s, getattr(sp, s.name))
    for slot, chain in zip(design.built_spokes, design.appendages, strict=True):
        base = N_ROOT + slot * SLOT_DIM
        n = min(len(chain), SLOT_SEGMENTS)
        x[base] = (n - 0.5) / SLOT_SEGMENTS
        for j, seg in enumerate(chain[:n]):
            off = base + 1 + j * len(SEGMENT_PARAMS)
            for i, s in enumerate(SEGMENT_PARAMS):
                x[off + i] = _unit(s, getattr(seg, s.name))
    return x
