"""What the studio and the API show of a design: its report, graph and display meshes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.compiler import CompileReport, KinematicGraph
from backend.design import Design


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


@dataclass(frozen=True)
class DesignView:
    """What the studio shows of a design: the report, the graph and the display meshes."""

    design: Design
    report: CompileReport
    """:meth:`CompiledDesign.report` at :attr:`ServiceConfig.resolution`."""
    graph: KinematicGraph
    parts: tuple[ViewPart, ...]
    """Display meshes, root first."""

    @property
    def valid(self) -> bool:
        return self.report.valid


def view_glb(view: DesignView) -> bytes:
    """The display meshes of ``view`` as GLB bytes (one named node per part)."""
    import trimesh

    scene = trimesh.Scene()
    for p in view.parts:
        scene.add_geometry(
            trimesh.Trimesh(p.vertices, p.faces, process=False), geom_name=p.name, node_name=p.name
        )
    return bytes(scene.export(file_type="glb"))
