"""Signed distance primitives, vectorised over broadcastable coordinate arrays.

Sign convention: negative inside, positive outside, zero on the surface. Every function
takes the coordinates as separate arrays ``x, y, z`` (any broadcastable shapes, metres,
world frame) so that lattice blocks can be evaluated from 1-D axes without materialising
an (N, 3) point array. Several primitives (ellipses, tapered capsules) are bounds rather
than exact distances away from their surface; their zero level set is exact, which is
what voxels and meshes need, and smooth blending only uses values near the surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Array = np.ndarray


def smooth_min(a: Array, b: Array, k: float) -> Array:
    """Polynomial smooth minimum (blend radius ``k`` metres); equals ``min`` when
    ``|a - b| >= k``."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _local(x: Array, y: Array, z: Array, origin: Array, R_world_local: Array):
    """World coordinates → local frame coordinates (``p_local = R^T (p - origin)``)."""
    # Python floats keep float32 lattices in float32 (NumPy scalars would upcast).
    dx, dy, dz = x - float(origin[0]), y - float(origin[1]), z - float(origin[2])
    R = R_world_local.tolist()
    return (
        R[0][0] * dx + R[1][0] * dy + R[2][0] * dz,
        R[0][1] * dx + R[1][1] * dy + R[2][1] * dz,
        R[0][2] * dx + R[1][2] * dy + R[2][2] * dz,
    )


@dataclass(frozen=True)
class Primitive:
    """A solid with an axis-aligned world bounding box (for culling)."""

    bounds_m: Array
    """(2, 3) world AABB [min, max] that contains the whole solid."""

    def sdf(self, x: Array, y: Array, z: Array) -> Array:  # pragma: no cover - interface
        raise NotImplementedError


def _aabb_of_local_box(lo: Array, hi: Array, origin: Array, R: Array) -> Array:
    corners = np.array(
        [[lo[0] if i & 1 else hi[0], lo[1] if i & 2 else hi[1], lo[2] if i & 4 else hi[2]] for i in range(8)]
    )
    world = corners @ R.T + origin
    return np.stack([world.min(axis=0), world.max(axis=0)])


@dataclass(frozen=True)
class TaperedCapsule(Primitive):
    """Segment ``a → b`` swept by a sphere whose radius goes linearly ``ra → rb``."""

    a: Array
    b: Array
    ra: float
    rb: float

    @staticmethod
    def make(a: Array, b: Array, ra: float, rb: float) -> TaperedCapsule:
        a, b = np.asarray(a, float), np.asarray(b, float)
        r = max(ra, rb)
        bounds = np.stack([np.minimum(a, b) - r, np.maximum(a, b) + r])
        return TaperedCapsule(bounds_m=bounds, a=a, b=b, ra=ra, rb=rb)

    def sdf(self, x, y, z):
        a, ba = self.a.tolist(), (self.b - self.a).tolist()
        px, py, pz = x - a[0], y - a[1], z - a[2]
        inv = 1.0 / (ba[0] ** 2 + ba[1] ** 2 + ba[2] ** 2)
        t = np.clip((px * ba[0] + py * ba[1] + pz * ba[2]) * inv, 0.0, 1.0)
        qx, qy, qz = px - t * ba[0], py - t * ba[1], pz - t * ba[2]
        return np.sqrt(qx * qx + qy * qy + qz * qz) - (self.ra + (self.rb - self.ra) * t)


@dataclass(frozen=True)
class Ellipsoid(Primitive):
    """Ellipsoid with semi-axes ``radii`` along the columns of ``R_world_local``."""

    origin: Array
    R_world_local: Array
    radii: Array

    @staticmethod
    def make(origin: Array, R_world_local: Array, radii: Array) -> Ellipsoid:
        origin, R, radii = (
            np.asarray(origin, float),
            np.asarray(R_world_local, float),
            np.asarray(radii, float),
        )
        return Ellipsoid(
            bounds_m=_aabb_of_local_box(-radii, radii, origin, R), origin=origin, R_world_local=R, radii=radii
        )

    def sdf(self, x, y, z):
        lx, ly, lz = _local(x, y, z, self.origin, self.R_world_local)
        r = self.radii.tolist()
        q = np.sqrt((lx / r[0]) ** 2 + (ly / r[1]) ** 2 + (lz / r[2]) ** 2)
        return (q - 1.0) * min(r)


@dataclass(frozen=True)
class EllipticRing(Primitive):
    """Flat elliptic plate in the world xy plane, centred on the origin, with an
    elliptic hole: outer semi-axes ``outer``, hole semi-axes ``inner`` (0 = solid),
    half-thickness ``half_thickness_m`` about z = 0, edges rounded."""

    outer: Array
    inner: Array
    half_thickness_m: float

    @staticmethod
    def make(outer: Array, inner: Array, half_thickness_m: float) -> EllipticRing:
        outer, inner = np.asarray(outer, float), np.asarray(inner, float)
        b = np.array([[-outer[0], -outer[1], -half_thickness_m], [outer[0], outer[1], half_thickness_m]])
        return EllipticRing(bounds_m=b, outer=outer, inner=inner, half_thickness_m=half_thickness_m)

    def sdf(self, x, y, z):
        o, i = self.outer.tolist(), self.inner.tolist()
        q = np.sqrt((x / o[0]) ** 2 + (y / o[1]) ** 2)
        d2 = (q - 1.0) * min(o)
        if min(i) > 0:
            qi = np.sqrt((x / i[0]) ** 2 + (y / i[1]) ** 2)
            d2 = np.maximum(d2, (1.0 - qi) * min(i))
        dz = np.abs(z) - self.half_thickness_m
        # Rounded extrusion of the 2-D distance along z.
        ox, oz = np.maximum(d2, 0.0), np.maximum(dz, 0.0)
        return np.minimum(np.maximum(d2, dz), 0.0) + np.sqrt(ox * ox + oz * oz)


