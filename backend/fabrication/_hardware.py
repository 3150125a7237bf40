"""Every hardware dimension, clearance, mass and material constant of a kit, in ONE place.

The servo frame (``T_world_servo``, used by every other module):

- origin at the horn centre, on the hinge axis, at the joint;
- +z along the hinge axis (the horn axis);
- +y from the servo's bottom toward its top (the horn end), pointing into the child;
- +x = y × z (across the servo's 20 mm width).

In that frame the XL330-M288-T body is the box x ∈ [−10, 10], y ∈ [−24, 10],
z ∈ [−13, 13] mm: 20 × 34 × 26 mm (W × H × D, ROBOTIS e-Manual) with the horn axis
10 mm below the top face (a modelling choice: the e-Manual drawing puts the output
between 9 and 11 mm from the top; correct it here if a drawing says otherwise).

The FPX330 frames are modelled as plates with the clearances below (ROBOTIS gives no
dimensions in our sources, so these are documented estimates):

- FPX330-H101 hinge frame (moves with the child): a U around the servo's top end, two
  side plates on the horn and idler faces and a base plate beyond the top face; the
  child is screwed to the base plate through six inserts behind it.
- FPX330-S102 base frame (radial mount): a plate on the servo's bottom face, screwed to
  the parent through six inserts behind it (along −y, the parent's long axis).
- FPX330-S101 side frame (lateral mount): a plate on one of the servo's ±x side faces,
  screwed to the parent through six inserts beside it (along ∓x, across the parent).

So each actuator uses 12 M3 heat-set inserts: six in the parent, six in the child.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MM = 1e-3
"""One millimetre in metres."""

# --- Servo -----------------------------------------------------------------------------
SERVO_NAME = "XL330-M288-T"
SERVO_SIZE_M = np.array([20.0, 34.0, 26.0]) * MM
"""Servo body W × H × D (x, y, z in the servo frame)."""
SERVO_HORN_FROM_TOP_M = 10.0 * MM
"""Distance from the top face (+y end) down to the horn axis."""
SERVO_MASS_KG = 0.018
SERVO_STALL_TORQUE_NM = 0.52
"""Stall torque at 5 V (the recommended supply)."""
SERVO_STIFFNESS_NM_PER_RAD = 3.0
"""Position-loop stiffness used in simulation (paper: 2.8-3.1 N·m/rad)."""
SERVO_DAMPING_NMS_PER_RAD = 0.1
"""Position-loop damping used in simulation (paper: 0.08-0.12 N·m·s/rad)."""

# --- Frames ----------------------------------------------------------------------------
FRAME_PLATE_M = 2.5 * MM
"""Thickness of every frame plate."""
FRAME_GAP_M = 0.5 * MM
"""Gap between the servo body and the H101 plates (so the U turns freely)."""
H101_SIDE_REACH_M = 8.0 * MM
"""How far the H101 side plates reach below the horn axis (toward the servo bottom)."""
H101_MASS_KG = 0.003
"""FPX330-H101 with idler (estimate)."""
S102_MASS_KG = 0.0015
"""FPX330-S102 base frame (estimate)."""
S101_MASS_KG = 0.002
"""FPX330-S101 side frame (estimate)."""

# --- Inserts, cavities, channels -------------------------------------------------------
INSERTS_PER_ACTUATOR = 12
"""Six in the parent (behind the S10x frame), six in the child (behind the H101)."""
INSERT_OD_M = 5.0 * MM
"""Heat-set insert outer diameter (M3 × 6 mm brass, 5 mm OD)."""
INSERT_HOLE_D_M = 4.4 * MM
"""Printed hole for the insert (the knurl melts 0.3 mm into the wall each side)."""
INSERT_HOLE_DEPTH_M = 6.5 * MM
"""Hole depth: insert length 6 mm plus 0.5 mm for the melt."""
INSERT_BLOCK_M = 7.5 * MM
"""Material the inserts need behind a frame plate: hole depth plus a 1 mm floor."""
INSERT_MASS_KG = 0.00025
SERVO_WALL_M = 2.0 * MM
"""Thinnest wall that grips a servo in its pocket (about four 0.45 mm perimeters)."""
CAVITY_CLEARANCE_M = 0.3 * MM
"""Every hardware cavity is its box grown by this on every side (a printed slip fit)."""
CABLE_CHANNEL_D_M = 5.0 * MM
"""Cable channel diameter (a Robot Cable-X3P with its connector passes through)."""

# --- Print -----------------------------------------------------------------------------
PLA_DENSITY_KG_M3 = 1240.0
"""Solid PLA."""
PLA_INFILL = 0.2
"""Infill share of the slicer profile the masses assume (PrusaSlicer's default 20 %)."""
PLA_SHELL_M = 1.25 * MM
"""Effective solid shell (perimeters plus top and bottom layers) of that profile: the
least-squares fit of ``printed_mass_kg`` to PrusaSlicer 2.5's G-code ("total filament used
[g]", 0.3 mm layers, 20 % infill) over 24 parts (5-580 cm³) of sampled kits
(``benchmarks/bench_kit.py --slicer``); within about 10 % of the slicer on each part,
where a constant 60 % of solid was off by up to 80 % (``docs/fabrication.md``)."""


def printed_mass_kg(volume_m3: float, area_m2: float) -> float:
    """Printed PLA mass of a part: a solid shell of :data:`PLA_SHELL_M` over its surface and
    :data:`PLA_INFILL` of the rest, never more than the solid part:
    ``ρ · min(V, f V + (1 − f) A t)``."""
    v = max(volume_m3, 0.0)
    return PLA_DENSITY_KG_M3 * min(v, PLA_INFILL * v + (1.0 - PLA_INFILL) * area_m2 * PLA_SHELL_M)


KNUCKLE_GAP_M = 1.0 * MM
"""Gap left between a parent and a child where the joint's knuckle is split."""


@dataclass(frozen=True)
class Box:
    """An oriented box: ``lo``/``hi`` corners (3,) metres in the frame ``T_world_box``."""

    name: str
    T_world_box: np.ndarray
    """(4, 4) pose of the box's frame (the servo frame for all hardware here)."""
    lo: np.ndarray
    hi: np.ndarray

    @property
    def size_m(self) -> np.ndarray:
        return self.hi - self.lo

    @property
    def volume_m3(self) -> float:
        return float(np.prod(self.hi - self.lo))

    @property
    def centre_world_m(self) -> np.ndarray:
        """(3,) box centre in the world frame."""
        return self.T_world_box[:3, :3] @ (0.5 * (self.lo + self.hi)) + self.T_world_box[:3, 3]

    def grown(self, d_m: float) -> Box:
        """The same box grown by ``d_m`` on every side."""
        return Box(self.name, self.T_world_box, self.lo - d_m, self.hi + d_m)

    def to_local(self, points_m: np.ndarray) -> np.ndarray:
        """World points (N, 3) → box-frame points (N, 3)."""
        R, t = self.T_world_box[:3, :3], self.T_world_box[:3, 3]
        return (np.asarray(points_m) - t) @ R

    def sdf(self, points_m: np.ndarray) -> np.ndarray:
        """Exact signed distance (negative inside). Shape: (N, 3) → (N,)."""
        p = self.to_local(points_m)
        c, h = 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo)
        q = np.abs(p - c) - h
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0)

    def sample_points(self, pitch_m: float) -> np.ndarray:
        """Cell centres of a lattice of about ``pitch_m`` filling the box: (N, 3) world."""
        n = np.maximum(np.ceil((self.hi - self.lo) / pitch_m).astype(int), 1)
        axes = [self.lo[d] + (np.arange(n[d]) + 0.5) * (self.hi[d] - self.lo[d]) / n[d] for d in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return g @ self.T_world_box[:3, :3].T + self.T_world_box[:3, 3]

    def inertia_about_centre(self, mass_kg: float) -> np.ndarray:
        """(3, 3) inertia of a solid box of ``mass_kg`` about its centre, world axes."""
        a, b, c = self.hi - self.lo
        local = mass_kg / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        R = self.T_world_box[:3, :3]
        return R @ local @ R.T

    def to_manifold(self):
        """The box as a ``manifold3d.Manifold`` in world coordinates (metres)."""
        import manifold3d as m3

        cube = m3.Manifold.cube(list(self.hi - self.lo)).translate(list(self.lo))
        return cube.transform(self.T_world_box[:3, :].tolist())

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "T_world_box": np.round(self.T_world_box, 6).tolist(),
            "lo_m": np.round(self.lo, 6).tolist(),
            "hi_m": np.round(self.hi, 6).tolist(),
        }


