"""The manipulated objects: procedural analogs of the paper's 16 in-hand training objects
(from Yin et al. 2023: cubes, blocks, cylinders and irregular shapes of about 5-7 cm) and
the LEAP Hand's 7.5 cm comparison cube.

Every object is two primitive geoms on one free body, so all scene models of a design
have the same size signature (one ``Batch`` or ``rollout`` call can mix objects); a simple
shape's second geom is a copy of its first. Masses come from the paper's real-world object
table (its cubes 16.1-134.5 g, moon ball 30.9 g, disk toy 77.3 g, energy stick 68.7 g),
matched to the analog closest in kind and size; sizes are full extents in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObjectSpec:
    """One object: its geoms in its body frame (origin at the centre of its extent)."""

    name: str
    kind: str
    """``box``, ``cylinder``, ``sphere``, ``capsule``, ``ellipsoid``, or ``l_block`` /
    ``t_block`` (two boxes)."""
    size_m: tuple[float, float, float]
    """Full extent along x, y, z (for a cylinder: diameter, diameter, height)."""
    mass_kg: float
    """Mass; the paper's table value its analog takes."""

    @property
    def half_height_m(self) -> float:
        """Half its z extent: the centre height when it rests on a flat face."""
        return 0.5 * self.size_m[2]

    def geoms(self) -> list[dict]:
        """Two geoms as ``type`` (MuJoCo name), ``size`` (MuJoCo half sizes), ``pos``."""
        x, y, z = (0.5 * s for s in self.size_m)
        if self.kind == "box":
            g = {"type": "box", "size": [x, y, z], "pos": [0, 0, 0]}
            return [g, g]
        if self.kind == "cylinder":
            g = {"type": "cylinder", "size": [x, z, 0], "pos": [0, 0, 0]}
            return [g, g]
        if self.kind == "sphere":
            g = {"type": "sphere", "size": [x, 0, 0], "pos": [0, 0, 0]}
            return [g, g]
        if self.kind == "capsule":  # lying along x: radius z, half length of the straight part
            g = {"type": "capsule", "size": [z, max(x - z, 1e-3), 0], "pos": [0, 0, 0], "axis": "x"}
            return [g, g]
        if self.kind == "ellipsoid":
            g = {"type": "ellipsoid", "size": [x, y, z], "pos": [0, 0, 0]}
            return [g, g]
        if self.kind == "l_block":  # a long bar along x and a short one standing on its +x end
            return [
                {"type": "box", "size": [x, y, z / 2], "pos": [0, 0, -z / 2]},
                {"type": "box", "size": [x / 3, y, z / 2], "pos": [2 * x / 3, 0, z / 2]},
            ]
        if self.kind == "t_block":
            return [
                {"type": "box", "size": [x, y / 3, z], "pos": [0, -2 * y / 3, 0]},
                {"type": "box", "size": [x / 3, 2 * y / 3, z], "pos": [0, y / 3, 0]},
            ]
        raise ValueError(f"unknown object kind {self.kind!r}")


def _o(name: str, kind: str, size_cm: tuple[float, float, float], mass_g: float) -> ObjectSpec:
    x, y, z = (float(s) / 100.0 for s in size_cm)
    return ObjectSpec(name, kind, (x, y, z), mass_g / 1000.0)


TRAINING_OBJECTS: tuple[ObjectSpec, ...] = (
    _o("cube_5cm", "box", (5, 5, 5), 26.8),  # rubber cube
    _o("cube_6cm", "box", (6, 6, 6), 92.9),  # Rubik's cube 3x
    _o("cube_7cm", "box", (7, 7, 7), 132.3),  # Rubik's cube 4x
    _o("soft_cube_6cm", "box", (6, 6, 6), 16.1),  # fabric cube
    _o("block_7x5x5", "box", (7, 5, 5), 134.5),  # wooden cube's mass on a block
    _o("block_6x4x4", "box", (6, 4, 4), 68.7),  # energy stick
    _o("flat_block_7x6x3", "box", (7, 6, 3), 77.3),  # disk toy
    _o("cylinder_6x6", "cylinder", (6, 6, 6), 92.9),
    _o("cylinder_5x7", "cylinder", (5, 5, 7), 68.7),
    _o("disk_7x3", "cylinder", (7, 7, 3), 77.3),  # disk toy
    _o("ball_6cm", "sphere", (6, 6, 6), 30.9),  # moon ball
    _o("capsule_7x4", "capsule", (7, 4, 4), 68.7),
    _o("ellipsoid_7x5x4", "ellipsoid", (7, 5, 4), 77.3),
    _o("egg_6x5x5", "ellipsoid", (6, 5, 5), 30.9),
    _o("l_block_7x4x5", "l_block", (7, 4, 5), 92.9),
    _o("t_block_6x6x4", "t_block", (6, 6, 4), 77.3),
)
"""The 16 training objects (equal environments per object)."""

LEAP_CUBE = _o("leap_cube_7.5cm", "box", (7.5, 7.5, 7.5), 90.0)
"""The LEAP Hand's 7.5 cm cube, for comparison (mass: a printed cube of that size, an
estimate; the LEAP paper gives none)."""

OBJECTS: dict[str, ObjectSpec] = {o.name: o for o in (*TRAINING_OBJECTS, LEAP_CUBE)}
"""Every object by name."""


def object_names(group: str) -> tuple[str, ...]:
    """Objects of a named group: ``training`` (the 16), ``leap`` (the cube) or one object's name."""
    if group == "training":
        return tuple(o.name for o in TRAINING_OBJECTS)
    if group == "leap":
        return (LEAP_CUBE.name,)
    if group in OBJECTS:
        return (group,)
    raise KeyError(f"unknown object or group {group!r}; groups: training, leap; objects: {sorted(OBJECTS)}")


def bounding_radius_m(obj: ObjectSpec) -> float:
    """Radius of the sphere around the object's extent."""
    return 0.5 * float(np.linalg.norm(obj.size_m))
