"""Solids: one signed distance field per body part, its shapes blended smoothly.

Root (one part): the hub plate, a boss at every spoke foot (built or not), a frame of
struts between neighbouring feet, every built spoke, and the webs between neighbouring
built spokes. Hub plate half-thickness is ``2 mm * (1 + infill)`` (4-10 mm); its hole
shrinks from ``0.8 * ring_fraction`` of the hub at infill 1 (a thin frame) to none at
infill 4 (solid). A spoke is a tapered capsule, radius ``radius_m`` at the foot and 60 %
of it at the tip. A web joins two built spokes that are neighbours by azimuth (and less
than half a turn apart): two thickened triangles spanning the feet and the points
``reach`` of the way to each tip, half-thickness ``0.5 * mean web radius * thinner spoke
radius``.

Segment (one part each): :class:`~backend.compiler._sdf.SegmentBody` blended with its
lobe, an ellipsoid two thirds along, shifted toward the face by 30 % of the local depth,
with semi-axes ``lobe`` times the local cross-section.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from backend.compiler._sdf import (
    Ellipsoid,
    EllipticRing,
    Primitive,
    TaperedCapsule,
    ThickTriangle,
    make_segment_body,
    smooth_min,
)
from backend.compiler._skeleton import Skeleton
from backend.design import Design

ROOT_BLEND_M = 0.005
"""Smooth-union radius between the root's shapes."""
SEGMENT_BLEND_M = 0.003
"""Smooth-union radius between a segment's body and its lobe."""
SPOKE_TIP_RADIUS_FRACTION = 0.6
"""Spoke radius at the tip over radius at the foot."""
_FAR = np.float32(1.0)
"""Value for 'far outside' where no primitive of a part reaches (1 m)."""


@dataclass(frozen=True)
class Part:
    """One printed body part: the root or one segment."""

    part_id: int
    """Label in the part-label volume: 1 = root, 2.. = segments in appendage-major order."""
    name: str
    """``root`` or ``a{appendage}_s{segment}``."""
    kind: Literal["root", "segment"]
    appendage: int
    """Appendage index (−1 for the root)."""
    segment: int
    """Segment index along the appendage (−1 for the root)."""
    count: int
    """Segments in this part's appendage (0 for the root)."""
    primitives: tuple[Primitive, ...]
    blend_m: float

    @property
    def bounds_m(self) -> np.ndarray:
        """(2, 3) world AABB of the whole part."""
        b = np.stack([p.bounds_m for p in self.primitives])
        return np.stack([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])

    @property
    def topological_position(self) -> float:
        """ch1 value: ``k / (K − 1)``; a one-segment appendage's segment is 0 (proximal)."""
        if self.kind == "root":
            return -1.0
        return 0.0 if self.count == 1 else self.segment / (self.count - 1)

    def evaluate(self, points_m: np.ndarray) -> np.ndarray:
        """SDF at arbitrary points. Shape: (N, 3) → (N,)."""
        p = np.asarray(points_m, dtype=np.float64)
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        out = np.full(len(p), _FAR, dtype=np.float64)
        for prim in self.primitives:
            out = smooth_min(out, prim.sdf(x, y, z), self.blend_m)
        return out

    def evaluate_lattice(
        self, origin_m: np.ndarray, pitch_m: float, shape: tuple[int, int, int]
    ) -> np.ndarray:
        """SDF on the lattice ``origin + pitch * (i, j, k)``, shape ``shape`` (float32).

        Each primitive is evaluated only inside its own bounding box (grown by the blend
        radius); elsewhere it is ≥ the blend radius away and cannot change the sign.
        """
        out = np.full(shape, _FAR, dtype=np.float32)
        origin = np.asarray(origin_m, dtype=np.float64)
        bounds = np.stack([p.bounds_m for p in self.primitives])  # (P, 2, 3)
        lo = np.maximum(np.floor((bounds[:, 0] - self.blend_m - origin) / pitch_m).astype(int), 0)
        hi = np.minimum(np.ceil((bounds[:, 1] + self.blend_m - origin) / pitch_m).astype(int) + 1, shape)
        o, k, first = origin.tolist(), np.float32(self.blend_m), True
        for prim, (l0, l1, l2), (h0, h1, h2) in zip(self.primitives, lo.tolist(), hi.tolist(), strict=True):
            if h0 <= l0 or h1 <= l1 or h2 <= l2:
                continue
            x = (o[0] + pitch_m * np.arange(l0, h0)).astype(np.float32)[:, None, None]
            y = (o[1] + pitch_m * np.arange(l1, h1)).astype(np.float32)[None, :, None]
            z = (o[2] + pitch_m * np.arange(l2, h2)).astype(np.float32)[None, None, :]
            v = prim.sdf(x, y, z).astype(np.float32, copy=False)
            block = out[l0:h0, l1:h1, l2:h2]
            # The first shape meets only the 'far' fill, where the blend is a plain min.
            block[...] = np.minimum(block, v) if first else smooth_min(block, v, float(k))
            first = False
        return out


