"""The kinematic graph: a node for the root and for every joint, edges along each chain.

Node features are 6 numbers (SPEC §4): position (m, world frame) and unit hinge axis.
The root node sits at the hub centre with the hub normal (+z) as its axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.compiler._skeleton import Skeleton


@dataclass(frozen=True)
class KinematicGraph:
    """Nodes (root first, then joints in appendage-major order) and directed edges."""

    positions_m: np.ndarray
    """(N, 3) node positions, world frame."""
    axes: np.ndarray
    """(N, 3) unit hinge axes (root: +z)."""
    appendage: np.ndarray
    """(N,) appendage index per node (−1 for the root)."""
    segment: np.ndarray
    """(N,) segment index along the appendage (−1 for the root)."""
    edges: np.ndarray
    """(E, 2) parent → child node indices: root → first joint, joint k → joint k + 1."""

    @property
    def features(self) -> np.ndarray:
        """(N, 6) float32 node features: position then axis."""
        return np.concatenate([self.positions_m, self.axes], axis=1).astype(np.float32)

    def to_dict(self) -> dict:
        """``{"nodes": [{kind, position_m, axis, appendage, segment}], "edges": [[i, j]]}``."""
        nodes = [
            {
                "kind": "root" if i == 0 else "joint",
                "position_m": self.positions_m[i].tolist(),
                "axis": self.axes[i].tolist(),
                "appendage": int(self.appendage[i]),
                "segment": int(self.segment[i]),
            }
            for i in range(len(self.positions_m))
        ]
        return {"nodes": nodes, "edges": self.edges.tolist()}


def build_graph(skel: Skeleton) -> KinematicGraph:
    """Graph of ``skel``: node 0 the root, node ``1 + n`` the joint of segment ``n``."""
    n = len(skel.segments)
    pos = np.zeros((n + 1, 3))
    axes = np.zeros((n + 1, 3))
    axes[0] = (0.0, 0.0, 1.0)
    app = np.full(n + 1, -1, dtype=np.int64)
    seg = np.full(n + 1, -1, dtype=np.int64)
    edges = []
    for i, sf in enumerate(skel.segments, start=1):
        pos[i], axes[i], app[i], seg[i] = sf.joint_m, sf.hinge_axis_world, sf.appendage, sf.index
        edges.append((0, i) if sf.index == 0 else (i - 1, i))
    return KinematicGraph(
        positions_m=pos,
        axes=axes,
        appendage=app,
        segment=seg,
        edges=np.asarray(edges, dtype=np.int64).reshape(-1, 2),
    )
