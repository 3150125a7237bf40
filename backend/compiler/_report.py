"""The compiler's verdict on a design, as typed frozen values.

:class:`Reason` is the one "why not" of the project: the compiler's validity reasons,
the fabrication stage's rejections and the API's messages all use it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Reason:
    """Why a design is not valid, or cannot be built."""

    code: str
    """Stable snake_case code (the compiler's :data:`ALL_CODES`, or a fabrication code)."""
    message: str
    """One plain sentence naming the parts."""
    parts: tuple[str, ...] = ()
    """Names of the parts involved (compiler part names, e.g. ``a1_s2``; a joint is named
    by its child segment)."""

    def to_dict(self) -> dict[str, object]:
        """The JSON form: ``{"code", "message", "parts": [...]}``."""
        return {"code": self.code, "message": self.message, "parts": list(self.parts)}


@dataclass(frozen=True)
class CompileReport:
    """What ``morpho compile`` writes to ``report.json``, typed; :meth:`to_dict` is that JSON."""

    valid: bool
    """No reason at all (the compiler's full check)."""
    geometric_valid: bool
    """The paper's check: inside the grid and no two appendages overlapping."""
    reasons: tuple[Reason, ...]
    """Why not valid (empty when valid)."""
    n_appendages: int
    n_joints: int
    topology: tuple[int, ...]
    """Segments per appendage."""
    volume_m3: float
    """Occupied voxels times the voxel volume, m³."""
    appendage_length_m: float
    """Summed segment lengths of all appendages, metres."""
    extent_m: tuple[tuple[float, float, float], tuple[float, float, float]]
    """World bounding box (min, max) of the occupied voxels' centres, metres."""
    size_m: tuple[float, float, float]
    """``extent_m`` max − min, metres."""
    resolution: int
    """Voxels per grid side of this compile."""
    grid_side_m: float
    """Edge of the grid cube, metres."""
    compile_ms: float
    """Wall time of voxels + graph + validity, milliseconds."""

    def to_dict(self) -> dict[str, object]:
        """The JSON report (lists for tuples, reasons as dicts)."""
        return {
            "valid": self.valid,
            "geometric_valid": self.geometric_valid,
            "reasons": [r.to_dict() for r in self.reasons],
            "n_appendages": self.n_appendages,
            "n_joints": self.n_joints,
            "topology": list(self.topology),
            "volume_m3": self.volume_m3,
            "appendage_length_m": self.appendage_length_m,
            "extent_m": [list(self.extent_m[0]), list(self.extent_m[1])],
            "size_m": list(self.size_m),
            "resolution": self.resolution,
            "grid_side_m": self.grid_side_m,
            "compile_ms": self.compile_ms,
        }
