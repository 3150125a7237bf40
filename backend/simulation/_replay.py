"""The fitness rollout recorded to a run directory, and its offline 3D replay page.

:class:`Recorder` takes environment 0 of a :class:`~backend.simulation._vecenv.TaskVecEnv`
after every control step: ``qpos`` and every body's world pose (so the object's pose is
in it; a task that names ``object_body`` gets it stored on its own as well). The run
directory then holds ``replay.npz`` and ``scene.mjb`` (the MuJoCo model of that
environment), which :func:`replay_html` turns into one self-contained HTML page.

The page is meshcat's static viewer (three.js, inlined) with an animation clip per moving
body: play/pause and a time scrubber in its "Animations" panel. It is written here from
meshcat's own command encoding, without starting meshcat's zmq server, and needs no
network: the only ``http://`` text in it is the XHTML namespace name inside three.js,
which a browser never fetches (``test_replay.py`` checks exactly that).
"""

from __future__ import annotations

import base64
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

REPLAY_FILE = "replay.npz"
SCENE_FILE = "scene.mjb"
NAMESPACE_URLS = frozenset({"http://www.w3.org/1999/xhtml"})
"""URL-like strings the inlined viewer contains that are XML namespace names, not resources."""


@dataclass(frozen=True)
class Recording:
    """One environment's rollout, a frame per control step (frame 0: the start)."""

    dt_s: float
    """Seconds between frames (the env's control period)."""
    qpos: np.ndarray
    """(T, nq) joint positions (free joints: position, then quaternion w x y z)."""
    body_pos: np.ndarray
    """(T, nbody, 3) world positions of every body (m)."""
    body_quat: np.ndarray
    """(T, nbody, 4) world orientations of every body (w x y z)."""
    object_body: int
    """Body id of the task's object, or -1 when the task names none."""
    model: mujoco.MjModel
    """The model the frames belong to."""

    @property
    def num_frames(self) -> int:
        return int(self.qpos.shape[0])

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """((T, 3), (T, 4)) the object's world position and quaternion (w x y z)."""
        if self.object_body < 0:
            raise ValueError("this recording's task names no object body")
        return self.body_pos[:, self.object_body], self.body_quat[:, self.object_body]

    def save(self, run_dir: str | Path) -> None:
        """Write ``replay.npz`` and ``scene.mjb`` into ``run_dir``."""
        from backend.jobs import atomic_write

        d = Path(run_dir)
        d.mkdir(parents=True, exist_ok=True)
        arrays: dict[str, Any] = {
            "dt_s": np.float64(self.dt_s),
            "qpos": self.qpos,
            "body_pos": self.body_pos.astype(np.float32),
            "body_quat": self.body_quat.astype(np.float32),
            "object_body": np.int64(self.object_body),
        }
        if self.object_body >= 0:
            pos, quat = self.object_pose()
            arrays["object_pos"], arrays["object_quat"] = pos, quat

        def write_npz(tmp: Path) -> None:
            with tmp.open("wb") as fh:
                np.savez_compressed(fh, **arrays)

        atomic_write(d / REPLAY_FILE, write_npz)
        atomic_write(d / SCENE_FILE, lambda tmp: mujoco.mj_saveModel(self.model, str(tmp), None))

    @classmethod
    def load(cls, run_dir: str | Path) -> Recording:
        """Read a recording saved by :meth:`save`; a missing or broken file raises ``ValueError``."""
        d = Path(run_dir)
        npz, mjb = d / REPLAY_FILE, d / SCENE_FILE
        if not npz.is_file() or not mjb.is_file():
            raise ValueError(f"{d} has no {REPLAY_FILE} and {SCENE_FILE} (train a policy there first)")
        try:
            with np.load(npz) as z:
                data = {k: z[k] for k in z.files}
            model = mujoco.MjModel.from_binary_path(str(mjb))
        except Exception as exc:  # a truncated or foreign file; one line for the user
            raise ValueError(f"{d}: cannot read the recording ({type(exc).__name__}: {exc})") from None
        rec = cls(
            dt_s=float(data["dt_s"]),
            qpos=data["qpos"],
            body_pos=data["body_pos"].astype(np.float64),
            body_quat=data["body_quat"].astype(np.float64),
            object_body=int(data["object_body"]),
            model=model,
        )
        if rec.qpos.shape[1] != model.nq or rec.body_pos.shape[1] != model.nbody:
            raise ValueError(f"{d}: the recording does not match {SCENE_FILE}")
        return rec