def _root_primitives(design: Design, skel: Skeleton) -> list[Primitive]:
    hub = design.hub
    outer = np.array([hub.radius_m * hub.aspect, hub.radius_m])
    hole = 0.8 * hub.ring_fraction * (4.0 - hub.infill) / 3.0
    t = 0.002 * (1.0 + hub.infill)
    prims: list[Primitive] = [EllipticRing.make(outer, outer * hole, t)]
    order = sorted(range(len(skel.spokes)), key=lambda i: design.spokes[i].azimuth_rad)
    boss = np.array([1.5 * t, 1.2 * t, 1.2 * t])
    prims.extend(Ellipsoid.make(sf.foot_m, sf.R_world_base, boss) for sf in skel.spokes)
    for i, j in zip(order, order[1:] + order[:1], strict=True):
        a, b = skel.spokes[i].foot_m, skel.spokes[j].foot_m
        if np.linalg.norm(a - b) > 1e-6:
            prims.append(TaperedCapsule.make(a, b, 0.8 * t, 0.8 * t))
    built = [i for i in order if skel.spokes[i].built]
    for i in built:
        sf, sp = skel.spokes[i], design.spokes[i]
        prims.append(
            TaperedCapsule.make(sf.foot_m, sf.tip_m, sp.radius_m, SPOKE_TIP_RADIUS_FRACTION * sp.radius_m)
        )
    pairs = (
        list(zip(built, built[1:] + built[:1], strict=True))
        if len(built) > 2
        else ([(built[0], built[1])] if len(built) == 2 else [])
    )
    for i, j in pairs:
        gap = (design.spokes[j].azimuth_rad - design.spokes[i].azimuth_rad) % (2 * np.pi)
        if len(built) == 2:
            gap = min(gap, 2 * np.pi - gap)
        if gap >= np.pi:
            continue
        si, sj = skel.spokes[i], skel.spokes[j]
        reach = design.web_reach(i, j)
        pi_ = si.foot_m + reach * (si.tip_m - si.foot_m)
        pj_ = sj.foot_m + reach * (sj.tip_m - sj.foot_m)
        half = (
            0.5
            * 0.5
            * (design.spokes[i].web_radius + design.spokes[j].web_radius)
            * min(design.spokes[i].radius_m, design.spokes[j].radius_m)
        )
        # Coincident spokes make a degenerate (zero-area) web: nothing to build.
        prims.extend(
            ThickTriangle.make(tri[0], tri[1], tri[2], half)
            for tri in ((si.foot_m, pi_, pj_), (si.foot_m, pj_, sj.foot_m))
            if np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0])) > 1e-8
        )
    return prims


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def build_parts(design: Design, skel: Skeleton) -> list[Part]:
    """All parts of ``design``: the root first, then segments in appendage-major order."""
    parts = [
        Part(
            part_id=1,
            name="root",
            kind="root",
            appendage=-1,
            segment=-1,
            count=0,
            primitives=tuple(_root_primitives(design, skel)),
            blend_m=ROOT_BLEND_M,
        )
    ]
    for n, sf in enumerate(skel.segments):
        seg = design.appendages[sf.appendage][sf.index]
        R, o = sf.T_world_segment[:3, :3], sf.T_world_segment[:3, 3]
        body = make_segment_body(
            o,
            R,
            length_m=seg.length_m,
            width_m=seg.width_m,
            depth_m=seg.depth_m,
            taper=seg.taper,
            gain=seg.gain,
            phase_rad=seg.phase_rad,
            asymmetry=seg.asymmetry,
            twist_rad=seg.twist_rad,
        )
        u = 2.0 / 3.0
        scale = (1.0 + (seg.taper - 1.0) * u) * (
            1.0 + 0.12 * seg.gain * np.sin(2 * np.pi * u + seg.phase_rad)
        )
        a, b = 0.5 * seg.width_m * scale, 0.5 * seg.depth_m * scale
        th = seg.twist_rad * u
        R_lobe = R @ _rot_x(th)
        lean = 0.3 * seg.asymmetry * 0.5 * seg.width_m * np.cos(np.pi * u)
        centre_local = np.array([u * seg.length_m, lean, 0.0])
        centre = o + R @ centre_local + R_lobe[:, 2] * 0.3 * b
        lobe = Ellipsoid.make(centre, R_lobe, np.array([0.22 * seg.length_m, seg.lobe * a, seg.lobe * b]))
        parts.append(
            Part(
                part_id=2 + n,
                name=f"a{sf.appendage}_s{sf.index}",
                kind="segment",
                appendage=sf.appendage,
                segment=sf.index,
                count=sf.count,
                primitives=(body, lobe),
                blend_m=SEGMENT_BLEND_M,
            )
        )
    return parts