def _b(name: str, T: np.ndarray, lo_mm, hi_mm) -> Box:
    return Box(name, T, np.asarray(lo_mm, float) * MM, np.asarray(hi_mm, float) * MM)


def servo_box(T_world_servo: np.ndarray) -> Box:
    """The XL330-M288-T body."""
    top = SERVO_HORN_FROM_TOP_M / MM
    w, h, d = SERVO_SIZE_M / MM
    return _b("servo", T_world_servo, [-w / 2, top - h, -d / 2], [w / 2, top, d / 2])


def servo_pocket(T_world_servo: np.ndarray) -> Box:
    """The servo with the pocket that grips it: its box grown by the cavity clearance plus
    :data:`SERVO_WALL_M` (the fit check's "servo box + wall")."""
    return servo_box(T_world_servo).grown(CAVITY_CLEARANCE_M + SERVO_WALL_M)


def h101_boxes(T_world_servo: np.ndarray) -> list[Box]:
    """The FPX330-H101 U: two side plates (±z) and the base plate beyond the top face."""
    w, _, d = SERVO_SIZE_M / MM
    top, g, t, r = SERVO_HORN_FROM_TOP_M / MM, FRAME_GAP_M / MM, FRAME_PLATE_M / MM, H101_SIDE_REACH_M / MM
    zi, zo = d / 2 + g, d / 2 + g + t
    return [
        _b("h101_side_pos", T_world_servo, [-w / 2, -r, zi], [w / 2, top + g + t, zo]),
        _b("h101_side_neg", T_world_servo, [-w / 2, -r, -zo], [w / 2, top + g + t, -zi]),
        _b("h101_base", T_world_servo, [-w / 2, top + g, -zo], [w / 2, top + g + t, zo]),
    ]


