"""MJCF export: the same robot for MuJoCo, with convex collision pieces and servos.

Bodies, frames and masses are those of the URDF (:mod:`backend.fabrication._urdf`): body
frames at the joints with world-aligned axes, inertia given explicitly. Its full mesh
(``parts/*.stl``, millimetres, scaled by 0.001) is visual only; each part collides through
convex pieces that follow the printed surface (:func:`convex_pieces`: MuJoCo collides a
mesh by its convex hull, so a bent or lobed part needs a union of hulls).

Contacts the carving keeps clear are excluded: every parent/child pair. MuJoCo filters
parent/child contacts by itself except where the parent is welded to the world, which the
root is, so without explicit excludes the joints next to the root stop short of their
limits on their own collision pieces. Pairs whose pieces already touch in the rest pose
(sibling fingers whose hulls overlap where the printed parts do not) are excluded too.

Each joint has a position servo (:mod:`backend.fabrication._hardware`, "Servo model in
simulation"): stiffness and damping of the paper, the stall torque as force limit, and a
back-EMF joint damping that caps the no-load speed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from backend.fabrication._hardware import (
    CONTROL_HZ,
    SERVO_ARMATURE_KG_M2,
    SERVO_BACK_EMF_DAMPING_NMS_PER_RAD,
    SERVO_DAMPING_NMS_PER_RAD,
    SERVO_STALL_TORQUE_NM,
    SERVO_STIFFNESS_NM_PER_RAD,
)
from backend.fabrication._urdf import JointSpec, LinkSpec

PHYSICS_STEPS_PER_CONTROL = 16
"""Physics steps per 30 Hz control step (a 2.08 ms step keeps the light distal links and
the 35-contact held-object case stable with the implicit-fast integrator)."""
TIMESTEP_S = 1.0 / (CONTROL_HZ * PHYSICS_STEPS_PER_CONTROL)
STANDOFF_TARGET_M = 1.5e-3
"""A piece is split while more than 5 % of its outer surface stands this far off the
printed surface (the kit's budget is 2 mm at p95, measured by a test)."""
MAX_PIECES = {"root": 128, "segment": 32}
"""Most convex pieces per part (the root is the largest, lobed part)."""


def _hull_surface_samples(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points uniform on the convex hull's surface of ``points`` (M, 3) -> (n, 3)."""
    from scipy.spatial import ConvexHull

    tri = points[ConvexHull(points).simplices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    idx = rng.choice(len(tri), n, p=area / area.sum())
    r = rng.random((n, 2))
    flip = r.sum(axis=1) > 1.0
    r[flip] = 1.0 - r[flip]
    t = tri[idx]
    return t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])


class SurfaceDistance:
    """Signed distance to a closed mesh's surface, approximated by its nearest surface
    sample and that sample's face normal (positive outside). Accurate to about the
    sample spacing (~0.3 mm at 60k samples on a 300 cm² part)."""

    def __init__(self, mesh, *, n_samples: int = 60000, seed: int = 0) -> None:
        import trimesh
        from scipy.spatial import cKDTree

        pts, face = trimesh.sample.sample_surface(mesh, n_samples, seed=seed)
        self._pts = np.asarray(pts)
        self._nrm = np.asarray(mesh.face_normals)[face]
        self._tree = cKDTree(self._pts)

    def __call__(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) -> (unsigned distance (N,), sign (N,) +1 outside / -1 inside), metres."""
        d, i = self._tree.query(points_m)
        s = np.einsum("ij,ij->i", points_m - self._pts[i], self._nrm[i])
        return d, np.where(s > 0.0, 1.0, -1.0)


def standoff_m(mesh, hulls: list[np.ndarray], *, n: int = 20000, seed: int = 0) -> np.ndarray:
    """How far the collision surface stands off the printed surface: for points sampled
    uniformly (by area) on the hulls' surfaces, the distance to the printed surface where
    the point is outside the printed part, else 0. Shape (n',) metres."""
    rng = np.random.default_rng(seed)
    sd = SurfaceDistance(mesh, seed=seed)
    from scipy.spatial import ConvexHull

    areas = np.array([ConvexHull(h).area for h in hulls])
    counts = np.maximum(1, np.round(n * areas / areas.sum()).astype(int))
    pts = np.concatenate([_hull_surface_samples(h, c, rng) for h, c in zip(hulls, counts, strict=True)])
    d, sign = sd(pts)
    return np.where(sign > 0, d, 0.0)


def convex_pieces(
    mesh, max_pieces: int, *, target_m: float = STANDOFF_TARGET_M, seed: int = 0
) -> list[np.ndarray]:
    """Vertices (M, 3) of up to ``max_pieces`` convex hulls covering ``mesh`` (same frame).

    The part's solid (interior voxel centres plus its surface vertices) is split by
    2-means, piece with the worst standoff first, until every piece's p95 standoff
    (:func:`standoff_m` of that piece alone) is at most ``target_m``. Each piece is a
    compact chunk of the solid, so the union fills the part (no hollow shells an object
    could tunnel into) and reaches its surface.
    """
    from scipy.cluster.vq import kmeans2

    rng = np.random.default_rng(seed)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    volume = float(mesh.volume)
    pitch = max(1.5e-3, (volume / 6000.0) ** (1.0 / 3.0)) if volume > 0 else 1.5e-3
    sd = SurfaceDistance(mesh, n_samples=30000, seed=seed)
    grid = np.asarray(mesh.voxelized(pitch).fill().points, dtype=np.float64)
    if len(grid):
        _, sign = sd(grid)
        grid = grid[sign < 0]  # centres of voxels that straddle the surface can lie outside it
    pts = np.concatenate([grid, v])

    def usable(p: np.ndarray) -> bool:
        return len(p) >= 8 and np.linalg.matrix_rank(p - p.mean(axis=0), tol=1e-6) == 3

    def score(p: np.ndarray) -> float:
        d, sign = sd(_hull_surface_samples(p, 200, rng))
        return float(np.percentile(np.where(sign > 0, d, 0.0), 95))

    if not usable(pts):
        return []
    cells, scores = [pts], [score(pts)]
    while len(cells) < max_pieces:
        j = int(np.argmax(scores))
        if scores[j] <= target_m:
            break
        p = cells.pop(j)
        scores.pop(j)
        _, lab = kmeans2(p, 2, seed=rng, minit="++")
        halves = [p[lab == c] for c in (0, 1)]
        if not all(usable(h) for h in halves):  # cannot split further: keep it as it is
            cells.append(p)
            scores.append(-1.0)
            continue
        for h in halves:
            cells.append(h)
            scores.append(score(h))
    return [_hull_vertices(p) for p in cells]


def _hull_vertices(points: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull

    return points[ConvexHull(points).vertices]


def robot_spec(
    robot: str,
    links: list[LinkSpec],
    joints: list[JointSpec],
    meshes: dict,
    *,
    stl_files: dict[str, bytes],
):
    """The robot as a ``mujoco.MjSpec`` (its root a child of the world body, unmounted).

    ``meshes``: carved ``trimesh.Trimesh`` per link (metres, world); ``stl_files``: the
    visual STL bytes by file name (``root.stl``); collision pieces per link come from
    :func:`convex_pieces`.
    """
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = robot
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.meshdir = "parts"
    spec.assets = dict(stl_files)
    spec.option.timestep = TIMESTEP_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    by_name = {ln.name: ln for ln in links}
    parent_of = {j.child: j for j in joints}
    bodies: dict[str, Any] = {}  # mujoco.MjsBody by link name (mujoco ships no type information)
    for ln in links:
        j = parent_of.get(ln.name)
        parent_body = spec.worldbody if j is None else bodies[j.parent]
        parent_origin = np.zeros(3) if j is None else by_name[j.parent].origin_m
        b = parent_body.add_body(name=ln.name, pos=(ln.origin_m - parent_origin).tolist())
        b.explicitinertial = True
        b.mass = max(ln.mass.mass_kg, 1e-6)
        b.ipos = (ln.mass.com_m - ln.origin_m).tolist()
        inertia = ln.mass.inertia_kg_m2
        b.fullinertia = [inertia[i, j] for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))]
        bodies[ln.name] = b
        if j is not None:
            b.add_joint(
                name=j.name,
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=(j.axis / np.linalg.norm(j.axis)).tolist(),
                range=[j.lower_rad, j.upper_rad],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                armature=SERVO_ARMATURE_KG_M2,
                damping=SERVO_BACK_EMF_DAMPING_NMS_PER_RAD,
            )
        vis = f"{ln.name}_visual"
        spec.add_mesh(name=vis, file=ln.mesh_file.split("/")[-1], scale=[1e-3] * 3)
        b.add_geom(
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=vis,
            contype=0,
            conaffinity=0,
            group=1,
            pos=(-ln.origin_m).tolist(),
        )
        cap = MAX_PIECES["root" if j is None else "segment"]
        for i, pts in enumerate(convex_pieces(meshes[ln.name], cap)):
            name = f"{ln.name}_hull{i}"
            spec.add_mesh(name=name, uservert=(pts - ln.origin_m).ravel().tolist())
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, group=3, rgba=[0.6, 0.6, 0.9, 0.4])
    for j in joints:
        spec.add_exclude(bodyname1=j.parent, bodyname2=j.child)
        a = spec.add_actuator(name=f"servo_{j.name}", target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        # kv + the joint's back-EMF damping = the paper's damping at small errors
        a.set_to_position(
            kp=SERVO_STIFFNESS_NM_PER_RAD,
            kv=SERVO_DAMPING_NMS_PER_RAD - SERVO_BACK_EMF_DAMPING_NMS_PER_RAD,
        )
        a.ctrlrange = [j.lower_rad, j.upper_rad]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-SERVO_STALL_TORQUE_NM, SERVO_STALL_TORQUE_NM]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    _exclude_touching_at_rest(spec)
    return spec


def _exclude_touching_at_rest(spec) -> None:
    """Exclude body pairs whose collision pieces touch in the rest pose (the printed parts
    are carved apart there, so such a contact is an artefact of the hulls)."""
    import mujoco

    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pairs = set()
    for c in data.contact[: data.ncon]:
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if b1 != b2 and c.dist < 0.0:
            pairs.add(tuple(sorted((model.body(b1).name, model.body(b2).name))))
    for b1, b2 in sorted(pairs):
        spec.add_exclude(bodyname1=b1, bodyname2=b2)


def mjcf_xml(
    robot: str,
    links: list[LinkSpec],
    joints: list[JointSpec],
    meshes: dict,
    *,
    stl_files: dict[str, bytes],
) -> str:
    """The MJCF document of :func:`robot_spec`."""
    return robot_spec(robot, links, joints, meshes, stl_files=stl_files).to_xml()
