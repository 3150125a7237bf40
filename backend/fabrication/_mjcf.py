"""MJCF export: the same robot for MuJoCo, with convex collision pieces and servos.

Bodies, frames and masses are those of the URDF (:mod:`backend.fabrication._urdf`): body
frames at the joints with world-aligned axes, inertia given explicitly. Each part collides
through a few convex pieces (k-means clusters of its carved mesh's vertices, each replaced
by its convex hull: MuJoCo collides meshes by their hulls anyway, and a union of hulls
follows a bent or lobed part far better than one hull); its full mesh (``parts/*.stl``,
millimetres, scaled by 0.001) is visual only. Each joint has a position actuator at the
paper's stiffness and damping, with the joint's limits as its control range and the
servo's stall torque as its force limit.
"""

from __future__ import annotations

import numpy as np

from backend.fabrication._hardware import (
    SERVO_DAMPING_NMS_PER_RAD,
    SERVO_STALL_TORQUE_NM,
    SERVO_STIFFNESS_NM_PER_RAD,
)
from backend.fabrication._urdf import JointSpec, LinkSpec

JOINT_ARMATURE = 0.002
"""Reflected rotor inertia of the 288:1 gearbox, kg·m² (an estimate that keeps light
distal links stable at the simulation step)."""
TIMESTEP_S = 0.002


def convex_pieces(mesh, n_pieces: int, *, seed: int = 0) -> list[np.ndarray]:
    """Vertices (M, 3) of up to ``n_pieces`` convex hulls covering ``mesh`` (same frame)."""
    import trimesh
    from scipy.cluster.vq import kmeans2

    v = np.asarray(mesh.vertices, dtype=np.float64)
    k = int(max(1, min(n_pieces, len(v) // 50)))
    if k == 1:
        labels = np.zeros(len(v), dtype=int)
    else:
        _, labels = kmeans2(v, k, seed=np.random.default_rng(seed), minit="++")
    pieces = []
    for c in range(k):
        pts = v[labels == c]
        if len(pts) < 4 or np.linalg.matrix_rank(pts - pts.mean(axis=0), tol=1e-6) < 3:
            continue
        hull = trimesh.convex.convex_hull(pts)
        pieces.append(np.asarray(hull.vertices))
    return pieces


def mjcf_xml(
    robot: str,
    links: list[LinkSpec],
    joints: list[JointSpec],
    meshes: dict,
    *,
    stl_files: dict[str, bytes],
    pieces_per_link: dict[str, int],
) -> str:
    """The MJCF document. ``meshes``: carved ``trimesh.Trimesh`` per link (metres, world);
    ``stl_files``: the visual STL bytes by file name (``root.stl``), needed to compile."""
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
    bodies = {}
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
                armature=JOINT_ARMATURE,
                damping=0.0,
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
        for i, pts in enumerate(convex_pieces(meshes[ln.name], pieces_per_link[ln.name])):
            name = f"{ln.name}_hull{i}"
            spec.add_mesh(name=name, uservert=(pts - ln.origin_m).ravel().tolist())
            b.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, group=3, rgba=[0.6, 0.6, 0.9, 0.4])
    for j in joints:
        a = spec.add_actuator(name=f"servo_{j.name}", target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=SERVO_STIFFNESS_NM_PER_RAD, kv=SERVO_DAMPING_NMS_PER_RAD)
        a.ctrlrange = [j.lower_rad, j.upper_rad]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-SERVO_STALL_TORQUE_NM, SERVO_STALL_TORQUE_NM]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return spec.to_xml()
