"""The genome walk of one studio tab, free of any GUI: four corner genomes, a slerp
between the first two or a 2-D pad across all four, nudges, and a history to step back.

The genome on show (:attr:`Explorer.z`) is a function of the corners and the slider
positions, so stepping back restores exactly what was on screen.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from backend.design import Design
from backend.genome import LATENT_DIM
from backend.service import DesignService, unit_genome

Mode = Literal["slerp", "pad"]
CORNER_NAMES = ("A", "B", "C", "D")
"""Corner genomes: the slider walks A → B; the pad spans A (0,0), B (1,0), C (0,1), D (1,1)."""
MAX_HISTORY = 200
"""Steps kept for "Back"."""
T_STEP = 0.01
"""Slider resolution: positions are snapped to it, so a position is one cached genome."""
PAD_STEP = 0.05
"""Pad resolution (21 × 21 positions)."""


def snap(x: float, step: float) -> float:
    """``x`` clipped to [0, 1] and rounded to a multiple of ``step`` (2 decimals)."""
    return round(round(float(np.clip(x, 0.0, 1.0)) / step) * step, 2)


def nudge(z: np.ndarray, direction: np.ndarray, angle_rad: float) -> np.ndarray:
    """Move the unit genome ``z`` by ``angle_rad`` along the great circle toward ``direction``.

    Only the part of ``direction`` tangent to the sphere at ``z`` counts; the result is
    ``cos(θ) z + sin(θ) d`` with ``d`` that unit tangent, so it stays exactly on S³¹ and
    lies ``|θ|`` radians from ``z``. Raises ``ValueError`` if ``direction`` is parallel to ``z``.
    """
    z = unit_genome(z)
    d = np.asarray(direction, dtype=np.float64).reshape(-1)
    if d.shape != (LATENT_DIM,) or not np.all(np.isfinite(d)):
        raise ValueError(f"a nudge direction needs {LATENT_DIM} finite numbers")
    d = d - (d @ z) * z
    n = np.linalg.norm(d)
    if n < 1e-9:
        raise ValueError("that direction is parallel to the genome: a nudge along it does not move it")
    d /= n
    return unit_genome(np.cos(angle_rad) * z + np.sin(angle_rad) * d)


def axis_direction(dim: int, *, sign: float = 1.0) -> np.ndarray:
    """Unit vector along genome dimension ``dim`` (0-31), times the sign of ``sign``."""
    if not 0 <= dim < LATENT_DIM:
        raise ValueError(f"genome dimension must be in [0, {LATENT_DIM - 1}], got {dim}")
    e = np.zeros(LATENT_DIM)
    e[dim] = 1.0 if sign >= 0 else -1.0
    return e


@dataclass(frozen=True)
class WalkState:
    """Everything that fixes the genome on show."""

    corners: np.ndarray
    """(4, 32) unit corner genomes A, B, C, D."""
    mode: Mode = "slerp"
    t: float = 0.0
    """Slider position A (0) → B (1)."""
    u: float = 0.0
    """Pad position along A→B and C→D."""
    v: float = 0.0
    """Pad position along A→C and B→D."""
    anchor: Design | None = None
    """The design corner A stands for, when A came from opening a design: at A the walk
    shows this design itself, not the decode of its genome (which may differ)."""


class Explorer:
    """One tab's walk through the genome space (all genome math goes through ``service``)."""

    def __init__(self, service: DesignService, rng: np.random.Generator) -> None:
        self.service = service
        self.rng = rng
        corners = np.stack([service.random_genome(rng) for _ in CORNER_NAMES])
        self.state = WalkState(corners=corners)
        self.history: list[WalkState] = []

    @property
    def z(self) -> np.ndarray:
        """The genome on show (32,) on S³¹."""
        s = self.state
        if s.mode == "slerp":
            return self.service.slerp(s.corners[0], s.corners[1], s.t)
        return self.service.slerp4(s.corners, s.u, s.v)

    def corner(self, name: str) -> np.ndarray:
        return self.state.corners[CORNER_NAMES.index(name)]

    # ----- continuous moves (sliders): not recorded in the history --------------------------
    def set_t(self, t: float) -> None:
        self.state = replace(self.state, mode="slerp", t=snap(t, T_STEP))

    def set_pad(self, u: float, v: float) -> None:
        self.state = replace(self.state, mode="pad", u=snap(u, PAD_STEP), v=snap(v, PAD_STEP))

    @property
    def at_anchor(self) -> Design | None:
        """The opened design if the walk stands exactly at corner A and A has one."""
        s = self.state
        at_a = s.t == 0.0 if s.mode == "slerp" else (s.u, s.v) == (0.0, 0.0)
        return s.anchor if at_a else None

    def where(self) -> str:
        """The position on show in words (``t = 0.35`` or ``u = 0.50, v = 0.25``)."""
        s = self.state
        return f"t = {s.t:.2f}" if s.mode == "slerp" else f"u = {s.u:.2f}, v = {s.v:.2f}"

    def neighbours(self, *, reach: int = 5) -> list[tuple[str, np.ndarray]]:
        """Positions up to ``reach`` slider steps away, nearest first, as ``(words, z)``
        (computed exactly as :attr:`z` would be there, so they are cache keys)."""
        s = self.state
        out: list[tuple[float, str, np.ndarray]] = []
        if s.mode == "slerp":
            for k in range(-reach, reach + 1):
                t = snap(s.t + k * T_STEP, T_STEP)
                if k and t != s.t:
                    out.append((abs(k), f"t = {t:.2f}", self.service.slerp(s.corners[0], s.corners[1], t)))
        else:
            r = min(reach, 2)
            for i in range(-r, r + 1):
                for j in range(-r, r + 1):
                    u, v = snap(s.u + i * PAD_STEP, PAD_STEP), snap(s.v + j * PAD_STEP, PAD_STEP)
                    if (i or j) and (u, v) != (s.u, s.v):
                        out.append(
                            (i * i + j * j, f"u = {u:.2f}, v = {v:.2f}", self.service.slerp4(s.corners, u, v))
                        )
        out.sort(key=lambda x: x[0])
        seen: set[str] = set()
        unique = []
        for _, w, z in out:  # near the ends several steps snap to the same position
            if w not in seen:
                seen.add(w)
                unique.append((w, z))
        return unique

    def track(self, *, limit: int = 121) -> list[np.ndarray]:
        """The genomes the sliders can reach from here, nearest first (at most ``limit``):
        the whole A→B track in slerp mode, the nearest pad positions in pad mode. Each is
        computed exactly as :attr:`z` would be there, so a prefetch hits the same cache key."""
        s = self.state
        if s.mode == "slerp":
            ts = sorted(
                (snap(k * T_STEP, T_STEP) for k in range(round(1 / T_STEP) + 1)), key=lambda t: abs(t - s.t)
            )
            return [self.service.slerp(s.corners[0], s.corners[1], t) for t in ts[:limit]]
        n = round(1 / PAD_STEP) + 1
        grid = [
            (snap(i * PAD_STEP, PAD_STEP), snap(j * PAD_STEP, PAD_STEP)) for i in range(n) for j in range(n)
        ]
        grid.sort(key=lambda p: (p[0] - s.u) ** 2 + (p[1] - s.v) ** 2)
        return [self.service.slerp4(s.corners, u, v) for u, v in grid[:limit]]

    # ----- discrete steps: recorded, so "Back" undoes them ----------------------------------
    def _push(self) -> None:
        self.history.append(self.state)
        del self.history[:-MAX_HISTORY]

    def start_from(self, z: np.ndarray, *, anchor: Design | None = None) -> None:
        """Make ``z`` corner A and show it (slider and pad back at A); ``anchor``: the
        design ``z`` encodes, shown itself at A."""
        self._push()
        c = self.state.corners.copy()
        c[0] = unit_genome(z)
        self.state = replace(self.state, corners=c, t=0.0, u=0.0, v=0.0, anchor=anchor)

    def set_corner(self, name: str, z: np.ndarray) -> None:
        """Replace one corner (the genome on show moves if that corner weighs in)."""
        self._push()
        c = self.state.corners.copy()
        c[CORNER_NAMES.index(name)] = unit_genome(z)
        anchor = None if name == "A" else self.state.anchor
        self.state = replace(self.state, corners=c, anchor=anchor)

    def randomise(self, *names: str) -> None:
        """Fresh random genomes for the named corners."""
        self._push()
        c = self.state.corners.copy()
        for name in names:
            c[CORNER_NAMES.index(name)] = self.service.random_genome(self.rng)
        anchor = None if "A" in names else self.state.anchor
        self.state = replace(self.state, corners=c, anchor=anchor)

    def nudge(self, angle_rad: float, *, dim: int | None = None) -> np.ndarray:
        """Step the genome on show ``angle_rad`` along a random direction (``dim`` None) or
        along dimension ``dim``; the result becomes corner A. Returns the direction used."""
        direction = self.rng.standard_normal(LATENT_DIM) if dim is None else axis_direction(dim)
        moved = nudge(self.z, direction, angle_rad)
        self.start_from(moved)
        return direction

    def back(self) -> bool:
        """Undo the last discrete step; False when there is nothing to undo."""
        if not self.history:
            return False
        self.state = self.history.pop()
        return True
