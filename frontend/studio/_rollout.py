"""A trained policy in the studio: its fitness rollout played in the tab's 3-D view, and
the kit zip with the policy in it.

A ``policy.train`` job (``backend/simulation/_policy_train.py``) leaves in its run
directory the policy (``policy.pt``, TorchScript), its fitness (``fitness.json``) and the
fitness rollout of environment 0 (``replay.npz`` + ``scene.mjb``, a
``backend.simulation._replay.Recording``: every body's world pose per control step). The
studio finds the jobs trained on the design on show and plays a recording by moving one
scene frame per MuJoCo body, each carrying its geoms' meshes.
"""

from __future__ import annotations

import io
import threading
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import viser

from backend.design import Design
from backend.jobs import JobStore

ROLLOUT_NODE = "/rollout"
"""Scene node under which a recording's bodies hang (``/rollout/b<body id>``)."""
POLICY_FILES = ("policy.pt", "fitness.json", "config.json")
"""What the kit zip gets from the policy's run directory (under ``policy/``)."""


def trained_policies(store: JobStore | None, design: Design) -> list[Any]:
    """``policy.train`` jobs of ``design`` whose run directory holds a recording, newest first."""
    if store is None:
        return []
    from backend.simulation._replay import REPLAY_FILE

    want = design.to_dict()
    return [
        job
        for job in store.list(kind="policy.train", limit=200)
        if job.params.get("design") == want and (Path(job.run_dir) / REPLAY_FILE).is_file()
    ]


def kit_with_policy_zip(kit_zip: bytes, run_dir: str | Path) -> bytes:
    """The kit zip with the policy's files added under ``policy/`` (those present)."""
    buf = io.BytesIO(kit_zip)
    with zipfile.ZipFile(buf, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in POLICY_FILES:
            p = Path(run_dir) / name
            if p.is_file():
                zf.writestr(f"policy/{name}", p.read_bytes())
    return buf.getvalue()


class RolloutView:
    """A recording's bodies in a scene; :meth:`play` moves them frame by frame."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self._scene = scene
        self._frames: dict[int, viser.FrameHandle] = {}
        self._meshes: list[viser.SceneNodeHandle] = []
        self.shown_frame = -1
        """Index of the recording's frame on show (-1: none)."""

    @property
    def bodies(self) -> tuple[int, ...]:
        """MuJoCo body ids drawn (those with at least one drawable geom)."""
        return tuple(self._frames)

    def show(self, rec: Any) -> None:
        """Draw ``rec``'s model at its first frame (replacing any recording on show)."""
        from backend.simulation._replay import _geom_mesh

        self.clear()
        m = rec.model
        for g in range(m.ngeom):
            mesh = _geom_mesh(m, g)
            if mesh is None:
                continue
            b = int(m.geom_bodyid[g])
            if b not in self._frames:
                self._frames[b] = self._scene.add_frame(f"{ROLLOUT_NODE}/b{b}", show_axes=False)
            rgba = np.clip(m.geom_rgba[g], 0.0, 1.0)
            self._meshes.append(
                self._scene.add_mesh_simple(
                    f"{ROLLOUT_NODE}/b{b}/g{g}",
                    np.asarray(mesh[0], dtype=np.float32),
                    np.asarray(mesh[1], dtype=np.uint32),
                    color=(int(255 * rgba[0]), int(255 * rgba[1]), int(255 * rgba[2])),
                    opacity=None if rgba[3] >= 1.0 else float(rgba[3]),
                    position=tuple(m.geom_pos[g]),
                    wxyz=tuple(m.geom_quat[g]),
                    cast_shadow=False,
                    receive_shadow=False,
                )
            )
        self.set_frame(rec, 0)

    def set_frame(self, rec: Any, k: int) -> None:
        """Put every drawn body at its world pose of frame ``k``."""
        for b, h in self._frames.items():
            h.position = tuple(rec.body_pos[k, b])
            h.wxyz = tuple(rec.body_quat[k, b])
        self.shown_frame = k

    def play(self, rec: Any, *, stop: threading.Event, atomic: Any, speed: float = 1.0) -> None:
        """Step through every frame at the recording's own rate (``speed`` × real time)."""
        t0 = time.perf_counter()
        for k in range(rec.num_frames):
            if stop.is_set():
                return
            with atomic():
                self.set_frame(rec, k)
            wait = t0 + k * rec.dt_s / speed - time.perf_counter()
            if wait > 0:
                stop.wait(wait)

    def clear(self) -> None:
        for h in self._meshes:
            h.remove()
        for h in self._frames.values():
            h.remove()
        self._meshes, self._frames = [], {}
        self.shown_frame = -1
