import numpy as np
import pytest

from backend.fabrication._hardware import (
    M3_HEAD_H_M,
    Box,
    frame_boxes,
    frame_plates,
    frame_screws,
    h101_boxes,
    h101_insert_block,
    h101_inside,
    h101_screws,
    horn_boxes,
    insert_sites,
    printed_mass_kg,
    servo_box,
)
from backend.fabrication._mount import box_overlap_m3


def test_servo_box_is_the_xl330_case_with_the_horn_9_5mm_below_the_top():
    b = servo_box(np.eye(4))
    # 20 x 34 x 23 mm case (the e-Manual's 26 mm includes the 3 mm horn).
    np.testing.assert_allclose(b.size_m, [0.020, 0.034, 0.023])
    np.testing.assert_allclose([b.lo[1], b.hi[1]], [-0.0245, 0.0095])
    horn, idler = horn_boxes(np.eye(4))
    np.testing.assert_allclose([horn.lo[2], horn.hi[2]], [0.0115, 0.0145])
    np.testing.assert_allclose([idler.lo[2], idler.hi[2]], [-0.0145, -0.0115])
    # Over horn and idler the servo is 29 mm deep (the drawing's 3 + 23 + 3).
    assert horn.hi[2] - idler.lo[2] == pytest.approx(0.029)


def test_box_sdf_hand_cases_in_a_moved_frame():
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90° about z
    T[:3, 3] = [1.0, 2.0, 3.0]
    b = Box("b", T, np.array([-0.1, -0.2, -0.3]), np.array([0.1, 0.2, 0.3]))
    pts = np.array(
        [
            [1.0, 2.0, 3.0],  # centre: 0.1 from the nearest (local x) faces
            [1.0, 2.5, 3.0],  # world +y = local +x: 0.5 - 0.1 outside
            [1.0 - 0.5, 2.0, 3.0],  # world -x = local +y: 0.5 - 0.2 outside
            [1.0, 2.0 + 0.4, 3.0 + 0.6],  # corner region: (0.3, 0.3) outside
        ]
    )
    np.testing.assert_allclose(b.sdf(pts), [-0.1, 0.4, 0.3, np.hypot(0.3, 0.3)], atol=1e-12)
    s = b.sample_points(0.05)
    assert len(s) == 4 * 8 * 12
    assert np.all(b.sdf(s) < 0)


def test_box_inertia_is_the_solid_box_formula_rotated():
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    b = Box("b", T, np.zeros(3), np.array([1.0, 2.0, 3.0]))
    inertia = b.inertia_about_centre(12.0)
    # Local diag (4+9, 1+9, 1+4) with local x along world y.
    np.testing.assert_allclose(inertia, np.diag([10.0, 13.0, 5.0]), atol=1e-12)


def test_frames_sit_on_the_servo_and_the_h101_turns_clear_of_it():
    T = np.eye(4)
    servo = servo_box(T)
    plate, block = frame_boxes(T, "radial")
    assert plate.hi[1] == pytest.approx(servo.lo[1])  # under the bottom face
    strips = frame_plates(T, "radial")
    assert len(strips) == 2 and all(abs(s.centre_world_m[0]) > 0.006 for s in strips)  # connector gap
    side, _ = frame_boxes(T, "lateral-x")
    assert side.hi[0] == pytest.approx(servo.lo[0])
    assert side.lo[1] < servo.lo[1]  # reaches below the case: its screws sit there
    plates = h101_boxes(T)
    assert {p.name for p in plates} == {"h101_side_pos", "h101_side_neg", "h101_base"}
    base = next(p for p in plates if p.name == "h101_base")
    assert base.lo[1] == pytest.approx(0.016)
    # The case's top corners turn on a 13.8 mm radius; the child's screw heads (inside the U,
    # under the base plate) start 16 - 1.65 = 14.35 mm from the axis: clear at every angle.
    corner = np.hypot(0.010, 0.0095)
    heads = [s.head for s in h101_screws(T) if s.name.startswith("h101_screw")]
    assert len(heads) == 6
    assert min(h.lo[1] for h in heads) == pytest.approx(0.016 - M3_HEAD_H_M)
    assert min(h.lo[1] for h in heads) > corner + 0.0005
    for p in [*plates, *horn_boxes(T)]:
        assert box_overlap_m3(p, servo) < 1e-12
    inside = h101_inside(T)
    assert inside.hi[1] == pytest.approx(base.lo[1])
    assert h101_insert_block(T).lo[1] == pytest.approx(base.hi[1] + 0.0005)
    with pytest.raises(ValueError, match="unknown mount"):
        frame_boxes(T, "diagonal")


@pytest.mark.parametrize(("mount", "n"), [("h101", 6), ("radial", 6), ("lateral+x", 4), ("lateral-x", 4)])
def test_insert_sites_point_out_of_the_servo_and_screw_heads_stay_off_it(mount, n):
    T = np.eye(4)
    mouths, dirs = insert_sites(T, mount)
    assert mouths.shape == dirs.shape == (n, 3)
    servo = servo_box(T)
    # Going into the material moves away from the servo.
    assert np.all(servo.sdf(mouths + 0.003 * dirs) > servo.sdf(mouths))
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    screws = h101_screws(T) if mount == "h101" else frame_screws(T, mount)
    for s in screws:
        assert box_overlap_m3(s.head, servo) < 1e-12, s.name
        if mount != "h101":  # a frame screw's driver passes beside or below the case
            assert box_overlap_m3(s.access, servo) < 1e-12, s.name
    # Inserts 7 mm apart or more: the 1 mm walls of neighbours do not cut each other's hole.
    d = np.linalg.norm(mouths[:, None] - mouths[None], axis=-1) + np.eye(n)
    assert d.min() >= 0.007 - 1e-9


def test_printed_mass_is_shell_plus_infill_capped_at_solid():
    # A 10 cm cube: V = 1000 cm³, A = 600 cm²: 1.24 * (0.2 * 1000 + 0.8 * 600 * 0.125) g.
    assert printed_mass_kg(1e-3, 0.06) * 1000 == pytest.approx(1.24 * (200 + 0.8 * 600 * 0.125))
    # A 2 mm plate is all shell: the solid mass.
    assert printed_mass_kg(0.1 * 0.1 * 0.002, 2 * 0.01 + 4 * 0.1 * 0.002) == pytest.approx(1240.0 * 2e-5)
    assert printed_mass_kg(-1.0, 0.0) == 0.0
