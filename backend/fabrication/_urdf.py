"""URDF export (metres, radians).

Link frames: the root's is the world frame; a segment's has its origin at its joint and
world-aligned axes (the design's rest pose), so every joint's ``origin`` is a pure
translation and its ``axis`` is the hinge axis in world coordinates. Meshes are the
``parts/<name>.stl`` files, which are in millimetres in the world (assembly) frame, so each
mesh element has ``scale="0.001 0.001 0.001"`` and an origin of minus the link origin.
Paths are relative (no ``package://``) and a ``<mujoco>`` element tells MuJoCo where the
meshes are, so the file loads in MuJoCo and in URDF libraries as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.dom import minidom
from xml.etree import ElementTree as ET

import numpy as np

from backend.fabrication._hardware import SERVO_NO_LOAD_SPEED_RAD_S, SERVO_STALL_TORQUE_NM
from backend.fabrication._mass import MassProperties

SERVO_SPEED_RAD_S = SERVO_NO_LOAD_SPEED_RAD_S
"""No-load speed at 5 V (103 rev/min), the joints' velocity limit."""


@dataclass(frozen=True)
class LinkSpec:
    """What the exporters need of one link."""

    name: str
    origin_m: np.ndarray
    """(3,) link frame origin in the world (axes world-aligned)."""
    mass: MassProperties
    mesh_file: str
    """Relative path of its STL (millimetres, world frame)."""


@dataclass(frozen=True)
class JointSpec:
    name: str
    parent: str
    child: str
    axis: np.ndarray
    lower_rad: float
    upper_rad: float


def _v(x) -> str:
    return " ".join(f"{float(v) + 0.0:.7g}" for v in x)  # + 0.0 turns -0 into 0


def urdf_xml(robot: str, links: list[LinkSpec], joints: list[JointSpec]) -> str:
    """The URDF document (see module docstring)."""
    root = ET.Element("robot", name=robot)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        meshdir="parts",
        balanceinertia="true",
        discardvisual="false",
        strippath="true",
        fusestatic="false",
    )
    origins = {ln.name: ln.origin_m for ln in links}
    for ln in links:
        el = ET.SubElement(root, "link", name=ln.name)
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "origin", xyz=_v(ln.mass.com_m - ln.origin_m), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=f"{ln.mass.mass_kg:.7g}")
        inertia = ln.mass.inertia_kg_m2
        ET.SubElement(
            inertial,
            "inertia",
            ixx=f"{inertia[0, 0]:.7g}",
            ixy=f"{inertia[0, 1]:.7g}",
            ixz=f"{inertia[0, 2]:.7g}",
            iyy=f"{inertia[1, 1]:.7g}",
            iyz=f"{inertia[1, 2]:.7g}",
            izz=f"{inertia[2, 2]:.7g}",
        )
        for kind in ("visual", "collision"):
            g = ET.SubElement(el, kind)
            ET.SubElement(g, "origin", xyz=_v(-ln.origin_m), rpy="0 0 0")
            geom = ET.SubElement(g, "geometry")
            ET.SubElement(geom, "mesh", filename=ln.mesh_file, scale="0.001 0.001 0.001")
    for j in joints:
        el = ET.SubElement(root, "joint", name=j.name, type="revolute")
        ET.SubElement(el, "parent", link=j.parent)
        ET.SubElement(el, "child", link=j.child)
        ET.SubElement(el, "origin", xyz=_v(origins[j.child] - origins[j.parent]), rpy="0 0 0")
        ET.SubElement(el, "axis", xyz=_v(j.axis))
        ET.SubElement(
            el,
            "limit",
            lower=f"{j.lower_rad:.6f}",
            upper=f"{j.upper_rad:.6f}",
            effort=f"{SERVO_STALL_TORQUE_NM:g}",
            velocity=f"{SERVO_SPEED_RAD_S:.4f}",
        )
        ET.SubElement(el, "dynamics", damping="0.1", friction="0.0")
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ")