@dataclass(frozen=True)
class ThickTriangle(Primitive):
    """Triangle ``(p0, p1, p2)`` thickened by ``half_thickness_m`` on both sides."""

    p0: Array
    p1: Array
    p2: Array
    half_thickness_m: float

    @staticmethod
    def make(p0: Array, p1: Array, p2: Array, half_thickness_m: float) -> ThickTriangle:
        pts = np.stack([p0, p1, p2]).astype(float)
        b = np.stack([pts.min(axis=0) - half_thickness_m, pts.max(axis=0) + half_thickness_m])
        return ThickTriangle(bounds_m=b, p0=pts[0], p1=pts[1], p2=pts[2], half_thickness_m=half_thickness_m)

    def sdf(self, x, y, z):
        # Unsigned distance to a triangle (the classic edge/face case split), vectorised.
        a, b, c = self.p0.tolist(), self.p1.tolist(), self.p2.tolist()
        ba, cb, ac = _sub3(b, a), _sub3(c, b), _sub3(a, c)
        nor = _cross3(ba, ac)
        pa = (x - a[0], y - a[1], z - a[2])
        pb = (x - b[0], y - b[1], z - b[2])
        pc = (x - c[0], y - c[1], z - c[2])
        inside = (
            np.sign(_dot3(_cross3(ba, nor), pa))
            + np.sign(_dot3(_cross3(cb, nor), pb))
            + np.sign(_dot3(_cross3(ac, nor), pc))
        ) >= 2.0

        def edge(e, p):
            t = np.clip(_dot3(e, p) / _dot3(e, e), 0.0, 1.0)
            qx, qy, qz = e[0] * t - p[0], e[1] * t - p[1], e[2] * t - p[2]
            return qx * qx + qy * qy + qz * qz

        d_edge = np.minimum(np.minimum(edge(ba, pa), edge(cb, pb)), edge(ac, pc))
        d_face = _dot3(nor, pa) ** 2 / _dot3(nor, nor)
        return np.sqrt(np.where(inside, d_face, d_edge)) - self.half_thickness_m


# Small-vector helpers on 3-lists: NumPy's per-call overhead dominates at this size.
def _sub3(u, v):
    return [u[0] - v[0], u[1] - v[1], u[2] - v[2]]


def _cross3(u, v):
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def _dot3(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


@dataclass(frozen=True)
class SegmentBody(Primitive):
    """The swept body of one appendage segment, in its own frame (x along, y width, z depth).

    Along ``u = clamp(x / length, 0, 1)`` the elliptic cross-section has half-sizes
    ``(width/2, depth/2) * taper_scale(u) * bumps(u)``, where
    ``taper_scale(u) = 1 + (taper - 1) u`` and ``bumps(u) = 1 + 0.12 gain sin(2 pi u + phase)``;
    its centre leans sideways by ``0.15 * asymmetry * width * cos(pi u)`` (one side near the
    joint, the other further on) and the section turns about x by ``twist * u``. Both ends
    are closed by ellipsoidal caps, so consecutive segments meet in a rounded knuckle.
    """

    origin: Array
    R_world_local: Array
    length_m: float
    half_width_m: float
    half_depth_m: float
    taper: float
    gain: float
    phase_rad: float
    asymmetry: float
    twist_rad: float

    @staticmethod
    def reach_m(
        half_width_m: float, half_depth_m: float, taper: float, gain: float, asymmetry: float
    ) -> float:
        """Largest distance of the surface from the long axis (for bounding boxes)."""
        return max(half_width_m, half_depth_m) * max(1.0, taper) * (1.0 + 0.12 * gain) + (
            0.3 * asymmetry * half_width_m
        )

    def sdf(self, x, y, z):
        lx, ly, lz = _local(x, y, z, self.origin, self.R_world_local)
        u = np.clip(lx / self.length_m, 0.0, 1.0)
        scale = (1.0 + (self.taper - 1.0) * u) * (
            1.0 + 0.12 * self.gain * np.sin(2 * np.pi * u + self.phase_rad)
        )
        a = self.half_width_m * scale
        b = self.half_depth_m * scale
        yc = ly - 0.3 * self.asymmetry * self.half_width_m * np.cos(np.pi * u)
        th = self.twist_rad * u
        c, s = np.cos(th), np.sin(th)
        ys = c * yc + s * lz
        zs = -s * yc + c * lz
        r = np.minimum(a, b)
        ex = np.maximum(np.maximum(-lx, lx - self.length_m), 0.0)
        return np.sqrt(ex * ex + (ys * r / a) ** 2 + (zs * r / b) ** 2) - r


def make_segment_body(
    origin: Array,
    R_world_local: Array,
    *,
    length_m: float,
    width_m: float,
    depth_m: float,
    taper: float,
    gain: float,
    phase_rad: float,
    asymmetry: float,
    twist_rad: float,
) -> SegmentBody:
    """A :class:`SegmentBody` with its conservative world bounding box."""
    hw, hd = width_m / 2, depth_m / 2
    reach = SegmentBody.reach_m(hw, hd, taper, gain, asymmetry)
    lo, hi = np.array([-reach, -reach, -reach]), np.array([length_m + reach, reach, reach])
    origin, R = np.asarray(origin, float), np.asarray(R_world_local, float)
    return SegmentBody(
        bounds_m=_aabb_of_local_box(lo, hi, origin, R),
        origin=origin,
        R_world_local=R,
        length_m=length_m,
        half_width_m=hw,
        half_depth_m=hd,
        taper=taper,
        gain=gain,
        phase_rad=phase_rad,
        asymmetry=asymmetry,
        twist_rad=twist_rad,
    )
