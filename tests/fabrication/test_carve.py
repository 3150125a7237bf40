import manifold3d as m3
import numpy as np
import pytest

from backend.fabrication import PartField
from backend.fabrication._carve import carve, cylinder, field_to_manifold, manifold_to_trimesh


def _sphere_field(r, pitch):
    n = int(np.ceil(2 * r / pitch)) + 2  # the sphere touches the lattice border: padding closes it
    origin = np.full(3, -pitch * (n - 1) / 2)
    p = origin + pitch * np.indices((n, n, n)).reshape(3, -1).T
    f = np.linalg.norm(p, axis=1) - r
    return PartField("s", origin, pitch, f.reshape(n, n, n).astype(np.float32))


def test_lattice_to_manifold_is_closed_with_the_right_volume():
    man = field_to_manifold(_sphere_field(0.02, 0.001))
    assert man.status() == m3.Error.NoError
    assert man.volume() == pytest.approx(4 / 3 * np.pi * 0.02**3, rel=0.01)
    tm = manifold_to_trimesh(man)
    assert tm.is_watertight and tm.volume > 0
    assert field_to_manifold(PartField("e", np.zeros(3), 0.001, np.ones((4, 4, 4), np.float32))).is_empty()


def test_cylinder_goes_from_start_along_direction():
    c = cylinder(np.array([0.01, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]), 0.02, 0.004)
    lo, hi = np.array(c.bounding_box()[:3]), np.array(c.bounding_box()[3:])
    np.testing.assert_allclose([lo[2], hi[2]], [-0.02, 0.0], atol=1e-9)
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, [0.01, 0.0], atol=1e-4)
    assert c.volume() == pytest.approx(np.pi * 0.002**2 * 0.02, rel=0.03)  # 16-gon


def test_carve_counts_pieces_drops_crumbs_and_keeps_voids():
    block = m3.Manifold.cube([0.04, 0.02, 0.02])
    # A slab through the middle splits the block in two.
    slab = m3.Manifold.cube([0.002, 0.04, 0.04]).translate([0.019, -0.01, -0.01])
    _, pieces, _ = carve(block, [slab])
    assert pieces == 2
    # A slab 0.1 mm from the end leaves a crumb (0.25 % of the block): dropped.
    edge = m3.Manifold.cube([0.001, 0.04, 0.04]).translate([0.0001, -0.01, -0.01])
    out, pieces, dropped = carve(block, [edge])
    assert pieces == 1
    assert dropped == pytest.approx(0.0001 * 0.02 * 0.02, rel=1e-6)
    assert out.volume() == pytest.approx(0.04 * 0.02 * 0.02 - 0.0011 * 0.02 * 0.02, rel=1e-6)
    # A closed hole inside the solid (an insert hole ending in material) stays a hole.
    void = m3.Manifold.cube([0.004, 0.004, 0.004]).translate([0.018, 0.008, 0.008])
    out, pieces, _ = carve(block, [void, edge])
    assert pieces == 1
    assert out.volume() == pytest.approx(0.04 * 0.02 * 0.02 - 0.0011 * 0.02 * 0.02 - 0.004**3, rel=1e-6)


def test_a_zero_length_cylinder_is_empty_not_a_nan_solid():
    from backend.fabrication._carve import cylinder

    assert cylinder(np.zeros(3), np.zeros(3), 0.01, 0.005).is_empty()
    assert cylinder(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.0, 0.005).is_empty()
    c = cylinder(np.zeros(3), np.array([0.0, 0.0, 2.0]), 0.01, 0.005)
    # 16-gon of circumradius 2.5 mm, 10 mm long: 8 r² sin(π/8) ... area 16/2 r² sin(2π/16).
    assert c.volume() == pytest.approx(8 * 0.0025**2 * np.sin(2 * np.pi / 16) * 0.01, rel=1e-6)
