import numpy as np
import pytest

from backend.fabrication._hardware import (
    INSERTS_PER_ACTUATOR,
    Box,
    frame_boxes,
    h101_boxes,
    h101_insert_block,
    insert_sites,
    printed_mass_kg,
    servo_box,
)


def test_servo_box_is_the_xl330_with_the_horn_10mm_below_the_top():
    b = servo_box(np.eye(4))
    np.testing.assert_allclose(b.size_m, [0.020, 0.034, 0.026])
    np.testing.assert_allclose(b.hi[1], 0.010)
    np.testing.assert_allclose(b.lo[1], -0.024)
    assert b.volume_m3 == pytest.approx(0.020 * 0.034 * 0.026)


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


def test_frames_sit_on_the_servo_faces_and_h101_wraps_the_top():
    T = np.eye(4)
    servo = servo_box(T)
    plate, block = frame_boxes(T, "radial")
    assert plate.hi[1] == pytest.approx(servo.lo[1])  # under the bottom face
    assert block.hi[1] == pytest.approx(plate.lo[1])
    side, sblock = frame_boxes(T, "lateral-x")
    assert side.hi[0] == pytest.approx(servo.lo[0])
    assert sblock.hi[0] == pytest.approx(side.lo[0])
    plates = h101_boxes(T)
    assert {p.name for p in plates} == {"h101_side_pos", "h101_side_neg", "h101_base"}
    base = next(p for p in plates if p.name == "h101_base")
    assert base.lo[1] > servo.hi[1]  # a gap over the top face
    for p in plates:  # never inside the servo
        assert np.all(servo.sdf(p.sample_points(0.001)) > 0)
    assert h101_insert_block(T).lo[1] == pytest.approx(base.hi[1])
    with pytest.raises(ValueError, match="unknown mount"):
        frame_boxes(T, "diagonal")


@pytest.mark.parametrize("mount", ["h101", "radial", "lateral+x", "lateral-x"])
def test_six_insert_sites_per_side_point_out_of_the_servo(mount):
    T = np.eye(4)
    mouths, dirs = insert_sites(T, mount)
    assert mouths.shape == dirs.shape == (6, 3)
    assert 2 * len(mouths) == INSERTS_PER_ACTUATOR
    servo = servo_box(T)
    # Going into the material moves away from the servo.
    assert np.all(servo.sdf(mouths + 0.003 * dirs) > servo.sdf(mouths))
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)


def test_printed_mass_is_shell_plus_infill_capped_at_solid():
    # A 10 cm cube: V = 1000 cm³, A = 600 cm²: 1.24 * (0.2 * 1000 + 0.8 * 600 * 0.125) g.
    assert printed_mass_kg(1e-3, 0.06) * 1000 == pytest.approx(1.24 * (200 + 0.8 * 600 * 0.125))
    # A 2 mm plate is all shell: the solid mass.
    assert printed_mass_kg(0.1 * 0.1 * 0.002, 2 * 0.01 + 4 * 0.1 * 0.002) == pytest.approx(1240.0 * 2e-5)
    assert printed_mass_kg(-1.0, 0.0) == 0.0
