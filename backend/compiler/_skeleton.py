"""Skeleton: where every spoke and segment sits, from the design parameters.

Frames and mappings the paper leaves open, chosen once here:

- World frame: origin at the hub centre, hub in the xy plane, +z its normal (up).
- Hub: ellipse with semi-axes ``radius * aspect`` along x and ``radius`` along y.
- Spoke foot: the point of azimuth ``phi`` on the ellipse scaled by ``ring_fraction``.
- Spoke direction: ``d = (cos t cos phi, cos t sin phi, sin t)`` with
  ``sin t = elevation`` (elevation is the z-component of the unit direction, so −1..1
  tilts from straight down to straight up).
- Spoke tip: ``foot + s d`` where ``s`` puts the tip ``length_m`` from the hub centre,
  then ``s`` is clamped to the 3.5–16 cm foot-to-tip range.
- Appendage base frame at the tip: x = d, y = normalise(+z × d) (horizontal, the side),
  z = x × y (the face). Straight-up or straight-down spokes use y = +y world.
- Segment ``k`` frame = previous frame · Rz(yaw bend) · Ry(−pitch bend): positive yaw turns
  toward +y (the side), positive pitch toward +z (the face). It starts at joint ``k``.
- Hinge axis of joint ``k``: the previous frame's y (lateral) or z (normal) axis; the
  previous frame of joint 0 is the appendage base frame (the spoke).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.design import SPOKE_FOOT_TO_TIP_M, Design


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class SpokeFrame:
    """One spoke's placement (built or not)."""

    index: int
    built: bool
    foot_m: np.ndarray
    """(3,) foot on the hub, world frame."""
    direction: np.ndarray
    """(3,) unit direction foot → tip."""
    tip_m: np.ndarray
    """(3,) tip, world frame (where the appendage starts)."""
    foot_to_tip_m: float
    """Clamped foot-to-tip length."""
    R_world_base: np.ndarray
    """(3, 3) appendage base frame at the tip (columns: along, side, face)."""


@dataclass(frozen=True)
class SegmentFrame:
    """One segment of one appendage, with the joint at its start."""

    appendage: int
    index: int
    """Position along the appendage, 0 = proximal."""
    count: int
    """Number of segments in this appendage (K)."""
    T_world_segment: np.ndarray
    """(4, 4) pose of the segment frame (origin at its joint; x along, y width, z depth)."""
    hinge_axis_world: np.ndarray
    """(3,) unit hinge axis of the joint at the segment's start."""
    length_m: float

    @property
    def joint_m(self) -> np.ndarray:
        """(3,) joint position (the segment's start), world frame."""
        return self.T_world_segment[:3, 3]

    @property
    def end_m(self) -> np.ndarray:
        """(3,) far end on the long axis, world frame."""
        return self.T_world_segment[:3, 3] + self.T_world_segment[:3, 0] * self.length_m


@dataclass(frozen=True)
class Skeleton:
    """Spoke frames (all five) and segment frames (appendage-major order)."""

    spokes: tuple[SpokeFrame, ...]
    segments: tuple[SegmentFrame, ...]
    appendage_spokes: tuple[int, ...]
    """Spoke index each appendage grows from."""


def spoke_direction(azimuth_rad: float, elevation: float) -> np.ndarray:
    """Unit spoke direction; ``elevation`` is its z-component."""
    s = float(np.clip(elevation, -1.0, 1.0))
    c = np.sqrt(max(0.0, 1.0 - s * s))
    return np.array([c * np.cos(azimuth_rad), c * np.sin(azimuth_rad), s])


def _base_frame(d: np.ndarray) -> np.ndarray:
    side = np.cross([0.0, 0.0, 1.0], d)
    n = np.linalg.norm(side)
    side = side / n if n > 1e-6 else np.array([0.0, 1.0, 0.0])
    face = np.cross(d, side)
    return np.stack([d, side, face], axis=1)


def build_skeleton(design: Design) -> Skeleton:
    """Place every spoke and segment of ``design`` (pure geometry, no solids)."""
    hub = design.hub
    built = set(design.built_spokes)
    lo, hi = SPOKE_FOOT_TO_TIP_M
    spokes = []
    for i, sp in enumerate(design.spokes):
        phi = sp.azimuth_rad
        foot = hub.ring_fraction * np.array(
            [hub.radius_m * hub.aspect * np.cos(phi), hub.radius_m * np.sin(phi), 0.0]
        )
        d = spoke_direction(phi, sp.elevation)
        fd = float(foot @ d)
        disc = fd * fd - float(foot @ foot) + sp.length_m**2
        s = -fd + np.sqrt(disc) if disc >= 0 else -fd
        s = float(np.clip(s, lo, hi))
        spokes.append(
            SpokeFrame(
                index=i,
                built=i in built,
                foot_m=foot,
                direction=d,
                tip_m=foot + s * d,
                foot_to_tip_m=s,
                R_world_base=_base_frame(d),
            )
        )
    app_spokes = tuple(sorted(built))
    segments = []
    for a, chain in enumerate(design.appendages):
        sf = spokes[app_spokes[a]]
        R_prev = sf.R_world_base
        p = sf.tip_m.copy()
        for k, seg in enumerate(chain):
            axis = R_prev[:, 1] if seg.hinge_axis == "lateral" else R_prev[:, 2]
            R = R_prev @ _rot_z(seg.yaw_bend_rad) @ _rot_y(-seg.pitch_bend_rad)
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, p
            segments.append(
                SegmentFrame(
                    appendage=a,
                    index=k,
                    count=len(chain),
                    T_world_segment=T,
                    hinge_axis_world=axis.copy(),
                    length_m=seg.length_m,
                )
            )
            p = p + R[:, 0] * seg.length_m
            R_prev = R
    return Skeleton(spokes=tuple(spokes), segments=tuple(segments), appendage_spokes=app_spokes)