class Recorder:
    """Captures environment ``index`` of a ``TaskVecEnv`` after every control step."""

    def __init__(self, env: Any, index: int = 0) -> None:
        self.env = env
        self.index = index
        self.model = env.batch.get_model(index)
        self._data = mujoco.MjData(self.model)
        name = getattr(env.task, "object_body", None)
        self.object_body = int(self.model.body(name).id) if name else -1
        self._qpos: list[np.ndarray] = []
        self.capture()

    def capture(self) -> None:
        """Record the environment's current state as the next frame."""
        self._qpos.append(np.array(self.env.qpos[self.index], dtype=np.float64))

    def finish(self) -> Recording:
        """The frames so far; body poses by forward kinematics of each frame's qpos."""
        qpos = np.stack(self._qpos)
        pos = np.empty((len(qpos), self.model.nbody, 3))
        quat = np.empty((len(qpos), self.model.nbody, 4))
        d = self._data
        for t, q in enumerate(qpos):  # kinematics only: ~10 µs a frame
            d.qpos[:] = q
            mujoco.mj_kinematics(self.model, d)
            pos[t], quat[t] = d.xpos, d.xquat
        return Recording(
            dt_s=float(self.env.control_dt_s),
            qpos=qpos,
            body_pos=pos,
            body_quat=quat,
            object_body=self.object_body,
            model=self.model,
        )


def _geom_mesh(model: mujoco.MjModel, g: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (V, 3), faces (F, 3)) of geom ``g`` in its own frame, or None if not drawn."""
    import trimesh

    t = int(model.geom_type[g])
    size = model.geom_size[g]
    G = mujoco.mjtGeom
    if t == G.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
        fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
        return model.mesh_vert[va : va + vn].copy(), model.mesh_face[fa : fa + fn].copy()
    if t == G.mjGEOM_BOX:
        tm = trimesh.creation.box(extents=2 * size)
    elif t == G.mjGEOM_SPHERE:
        tm = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif t == G.mjGEOM_CAPSULE:
        tm = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[12, 12])
    elif t == G.mjGEOM_CYLINDER:
        tm = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    elif t == G.mjGEOM_ELLIPSOID:
        tm = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        tm.apply_scale(size)
    elif t == G.mjGEOM_PLANE:
        half = [s if s > 0 else 0.5 for s in size[:2]]
        tm = trimesh.creation.box(extents=[2 * half[0], 2 * half[1], 0.002])
        tm.apply_translation([0, 0, -0.001])
    else:
        return None
    return np.asarray(tm.vertices), np.asarray(tm.faces)


def _T(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, dtype=np.float64))
    T = np.eye(4)
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = pos
    return T


def _rgb_int(rgba: np.ndarray) -> int:
    r, g, b = (np.clip(rgba[:3], 0, 1) * 255).round().astype(int)
    return int(r) << 16 | int(g) << 8 | int(b)


def scene_commands(rec: Recording, *, fps: float | None = None) -> list[bytes]:
    """meshcat commands (msgpack) that draw ``rec``'s model and animate its moving bodies."""
    import umsgpack

    with warnings.catch_warnings():  # meshcat's package import pulls in its zmq server module
        warnings.simplefilter("ignore", DeprecationWarning)
        from meshcat.animation import Animation
        from meshcat.commands import SetAnimation, SetObject, SetProperty, SetTransform
        from meshcat.geometry import MeshLambertMaterial, TriangularMeshGeometry
        from meshcat.path import Path as MPath

    model = rec.model
    root = MPath(("meshcat", "replay"))
    cmds: list[bytes] = []

    def send(cmd: Any) -> None:
        cmds.append(umsgpack.packb(cmd.lower()))

    moving = np.flatnonzero(
        (np.ptp(rec.body_pos, axis=0).max(axis=1) > 1e-9) | (np.ptp(rec.body_quat, axis=0).max(axis=1) > 1e-9)
    )
    for g in range(model.ngeom):
        if model.geom_group[g] > 2 or model.geom_rgba[g, 3] == 0:
            continue  # MuJoCo's hidden groups and invisible geoms
        mesh = _geom_mesh(model, g)
        if mesh is None:
            continue
        b = int(model.geom_bodyid[g])
        path = root.append(f"body{b}").append(f"geom{g}")
        rgba = model.geom_rgba[g]
        material = MeshLambertMaterial(color=_rgb_int(rgba), opacity=float(rgba[3]))
        send(SetObject(TriangularMeshGeometry(*mesh), material, path))
        send(SetTransform(_T(model.geom_pos[g], model.geom_quat[g]), path))
    for b in range(1, model.nbody):
        send(SetTransform(_T(rec.body_pos[0, b], rec.body_quat[0, b]), root.append(f"body{b}")))
    # Aim the camera at the scene: meshcat's camera looks at the origin of /Cameras/default,
    # from a position given in three.js's y-up frame under .../rotated.
    # Frame the bodies (robot and object), not the model's extent, which the floor dominates.
    bodies = rec.body_pos[0, 1:] if model.nbody > 1 else np.zeros((1, 3))
    look_at = bodies.mean(axis=0)
    r = max(0.12, 2.5 * float(np.linalg.norm(bodies - look_at, axis=1).max()))
    send(SetTransform(_T(look_at, np.array([1.0, 0, 0, 0])), MPath(("Cameras", "default"))))
    camera = MPath(("Cameras", "default", "rotated", "<object>"))
    send(SetProperty("position", [1.4 * r, 1.0 * r, 1.4 * r], camera))
    rate = fps or 1.0 / rec.dt_s
    anim = Animation(default_framerate=rate)
    for body in moving.tolist():
        if body == 0:
            continue
        pos = rec.body_pos[:, body]
        q = rec.body_quat[:, body]
        for t in range(rec.num_frames):
            with anim.at_frame(_PathHolder(root.append(f"body{body}")), t) as frame:
                frame.set_property("position", "vector3", [float(x) for x in pos[t]])
                # three.js orders quaternions x y z w; MuJoCo w x y z
                frame.set_property(
                    "quaternion",
                    "quaternion",
                    [float(q[t, 1]), float(q[t, 2]), float(q[t, 3]), float(q[t, 0])],
                )
    send(SetAnimation(anim, play=True, repetitions=1))
    return cmds


