"""Random designs by the paper's procedure (Appx. B.1).

1. The number of appendages, 1-5, in the ratio 1:6:18:34:45.
2. The total number of joints, uniform from the appendage count to 25, split at random
   among the appendages with at least one each (a uniform composition).
3. Every parameter uniform over its range; the activations are drawn so that exactly the
   chosen number of spokes is built (built ones in (0, 1], the others in [-1, 0]).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from backend.design._design import Design, Hub, Segment, Spoke
from backend.design._space import (
    HINGE_AXES,
    HUB_PARAMS,
    MAX_APPENDAGES,
    MAX_SEGMENTS,
    N_SPOKES,
    SEGMENT_PARAMS,
    SPOKE_PARAMS,
)

APPENDAGE_COUNT_RATIO: tuple[int, ...] = (1, 6, 18, 34, 45)
"""Relative frequency of 1..5 appendages (paper: 19,240 : 115,440 : ... : 865,000)."""


def _uniform(rng: np.random.Generator, specs, overrides: dict[str, float] | None = None) -> dict:
    out: dict[str, float | str] = {}
    for s in specs:
        if s.kind == "categorical":
            out[s.name] = HINGE_AXES[int(rng.integers(len(HINGE_AXES)))]
        else:
            out[s.name] = float(rng.uniform(s.low, s.high))
    if overrides:
        out.update(overrides)
    return out


def sample_segment_counts(
    rng: np.random.Generator, n_appendages: int, n_joints: int | None = None
) -> list[int]:
    """Segments per appendage: ``n_joints`` (uniform in [n_appendages, 25] if None) split
    uniformly at random over compositions with every part ≥ 1."""
    if n_joints is None:
        n_joints = int(rng.integers(n_appendages, MAX_SEGMENTS + 1))
    cuts = np.sort(rng.choice(np.arange(1, n_joints), size=n_appendages - 1, replace=False))
    edges = np.concatenate([[0], cuts, [n_joints]])
    return [int(x) for x in np.diff(edges)]


def sample_design(
    rng: np.random.Generator,
    *,
    n_appendages: int | None = None,
    segment_counts: list[int] | None = None,
) -> Design:
    """One design by the paper's procedure; fix ``n_appendages`` or ``segment_counts`` to
    draw from one appendage count or one topology (as the evaluation sets do)."""
    if segment_counts is not None:
        n_appendages = len(segment_counts)
    if n_appendages is None:
        p = np.asarray(APPENDAGE_COUNT_RATIO, dtype=np.float64)
        n_appendages = int(rng.choice(np.arange(1, MAX_APPENDAGES + 1), p=p / p.sum()))
    if segment_counts is None:
        segment_counts = sample_segment_counts(rng, n_appendages)
    built = set(rng.choice(N_SPOKES, size=n_appendages, replace=False).tolist())
    hub = Hub(**_uniform(rng, HUB_PARAMS))
    spokes = []
    for i in range(N_SPOKES):
        act = rng.uniform(0.0, 1.0)
        # Built: (0, 1]; not built: [-1, 0]. 1 - U maps [0, 1) onto (0, 1].
        activation = float(1.0 - act) if i in built else float(-act)
        spokes.append(Spoke(**_uniform(rng, SPOKE_PARAMS, {"activation": activation})))
    appendages = tuple(
        tuple(Segment(**_uniform(rng, SEGMENT_PARAMS)) for _ in range(n)) for n in segment_counts
    )
    return Design(hub=hub, spokes=tuple(spokes), appendages=appendages)


@dataclass
class SampleStats:
    """Acceptance bookkeeping of :func:`sample_designs` with a filter."""

    drawn: int = 0
    accepted: int = 0

    @property
    def acceptance_rate(self) -> float:
        return self.accepted / self.drawn if self.drawn else 0.0


def sample_designs(
    n: int,
    *,
    seed: int,
    accept: Callable[[Design], bool] | None = None,
    stats: SampleStats | None = None,
    max_draws: int | None = None,
) -> Iterator[Design]:
    """``n`` designs from one seeded stream; with ``accept``, keep drawing until ``n`` pass.

    The stream is reproducible: the same seed yields the same designs in the same order.
    ``max_draws`` (default ``100 * n``) bounds the work when the filter rejects nearly all.
    """
    rng = np.random.default_rng(seed)
    stats = stats if stats is not None else SampleStats()
    limit = max_draws if max_draws is not None else 100 * max(n, 1)
    while stats.accepted < n:
        if stats.drawn >= limit:
            raise RuntimeError(f"only {stats.accepted} of {n} designs accepted after {stats.drawn} draws")
        design = sample_design(rng)
        stats.drawn += 1
        if accept is None or accept(design):
            stats.accepted += 1
            yield design
