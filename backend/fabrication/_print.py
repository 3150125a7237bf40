"""Print layout: each part laid flat on the bed, the bed-size check, a support estimate.

Orientation: of the part's stable resting poses (``trimesh.poses.compute_stable_poses``:
each face of its convex hull over which its centre of mass lies), the one with the most
surface within the first layer: its largest flat face on the bed (a knuckle's cut plane, a
pocket's floor side, the hub's flat); then it is turned
about the vertical so that its footprint's oriented bounding rectangle is axis-aligned with
the long side along the bed's x, and moved to rest at z = 0 with its footprint's corner at
the origin. PrusaSlicer then finds material in the first layer without re-orienting.

Bed check: the footprint (and height) must fit ``bed_m`` (a part that does not is reported
as ``part_too_big``; with ``reject_oversize`` it rejects the design).

Support estimate: every downward face steeper than ``overhang_deg`` from vertical (its
normal within ``90° − overhang_deg`` of straight down) and above the first layer needs
support under it. Support volume = Σ (face area projected on the bed × its height above
the bed) × ``support_density`` (fitted to PrusaSlicer); the columns are taken down to the
bed. Grams at the PLA density.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from backend.fabrication._hardware import MM, PLA_DENSITY_KG_M3

if TYPE_CHECKING:
    import trimesh


@dataclass(frozen=True)
class PrintConfig:
    """The printer the layout is checked against."""

    bed_m: tuple[float, float, float] = (0.250, 0.210, 0.210)
    """Build volume x, y, z (default: a Prusa MK4-class 250 × 210 × 220 mm bed, z 210 kept
    below the MK4's 220 for the brim and skirt)."""
    reject_oversize: bool = True
    """Reject a design with a part that does not fit (False: report it only)."""
    overhang_deg: float = 45.0
    """Overhangs below this angle from the horizontal print without support (the usual
    FDM rule; PrusaSlicer's default support threshold is 55° from vertical, similar)."""
    support_density: float = 0.5
    """Printed share of a support column's volume, fitted to PrusaSlicer 2.5 (default profile
    with ``--support-material``) on the three parts of the two-joint print kit: the slicer's
    support grams 25.1 / 17.0 / 12.5 g against 27.6 / 12.1 / 11.8 g estimated (least squares
    0.49; the slicer also supports pockets and holes, and adds dense interface layers, which a
    plain 15 % pattern density misses by 3-5x). ``benchmarks/bench_kit.py --slicer``."""
    first_layer_m: float = 0.3 * MM
    """Faces lower than this rest on the bed (need no support)."""


@dataclass(frozen=True)
class PrintLayout:
    """One part placed for printing."""

    part: str
    T_bed_world: np.ndarray
    """(4, 4) from the assembly frame to the bed frame (bed corner at the origin, z up)."""
    size_m: tuple[float, float, float]
    """Bounding box of the placed part on the bed."""
    fits_bed: bool
    overhang_area_m2: float
    """Area of the faces that need support (projected on the bed)."""
    support_g: float
    """Estimated support material, grams of PLA."""
    first_layer_area_m2: float
    """Area of the faces that lie within the first layer (what sticks to the bed)."""

    def to_dict(self) -> dict:
        return {
            "part": self.part,
            "stl": f"print/{self.part}.stl",
            "T_bed_world": np.round(self.T_bed_world, 7).tolist(),
            "size_mm": [round(s * 1000, 1) for s in self.size_m],
            "fits_bed": self.fits_bed,
            "overhang_area_cm2": round(self.overhang_area_m2 * 1e4, 2),
            "support_g": round(self.support_g, 1),
            "first_layer_area_cm2": round(self.first_layer_area_m2 * 1e4, 2),
        }


def _turn_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def lay_flat(name: str, mesh: trimesh.Trimesh, config: PrintConfig | None = None) -> PrintLayout:
    """Place ``mesh`` (metres, world) for printing; see the module docstring."""
    import trimesh

    cfg = config or PrintConfig()
    try:
        poses, probs = trimesh.poses.compute_stable_poses(mesh, n_samples=1, seed=0)
    except (ValueError, IndexError, np.linalg.LinAlgError):  # a degenerate hull: keep the pose
        poses, probs = np.eye(4)[None], np.ones(1)
    verts, faces_i = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    areas = np.asarray(mesh.area_faces)

    def contact(P: np.ndarray) -> float:
        z = verts @ P[2, :3] + P[2, 3]
        return float(areas[(z[faces_i].max(axis=1) - z.min()) < cfg.first_layer_m].sum())

    # The stable pose with the most area in the first layer: its largest stable face.
    T = (
        np.asarray(max(zip(poses, probs, strict=True), key=lambda pp: (round(contact(pp[0]), 9), pp[1]))[0])
        if len(poses)
        else np.eye(4)
    )
    v = trimesh.transform_points(verts, T)
    T2, extents = trimesh.bounds.oriented_bounds_2D(v[:, :2])
    R = np.eye(4)
    R[:2, :2], R[:2, 3] = T2[:2, :2], T2[:2, 2]
    if np.linalg.det(R[:2, :2]) < 0:  # a mirror would print the mirrored part: flip x back
        R[0, :] *= -1.0
    if extents[1] > extents[0]:
        R = _turn_z(np.pi / 2) @ R
    T = R @ T
    v = trimesh.transform_points(verts, T)
    shift = np.eye(4)
    shift[:3, 3] = -v.min(axis=0)
    T = shift @ T
    v = v - v.min(axis=0)
    size = v.max(axis=0)
    fits = bool(np.all(size <= np.asarray(cfg.bed_m) + 1e-9))
    n = np.asarray(mesh.face_normals) @ T[:3, :3].T
    tri = v[faces_i]
    z = tri[:, :, 2].mean(axis=1)
    down = n[:, 2] < -np.sin(np.deg2rad(cfg.overhang_deg))
    need = down & (tri[:, :, 2].min(axis=1) > cfg.first_layer_m)
    proj = areas * np.abs(n[:, 2])
    overhang = float(proj[need].sum())
    first = float(areas[tri[:, :, 2].max(axis=1) < cfg.first_layer_m].sum())
    support_m3 = float((proj[need] * z[need]).sum()) * cfg.support_density
    return PrintLayout(
        name,
        T,
        (float(size[0]), float(size[1]), float(size[2])),
        fits,
        overhang,
        support_m3 * PLA_DENSITY_KG_M3 * 1000.0,
        first,
    )
