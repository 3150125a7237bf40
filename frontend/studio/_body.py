"""Drawing a design's parts into a Viser scene (one client's scene or the shared one)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import viser

from backend.service import ViewPart
from frontend.studio._colours import part_rgb

BODY_NODE = "/body"
"""Scene node under which the current body's parts hang (``/body/<part name>``)."""


class BodyView:
    """The parts of the body on show; :meth:`show` swaps them for another set."""

    def __init__(self, scene: viser.SceneApi, *, node: str = BODY_NODE) -> None:
        self._scene = scene
        self._node = node
        self._handles: dict[str, viser.MeshHandle] = {}
        self.opacity: float = 1.0
        """Opacity chosen in the inspector (1 opaque)."""
        self.showing: str = ""
        """What is on show: ``view`` (display meshes), ``carved`` (the kit's parts) or ``""``."""

    @property
    def part_names(self) -> tuple[str, ...]:
        """Names of the parts on show, in drawing order (root first)."""
        return tuple(self._handles)

    def handle(self, name: str) -> viser.MeshHandle:
        return self._handles[name]

    def show(self, parts: Sequence[ViewPart], *, opacity: float | None = None, kind: str = "view") -> None:
        """Replace the parts on show by ``parts``, coloured by root / appendage / position.

        ``opacity`` overrides the inspector's opacity for this set (the carved parts are
        drawn translucent, both faces, so cavities read from outside).
        """
        keep = {p.name for p in parts}
        for name in [n for n in self._handles if n not in keep]:
            self._handles.pop(name).remove()
        alpha = self.opacity if opacity is None else min(opacity, self.opacity)
        for p in parts:
            # Re-adding under the same name replaces the node in place (no flicker).
            self._handles[p.name] = self._scene.add_mesh_simple(
                f"{self._node}/{p.name}",
                p.vertices,
                p.faces,
                color=part_rgb(p.appendage, p.segment, p.count),
                opacity=None if alpha >= 1.0 else alpha,
                side="front" if alpha >= 1.0 else "double",
            )
        self.showing = kind

    def set_opacity(self, opacity: float) -> None:
        """Make every part ``opacity`` opaque (0-1)."""
        self.opacity = float(opacity)
        for h in self._handles.values():
            h.opacity = None if self.opacity >= 1.0 else self.opacity

    def set_pose(self, names: Iterable[str], wxyz: np.ndarray, position: np.ndarray) -> None:
        """Give the named parts one node pose (their meshes are in world coordinates, so
        the pose is the world motion itself)."""
        for n in names:
            h = self._handles.get(n)
            if h is not None:
                h.wxyz, h.position = wxyz, position

    def reset_poses(self) -> None:
        """Every part back at rest."""
        for h in self._handles.values():
            h.wxyz, h.position = (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
