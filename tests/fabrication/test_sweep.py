import dataclasses

import numpy as np
import pytest

from backend.fabrication import JointMount, PartField, SweepConfig, rotation, sweep_joint


def test_rotation_is_right_handed():
    np.testing.assert_allclose(rotation(np.array([0, 0, 2.0]), np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    R = rotation(np.array([1.0, 2.0, 3.0]), 0.7)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R @ np.array([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0], atol=1e-12)


def _box_field(name, lo, hi, pitch):
    """A PartField of an axis-aligned box (exact SDF), lattice padded by 3 cells."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    origin = lo - 3 * pitch
    shape = tuple(np.ceil((hi - lo) / pitch).astype(int) + 7)
    idx = np.indices(shape).reshape(3, -1).T
    p = origin + pitch * idx
    c, h = (lo + hi) / 2, (hi - lo) / 2
    q = np.abs(p - c) - h
    f = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    return PartField(name, origin, pitch, f.reshape(shape).astype(np.float32))


def _hinge_mount(T_world_servo: np.ndarray, *, enclosed: float, backing: dict) -> JointMount:
    """A radial mount of a hinge at the origin about +z between parts "p" and "c"."""
    return JointMount(
        name="a0_s0",
        parent="p",
        child="c",
        joint_m=np.zeros(3),
        axis=np.array([0.0, 0.0, 1.0]),
        T_world_servo=T_world_servo,
        mount="radial",
        enclosed=enclosed,
        backing=backing,
        hinge_backing=1.0,
    )


def _far_hardware_mount() -> JointMount:
    """A hinge at the origin about +z whose hardware sits 1 m away (parts only)."""
    T = np.eye(4)
    T[:3, 3] = [1.0, 1.0, 1.0]
    return _hinge_mount(T, enclosed=1.0, backing={})


def _bare_sweep(*, max_loss: float) -> SweepConfig:
    """5° steps up to ±150°, no clearance and no hardware-grip limits: only geometry stops it."""
    return SweepConfig(
        step_rad=np.deg2rad(5.0),
        max_rad=np.deg2rad(150.0),
        max_loss=max_loss,
        clearance_m=0.0,
        min_enclosed=0.0,
    )


def test_bar_against_a_wall_stops_where_the_hand_worked_contact_is():
    # Parent: a wall behind the hinge (x <= -5 mm, |y| <= 60 mm). Child: a bar along +x,
    # x in 5..50 mm, |y| <= 5 mm. Turning +t about +z, its corner (50, 5) mm is the first to
    # reach the wall's face x = -5 mm: 50 cos t - 5 sin t = -5 at t = 90° exactly. At 85°
    # the corner is 4.38 mm from the face, more than its step margin r * 5°/2 = 2.19 mm
    # (r = 50.25 mm), so 85° is accepted; at 90° it touches, so the limit is 85°.
    pitch = 0.001
    parent = _box_field("p", [-0.03, -0.06, -0.01], [-0.005, 0.06, 0.01], pitch)
    child = _box_field("c", [0.005, -0.005, -0.01], [0.05, 0.005, 0.01], pitch)
    cfg = _bare_sweep(max_loss=0.0)
    sw = sweep_joint(parent, child, _far_hardware_mount(), config=cfg)
    assert sw.upper_rad == pytest.approx(np.deg2rad(85.0))
    assert sw.lower_rad == pytest.approx(-sw.upper_rad)  # mirror symmetric
    assert sw.stop_upper == "volume" and sw.stop_lower == "volume"
    assert sw.child_removed_m3 == 0.0 and sw.parent_removed_m3 == 0.0


def test_loss_budget_lets_the_sweep_carve_further_and_stops_before_the_budget():
    pitch = 0.001
    parent = _box_field("p", [-0.03, -0.06, -0.01], [-0.005, 0.06, 0.01], pitch)
    child = _box_field("c", [0.005, -0.005, -0.01], [0.05, 0.005, 0.01], pitch)
    v_child, v_parent = child.volume_m3, parent.volume_m3
    cfg = _bare_sweep(max_loss=0.2)
    sw = sweep_joint(parent, child, _far_hardware_mount(), config=cfg)
    assert sw.upper_rad > np.deg2rad(85.0) + 1e-9  # past the no-loss limit: material was removed
    assert 0 < sw.child_removed_m3 <= 0.2 * v_child + 1e-12
    assert sw.parent_removed_m3 <= 0.2 * v_parent + 1e-12
    assert child.volume_m3 == pytest.approx(v_child - sw.child_removed_m3)
    accepted = [s for s in sw.steps if s.accepted]
    assert all(s.child_loss <= 0.2 and s.parent_loss <= 0.2 for s in accepted)
    assert any(not s.accepted and s.stop == "volume" for s in sw.steps)


def test_sweep_stops_before_a_split():
    # A tall post stands in the bar's path at radius 20-30 mm (90° from the bar): turning
    # into it, the removal cuts the bar through long before either part loses half its
    # volume, so the sweep must stop at a split, leaving the bar in one piece.
    pitch = 0.001
    parent = _box_field("p", [-0.006, 0.02, -0.05], [0.006, 0.03, 0.05], pitch)
    child = _box_field("c", [0.005, -0.005, -0.01], [0.05, 0.005, 0.01], pitch)
    cfg = _bare_sweep(max_loss=0.5)
    sw = sweep_joint(parent, child, _far_hardware_mount(), config=cfg)
    assert sw.stop_upper == "split"
    assert len(child.components()) == 1 and len(parent.components()) == 1
    # The post's near edge is at atan2(20, 6) = 73°: contact comes before 90°.
    assert np.deg2rad(45.0) < sw.upper_rad < np.pi / 2
    assert sw.stop_lower == "max" and sw.lower_rad == pytest.approx(-np.deg2rad(150.0))


def test_sweep_stops_before_the_servo_goes_loose():
    # Parent: a 24 × 30 mm block ending 0.5 mm before the hinge (+z through the origin);
    # its servo points back along -x. Child: a 4 cm wide block beyond the hinge. At rest the
    # servo case + wall (24.6 × 38.6 × 27.6 mm, 26.8 mm of it behind the hinge) is
    # 26.3/38.6 * 24/24.6 = 66.5 % in the parent (68.8 % sampled at 1.5 mm); turning, the
    # child's corners (20 mm from the axis) eat the parent's end around the servo. With a
    # threshold 2 points under that, the sweep may spend only those 2 points (beyond what the
    # rest pose clears for the hinge frame) and must stop for it.
    import copy

    from backend.fabrication._hardware import servo_pocket
    from backend.fabrication._mount import servo_frame

    pitch = 0.0015
    parent = _box_field("p", [-0.06, -0.012, -0.015], [-0.0005, 0.012, 0.015], pitch)
    child = _box_field("c", [0.0005, -0.02, -0.02], [0.06, 0.02, 0.02], pitch)
    T = servo_frame(np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    pocket = servo_pocket(T).sample_points(0.0015)
    rest = float(np.mean(parent.sample(pocket) < 0))
    assert rest == pytest.approx(0.665, abs=0.03)
    mount = _hinge_mount(T, enclosed=rest, backing={"radial": 1.0})
    cfg = SweepConfig(max_loss=0.9, min_enclosed=rest - 0.02)
    p0, c0 = copy.deepcopy(parent), copy.deepcopy(child)
    sweep_joint(p0, c0, mount, config=dataclasses.replace(cfg, max_rad=0.0))
    after_rest = float(np.mean(p0.sample(pocket) < 0))
    sw = sweep_joint(parent, child, mount, config=cfg)
    assert sw.stop_upper == "hold" and sw.stop_lower == "hold"
    assert 0 < sw.upper_rad < np.deg2rad(130.0)
    assert float(np.mean(parent.sample(pocket) < 0)) >= after_rest - 0.02 - 1e-9
    assert {s.stop for s in sw.steps if not s.accepted} == {"hold"}
