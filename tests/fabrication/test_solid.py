import numpy as np
import pytest

from backend.compiler import compile_design
from backend.fabrication import build_fields
from backend.fabrication._solid import part_field
from tests.fabrication._designs import arm_design, segment


def _inside_points(pf):
    return pf.cell_points(np.argwhere(pf.field < 0))


def test_knuckles_are_split_so_parts_share_no_material():
    cd = compile_design(
        arm_design([segment(), segment(pitch_bend_rad=0.2, yaw_bend_rad=-0.2)]), resolution=64
    )
    by = {p.name: p for p in cd.parts}
    raw = {n: part_field(p, 0.002) for n, p in by.items()}
    # The compiler's solids overlap at each knuckle ...
    assert np.any(by["root"].evaluate(_inside_points(raw["a0_s0"])) < 0)
    assert np.any(by["a0_s0"].evaluate(_inside_points(raw["a0_s1"])) < 0)
    fields = build_fields(cd, pitch_m=0.002)
    # ... the print lattices do not: no cell of one lies inside its neighbour, with the gap.
    for a, b in (("root", "a0_s0"), ("a0_s0", "a0_s1")):
        assert np.all(fields[a].sample(_inside_points(fields[b])) > 0)
        assert np.all(fields[b].sample(_inside_points(fields[a])) > 0)
    # The child keeps everything at least half the 1 mm gap beyond the plane, nothing before.
    sf = cd.skeleton.segments[1]
    s = (_inside_points(fields["a0_s1"]) - sf.joint_m) @ sf.T_world_segment[:3, 0]
    assert s.min() >= 0.0005 - 1e-9
    # Only the caps go: the middle segment keeps its 4 cm × 6 cm body (less the gap),
    # about pi * 2 cm * 2 cm * 5.9 cm = 74 cm³, and loses about its two caps (2 × 17 cm³).
    body = np.pi * 0.02**2 * 0.059
    assert 0.9 * body < fields["a0_s0"].volume_m3 < min(1.1 * body, raw["a0_s0"].volume_m3)


def test_root_is_cut_only_near_the_joint():
    cd = compile_design(arm_design([segment()]), resolution=64)
    raw = part_field(cd.parts[0], 0.002)
    fields = build_fields(cd, pitch_m=0.002)
    lost = (raw.field < 0) & (fields["root"].field >= 0)
    pts = raw.cell_points(np.argwhere(lost))
    tip = cd.skeleton.spokes[0].tip_m
    assert len(pts) > 0
    assert np.linalg.norm(pts - tip, axis=1).max() < 0.03 + 0.02 + 0.003 + 1e-9
    assert fields["root"].volume_m3 == pytest.approx(raw.volume_m3 - len(pts) * 0.002**3)


def test_field_sampling_interpolates_and_is_far_outside_the_lattice():
    cd = compile_design(arm_design([segment()]), resolution=64)
    pf = part_field(cd.parts[1], 0.002)
    idx = np.array([[5, 6, 7], [10, 10, 10]])
    np.testing.assert_allclose(pf.sample(pf.cell_points(idx)), pf.field[tuple(idx.T)], rtol=1e-6)
    assert pf.sample(np.array([[5.0, 5.0, 5.0]]))[0] == pytest.approx(1.0)