def h101_insert_block(T_world_servo: np.ndarray) -> Box:
    """Child material behind the H101 base plate that takes its six inserts."""
    w, _, d = SERVO_SIZE_M / MM
    y0 = (SERVO_HORN_FROM_TOP_M + FRAME_GAP_M + FRAME_PLATE_M) / MM
    zo = d / 2 + (FRAME_GAP_M + FRAME_PLATE_M) / MM
    return _b("h101_inserts", T_world_servo, [-w / 2, y0, -zo], [w / 2, y0 + INSERT_BLOCK_M / MM, zo])


def frame_boxes(T_world_servo: np.ndarray, mount: str) -> tuple[Box, Box]:
    """(frame plate, insert block) of the parent-side frame.

    ``mount``: ``radial`` (S102 under the bottom face), ``lateral+x`` or ``lateral-x``
    (S101 on that side face).
    """
    w, h, d = SERVO_SIZE_M / MM
    top, t, blk = SERVO_HORN_FROM_TOP_M / MM, FRAME_PLATE_M / MM, INSERT_BLOCK_M / MM
    bot = top - h
    if mount == "radial":
        return (
            _b("s102", T_world_servo, [-w / 2, bot - t, -d / 2], [w / 2, bot, d / 2]),
            _b("s102_inserts", T_world_servo, [-w / 2, bot - t - blk, -d / 2], [w / 2, bot - t, d / 2]),
        )
    if mount in ("lateral+x", "lateral-x"):
        s = 1.0 if mount == "lateral+x" else -1.0
        x0, x1, x2 = s * w / 2, s * (w / 2 + t), s * (w / 2 + t + blk)
        return (
            _b("s101", T_world_servo, [min(x0, x1), bot, -d / 2], [max(x0, x1), top, d / 2]),
            _b("s101_inserts", T_world_servo, [min(x1, x2), bot, -d / 2], [max(x1, x2), top, d / 2]),
        )
    raise ValueError(f"unknown mount {mount!r}")


def insert_sites(T_world_servo: np.ndarray, mount: str) -> tuple[np.ndarray, np.ndarray]:
    """Insert holes of one side: (6, 3) hole mouths (world, on the plate) and (6, 3) unit
    directions into the material. ``mount``: ``h101`` (child side) or a parent mount."""
    w, h, d = SERVO_SIZE_M / MM
    top, g, t = SERVO_HORN_FROM_TOP_M / MM, FRAME_GAP_M / MM, FRAME_PLATE_M / MM
    if mount == "h101":
        y = top + g + t
        local = [[x, y, z] for x in (-5.0, 5.0) for z in (-10.0, 0.0, 10.0)]
        direction = [0.0, 1.0, 0.0]
    elif mount == "radial":
        y = top - h - t
        local = [[x, y, z] for x in (-5.0, 5.0) for z in (-9.0, 0.0, 9.0)]
        direction = [0.0, -1.0, 0.0]
    else:
        s = 1.0 if mount == "lateral+x" else -1.0
        x = s * (w / 2 + t)
        local = [[x, y, z] for y in (top - h + 6.0, top - h / 2, top - 6.0) for z in (-6.5, 6.5)]
        direction = [s, 0.0, 0.0]
    R, o = T_world_servo[:3, :3], T_world_servo[:3, 3]
    mouths = (np.asarray(local) * MM) @ R.T + o
    dirs = np.tile(R @ np.asarray(direction), (len(local), 1))
    return mouths, dirs


def frame_mass_kg(mount: str) -> float:
    """Mass of the parent-side frame of ``mount``."""
    return S102_MASS_KG if mount == "radial" else S101_MASS_KG


def mount_family(mount: str) -> str:
    """``radial`` or ``lateral`` (the BOM's distinction) of a mount string."""
    return "radial" if mount == "radial" else "lateral"