class _PathHolder:
    """What ``Animation.at_frame`` reads from a visualizer: its ``path``."""

    def __init__(self, path: Any) -> None:
        self.path = path


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#caption {{ position: absolute; left: 8px; bottom: 8px; font: 13px sans-serif; color: #333;
  background: rgba(255,255,255,.8); padding: 4px 8px; border-radius: 4px; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="caption">{caption}</div>
<script>{viewer_js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = [{commands}];
function b64(s) {{ var r = atob(s), a = new Uint8Array(r.length);
  for (var i = 0; i < r.length; i++) a[i] = r.charCodeAt(i); return a; }}
for (var i = 0; i < commands.length; i++) viewer.handle_command_bytearray(b64(commands[i]));
</script>
</body>
</html>
"""


def replay_html(rec: Recording, *, title: str = "Morphostudio replay", caption: str = "") -> str:
    """One self-contained HTML page playing ``rec`` in 3D (meshcat viewer, time scrubber
    under Animations), usable from ``file://`` without network."""
    import html
    from importlib.util import find_spec

    spec = find_spec("meshcat")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("meshcat is not installed (pip install meshcat==0.3.2)")
    js_path = Path(list(spec.submodule_search_locations)[0]) / "viewer" / "dist" / "main.min.js"
    viewer_js = js_path.read_text(encoding="utf-8").replace("</script", "<\\/script")
    commands = ",".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in scene_commands(rec))
    return _PAGE.format(
        title=html.escape(title),
        caption=html.escape(caption or f"{rec.num_frames} frames, {rec.num_frames * rec.dt_s:.1f} s"),
        viewer_js=viewer_js,
        commands=commands,
    )


def write_replay_html(run_dir: str | Path, out: str | Path) -> Path:
    """Read the recording in ``run_dir`` and write its replay page to ``out``."""
    import json

    from backend.jobs import atomic_write_text

    d = Path(run_dir)
    rec = Recording.load(d)
    caption = ""
    fit = d / "fitness.json"
    if fit.is_file():
        try:
            f = json.loads(fit.read_text())
            caption = (
                f"{f.get('task', '?')} · preset {f.get('preset', '?')} · fitness {f['fitness']:.3f} · "
                f"{rec.num_frames * rec.dt_s:.1f} s replay without exploration noise (environment 0)"
            )
        except (ValueError, KeyError, TypeError):
            caption = ""
    return atomic_write_text(Path(out), replay_html(rec, caption=caption))
