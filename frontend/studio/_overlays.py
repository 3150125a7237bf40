"""What the inspector can lay over the body: the voxel grid and the kinematic graph.

The voxels come from a :class:`~backend.compiler.CompiledDesign`, the graph from its
:class:`~backend.compiler.KinematicGraph`; all vectorised numpy, positions in metres in the
world frame (hub centre at the origin, +z up).
"""

from __future__ import annotations

import numpy as np
import trimesh
import viser

from backend.compiler import CompiledDesign, KinematicGraph
from frontend.studio._colours import part_rgb

VOXEL_NODE = "/overlay/voxels"
GRID_BOX_NODE = "/overlay/grid_box"
GRAPH_NODE = "/overlay/graph"
HINGE_HALF_LENGTH_M = 0.022
"""Half the drawn length of each hinge axis."""
JOINT_RADIUS_M = 0.0045
"""Radius of the sphere drawn at each joint (the root node is twice that)."""


def surface_voxels(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Occupied voxels with at least one empty face-neighbour: ``(index (N, 3), label (N,))``.

    The interior cannot be seen, so drawing only the shell keeps the instance count low.
    """
    occ = labels > 0
    pad = np.pad(occ, 1, constant_values=False)
    inner = (
        pad[:-2, 1:-1, 1:-1]
        & pad[2:, 1:-1, 1:-1]
        & pad[1:-1, :-2, 1:-1]
        & pad[1:-1, 2:, 1:-1]
        & pad[1:-1, 1:-1, :-2]
        & pad[1:-1, 1:-1, 2:]
    )
    idx = np.argwhere(occ & ~inner)
    return idx, labels[tuple(idx.T)]


def label_colours(cd: CompiledDesign) -> np.ndarray:
    """(max label + 1, 3) uint8 colour per part label (row 0, empty, unused)."""
    table = np.zeros((max(p.part_id for p in cd.parts) + 1, 3), dtype=np.uint8)
    for p in cd.parts:
        table[p.part_id] = part_rgb(p.appendage, p.segment, p.count)
    return table


def grid_box_segments(side_m: float) -> np.ndarray:
    """(12, 2, 3) edges of the grid cube of side ``side_m`` centred on the origin."""
    h = side_m / 2
    corners = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)])
    pairs = [(i, j) for i in range(8) for j in range(i + 1, 8) if bin(i ^ j).count("1") == 1]
    return corners[np.array(pairs)]


def draw_voxels(scene: viser.SceneApi, cd: CompiledDesign) -> list[viser.SceneNodeHandle]:
    """The part-label volume as boxes (its visible shell), coloured like the parts, and
    the grid cube's outline; returns the handles drawn."""
    idx, lab = surface_voxels(cd.labels)
    h = cd.grid.pitch_m
    box = trimesh.creation.box(extents=(0.9 * h,) * 3)
    pos = cd.grid.centres_m(idx).astype(np.float32)
    boxes = scene.add_batched_meshes_simple(
        VOXEL_NODE,
        np.asarray(box.vertices, dtype=np.float32),
        np.asarray(box.faces, dtype=np.uint32),
        batched_wxyzs=np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (len(pos), 1)),
        batched_positions=pos,
        batched_colors=label_colours(cd)[lab],
        lod="off",
    )
    outline = scene.add_line_segments(
        GRID_BOX_NODE,
        grid_box_segments(cd.grid.side_m).astype(np.float32),
        colors=(120, 120, 130),
        thickness=1.5,
        thickness_units="screen",
    )
    return [boxes, outline]


def graph_segments(g: KinematicGraph) -> tuple[np.ndarray, np.ndarray]:
    """``(edges (E, 2, 3), hinge axes (J, 2, 3))``: chain edges and a short segment along
    each joint's hinge axis, centred on the joint."""
    edges = g.positions_m[g.edges]
    joints = g.positions_m[1:]
    axes = g.axes[1:] * HINGE_HALF_LENGTH_M
    hinges = np.stack([joints - axes, joints + axes], axis=1)
    return edges, hinges


def draw_graph(scene: viser.SceneApi, g: KinematicGraph) -> list[viser.SceneNodeHandle]:
    """Joints (spheres coloured by appendage), chain edges (dark) and hinge axes (orange);
    returns the handles drawn."""
    edges, hinges = graph_segments(g)
    out: list[viser.SceneNodeHandle] = []
    for name, segments, colour, thickness in (
        ("edges", edges, (30, 30, 40), 3.0),
        ("hinges", hinges, (255, 140, 0), 4.0),
    ):
        if len(segments):
            out.append(
                scene.add_line_segments(
                    f"{GRAPH_NODE}/{name}",
                    segments.astype(np.float32),
                    colors=colour,
                    thickness=thickness,
                    thickness_units="screen",
                )
            )
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=JOINT_RADIUS_M)
    colours = np.array(
        [part_rgb(int(a), 0, 1) if a >= 0 else (40, 40, 50) for a in g.appendage], dtype=np.uint8
    )
    scales = np.where(g.appendage < 0, 2.0, 1.0).astype(np.float32)
    out.append(
        scene.add_batched_meshes_simple(
            f"{GRAPH_NODE}/nodes",
            np.asarray(sphere.vertices, dtype=np.float32),
            np.asarray(sphere.faces, dtype=np.uint32),
            batched_wxyzs=np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (len(colours), 1)),
            batched_positions=g.positions_m.astype(np.float32),
            batched_scales=scales,
            batched_colors=colours,
            lod="off",
        )
    )
    return out
