"""The studio's engine room: one object that decodes, compiles and meshes designs for
both the HTTP API and the Viser studio, so the two always show the same thing.

Results are memoised per design (designs are frozen and hashable), which makes a slerp
slider that revisits a position, or a toggle that redraws the same body, cost nothing.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from backend.compiler import CompiledDesign, compile_design, part_mesh
from backend.design import Design

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class _LRU(Generic[K, V]):
    """A small thread-safe least-recently-used cache (studio callbacks run in a pool)."""

    def __init__(self, size: int) -> None:
        self._size = size
        self._data: OrderedDict[K, V] = OrderedDict()
        self._lock = threading.Lock()

    def get_or_make(self, key: K, make: Callable[[], V]) -> V:
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                return self._data[key]
        value = make()  # outside the lock: two threads may both build, the last one wins
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            while len(self._data) > self._size:
                self._data.popitem(last=False)
        return value


@dataclass(frozen=True)
class ServiceConfig:
    """How the studio compiles and meshes designs for display."""

    resolution: int = 128
    """Voxels per side of the compile behind every report (``morpho compile``'s default,
    so the studio's validity verdict is the CLI's)."""
    view_pitch_m: float = 0.006
    """Lattice pitch of the display meshes, metres (coarser than the 4 mm CLI meshes:
    half the triangles and time, still smooth at studio zoom; see ``docs/studio.md``)."""
    cache_size: int = 128
    """Designs whose compile and meshes are kept in memory."""


@dataclass(frozen=True)
class ViewPart:
    """One part's display mesh, in metres in the world frame (hub centre at the origin)."""

    name: str
    """``root`` or ``a{appendage}_s{segment}`` (the compiler's part name)."""
    appendage: int
    """Appendage index, −1 for the root."""
    segment: int
    """Segment index along the appendage, −1 for the root."""
    count: int
    """Segments in the part's appendage (0 for the root)."""
    vertices: np.ndarray
    """(V, 3) float32 vertex positions, metres."""
    faces: np.ndarray
    """(F, 3) uint32 triangles, outward winding."""


class DesignService:
    """Compile and mesh designs (memoised); the single path used by API and studio."""

    def __init__(self, config: ServiceConfig | None = None) -> None:
        self.config = config or ServiceConfig()
        self._compiled: _LRU[Design, CompiledDesign] = _LRU(self.config.cache_size)
        self._views: _LRU[Design, tuple[ViewPart, ...]] = _LRU(self.config.cache_size)

    def compile(self, design: Design) -> CompiledDesign:
        """The design compiled at :attr:`ServiceConfig.resolution` (memoised)."""
        return self._compiled.get_or_make(
            design, lambda: compile_design(design, resolution=self.config.resolution)
        )

    def view_parts(self, design: Design) -> tuple[ViewPart, ...]:
        """Display meshes of every part with volume, root first (memoised)."""
        return self._views.get_or_make(design, lambda: self._mesh(design))

    def _mesh(self, design: Design) -> tuple[ViewPart, ...]:
        out = []
        for p in self.compile(design).parts:
            m = part_mesh(p, pitch_m=self.config.view_pitch_m)
            if len(m.faces):
                out.append(
                    ViewPart(
                        name=p.name,
                        appendage=p.appendage,
                        segment=p.segment,
                        count=p.count,
                        vertices=np.asarray(m.vertices, dtype=np.float32),
                        faces=np.asarray(m.faces, dtype=np.uint32),
                    )
                )
        return tuple(out)
