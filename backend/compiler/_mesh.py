"""Per-part surface meshes for viewing: SDF on a lattice, then marching cubes."""

from __future__ import annotations

import numpy as np
import trimesh

from backend.compiler._parts import Part

DEFAULT_MESH_PITCH_M = 0.004
"""Lattice pitch for view meshes (4 mm: live in the studio, smooth enough to read)."""


def part_mesh(part: Part, *, pitch_m: float = DEFAULT_MESH_PITCH_M) -> trimesh.Trimesh:
    """Watertight surface of ``part`` in metres (world frame); empty if it has no volume."""
    from skimage.measure import marching_cubes

    b = part.bounds_m
    # One empty layer on each side so that the surface closes (watertight).
    origin = b[0] - 2 * pitch_m
    shape = tuple(np.ceil((b[1] - b[0]) / pitch_m).astype(int) + 5)
    sdf = part.evaluate_lattice(origin, pitch_m, shape)
    if not (sdf < 0).any():
        return trimesh.Trimesh()
    verts, faces, _, _ = marching_cubes(sdf, level=0.0, spacing=(pitch_m,) * 3)
    return trimesh.Trimesh(verts + origin, faces, process=False)


def part_meshes(parts: list[Part], *, pitch_m: float = DEFAULT_MESH_PITCH_M) -> dict[str, trimesh.Trimesh]:
    """``{part name: mesh}`` for every part with volume."""
    out = {}
    for p in parts:
        m = part_mesh(p, pitch_m=pitch_m)
        if len(m.faces):
            out[p.name] = m
    return out
