import numpy as np
import pytest

from backend.compiler import compile_design
from backend.fabrication import FitConfig, plan_mounts
from backend.fabrication._hardware import servo_box
from backend.fabrication._mount import servo_frame
from tests.fabrication._designs import arm_design, segment


def test_servo_frame_puts_the_horn_on_the_hinge_and_the_body_in_the_parent():
    T = servo_frame(np.array([0.1, 0.0, 0.0]), np.array([0.0, 2.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], [0, 1, 0])  # z = hinge axis
    np.testing.assert_allclose(R[:, 1], [1, 0, 0])  # y = parent's long axis, toward the child
    np.testing.assert_allclose(T[:3, 3], [0.1, 0, 0])
    # The body spans 24 mm back into the parent and 10 mm past the joint.
    b = servo_box(T)
    corners = b.sample_points(0.034)
    assert b.sdf(np.array([[0.1 - 0.0239, 0.0, 0.0], [0.1 + 0.0099, 0.0, 0.0]])).max() < 0
    assert b.sdf(np.array([[0.1 - 0.0241, 0.0, 0.0], [0.1 + 0.0101, 0.0, 0.0]])).min() > 0
    assert len(corners) == 1


def test_fat_arm_fits_radially_with_measured_shares():
    cd = compile_design(arm_design([segment(), segment(hinge_axis="normal")]), resolution=64)
    mounts = plan_mounts(cd)
    assert [m.name for m in mounts] == ["a0_s0", "a0_s1"]
    assert [m.parent for m in mounts] == ["root", "a0_s0"]
    for m in mounts:
        assert m.fits and m.reasons == []
        assert m.mount == "radial" and m.family == "radial"
        # The servo + 2.3 mm (wall and clearance) is 24.6 × 38.6 × 30.6 mm; a 4 cm round
        # section holds its cross-section whole (corner radius 19.6 mm < 20 mm), but its top
        # 12.3 mm (+ half the 1 mm knuckle gap) lie beyond the joint, in the child's end:
        # 38.6 - 12.3 - 0.5 = 25.8 of 38.6 mm are in the parent.
        assert m.enclosed == pytest.approx(25.8 / 38.6, abs=0.6 / 38.6)
        assert m.backing["radial"] > 0.95
        assert m.backing["radial"] >= max(m.backing["lateral+x"], m.backing["lateral-x"])
        assert m.hinge_backing > 0.95
    np.testing.assert_allclose(mounts[0].axis, [0, 1, 0], atol=1e-12)  # lateral = spoke's side axis
    np.testing.assert_allclose(mounts[1].axis, [0, 0, 1], atol=1e-12)  # normal = previous face axis


def test_thin_child_is_rejected_naming_the_joint():
    cd = compile_design(arm_design([segment(), segment(width_m=0.01, depth_m=0.01)]), resolution=64)
    mounts = plan_mounts(cd)
    assert mounts[0].fits
    codes = {r.code for r in mounts[1].reasons}
    # A 1 cm segment neither backs the hinge frame nor can it hold the next servo.
    assert "hinge_frame_not_backed" in codes
    assert all(r.joint == "a0_s1" for r in mounts[1].reasons)
    assert any("a0_s1" in r.message for r in mounts[1].reasons)


def test_thin_parent_does_not_enclose_its_servo():
    cd = compile_design(arm_design([segment(width_m=0.012, depth_m=0.012), segment()]), resolution=64)
    mounts = plan_mounts(cd)
    bad = {r.code: r for r in mounts[1].reasons}
    assert "servo_not_enclosed" in bad
    assert mounts[1].enclosed < FitConfig().min_enclosed
    assert "a0_s0" in bad["servo_not_enclosed"].message  # names the parent that is too thin


def test_short_segment_between_two_servos_is_a_hardware_clash():
    short = arm_design([segment(length_m=0.03), segment()])
    mounts = plan_mounts(compile_design(short, resolution=64))
    clash = [r for r in mounts[1].reasons if r.code == "hardware_clash"]
    assert len(clash) == 1 and clash[0].joint == "a0_s1"
    # 45 mm leaves room: servo bottom plate 26.5 mm + hinge frame 13 mm = 39.5 mm.
    ok = plan_mounts(compile_design(arm_design([segment(length_m=0.045), segment()]), resolution=64))
    assert not any(r.code == "hardware_clash" for m in ok for r in m.reasons)


def test_thresholds_decide_the_verdict():
    cd = compile_design(arm_design([segment(width_m=0.02, depth_m=0.02), segment()]), resolution=64)
    lax = plan_mounts(cd, config=FitConfig(min_enclosed=0.0, min_backing=0.0, max_clash=1.0))
    strict = plan_mounts(cd, config=FitConfig(min_enclosed=1.0, min_backing=1.0))
    assert all(m.fits for m in lax)
    assert not any(m.fits for m in strict)


def test_a_fat_fifteen_joint_hand_fits_like_the_papers_robots():
    # The paper's built robots had 9-15 joints: five appendages of three 4.5 cm segments
    # with 3.5 cm sections, on 3 cm spokes, all fit (and all radially: every parent is long
    # enough to back a base frame behind its servo).
    from backend.design import Design, Hub, Spoke

    az = np.linspace(-np.pi, np.pi, 6)[:-1] + 0.3
    spokes = tuple(
        Spoke(
            azimuth_rad=float(a),
            activation=1.0,
            elevation=0.3,
            radius_m=0.03,
            length_m=0.08,
            web_radius=1.0,
            web_reach=0.7,
        )
        for a in az
    )
    arms = tuple(
        tuple(
            segment(
                length_m=0.045, width_m=0.035, depth_m=0.035, hinge_axis="lateral" if k % 2 == 0 else "normal"
            )
            for k in range(3)
        )
        for _ in range(5)
    )
    d = Design(
        hub=Hub(aspect=1.0, ring_fraction=0.5, radius_m=0.05, infill=4.0), spokes=spokes, appendages=arms
    )
    cd = compile_design(d, resolution=64)
    assert cd.valid
    mounts = plan_mounts(cd)
    assert len(mounts) == 15
    assert all(m.fits for m in mounts), [r.message for m in mounts for r in m.reasons]
    assert {m.mount for m in mounts} == {"radial"}
