"""Drawing a design's parts into a Viser scene (one client's scene or the shared one)."""

from __future__ import annotations

from collections.abc import Sequence

import viser

from backend.api import ViewPart
from frontend.studio._colours import part_rgb

BODY_NODE = "/body"
"""Scene node under which the current body's parts hang (``/body/<part name>``)."""


class BodyView:
    """The parts of the body on show; :meth:`show` swaps them for another design's."""

    def __init__(self, scene: viser.SceneApi, *, node: str = BODY_NODE) -> None:
        self._scene = scene
        self._node = node
        self._handles: dict[str, viser.MeshHandle] = {}
        self.opacity: float = 1.0
        """Opacity of every part (1 opaque; lower to see cavities and servos inside)."""

    @property
    def part_names(self) -> tuple[str, ...]:
        """Names of the parts on show, in drawing order (root first)."""
        return tuple(self._handles)

    def show(self, parts: Sequence[ViewPart]) -> None:
        """Replace the body on show by ``parts``, coloured by root / appendage / position."""
        keep = {p.name for p in parts}
        for name in [n for n in self._handles if n not in keep]:
            self._handles.pop(name).remove()
        for p in parts:
            # Re-adding under the same name replaces the node in place (no flicker).
            self._handles[p.name] = self._scene.add_mesh_simple(
                f"{self._node}/{p.name}",
                p.vertices,
                p.faces,
                color=part_rgb(p.appendage, p.segment, p.count),
                opacity=None if self.opacity >= 1.0 else self.opacity,
                side="front" if self.opacity >= 1.0 else "double",
            )

    def set_opacity(self, opacity: float) -> None:
        """Make every part ``opacity`` opaque (0-1)."""
        self.opacity = float(opacity)
        for h in self._handles.values():
            h.opacity = None if self.opacity >= 1.0 else self.opacity
