"""Compiler: skeleton rules, channels, graph, validity reasons and meshes on hand-built designs."""

import math

import numpy as np
import pytest

from backend.compiler import GRID_SIDE_M, GridSpec, build_skeleton, compile_design, part_mesh
from backend.design import sample_designs
from tests.factories import design, segment, spoke

AZ3 = [-2.5, -0.4, 1.7]


def three_chains(**seg_kw):
    """Appendages of 1, 2 and 5 straight horizontal segments, 120° apart."""
    spokes = [spoke(AZ3[i]) for i in range(3)] + [spoke(2.6, built=False), spoke(3.0, built=False)]
    return design([[segment(**seg_kw)], [segment(**seg_kw)] * 2, [segment(**seg_kw)] * 5], spokes=spokes)


class TestSkeleton:
    def test_spoke_tip_lies_length_from_centre(self):
        d = three_chains()
        sk = build_skeleton(d)
        for i in range(3):
            sf = sk.spokes[i]
            assert np.linalg.norm(sf.tip_m) == pytest.approx(0.08, abs=1e-12)
            np.testing.assert_allclose(sf.direction, [math.cos(AZ3[i]), math.sin(AZ3[i]), 0.0], atol=1e-12)
            # Foot on the ellipse at the ring fraction (hub radius 3 cm, aspect 1, ring 0.8).
            np.testing.assert_allclose(sf.foot_m, 0.024 * np.array([math.cos(AZ3[i]), math.sin(AZ3[i]), 0]))

    def test_foot_to_tip_is_clamped_to_3_5_cm(self):
        # Foot at x = 0.15 m (radius 5 cm, aspect 3, rim); a 6 cm spoke would end inside the hub.
        spokes = [spoke(0.0, length_m=0.06)] + [spoke(-2.0 + i, built=False) for i in range(4)]
        d = design([[segment()]], spokes=spokes, radius_m=0.05, aspect=3.0, ring_fraction=1.0)
        sf = build_skeleton(d).spokes[0]
        np.testing.assert_allclose(sf.foot_m, [0.15, 0.0, 0.0], atol=1e-12)
        assert sf.foot_to_tip_m == pytest.approx(0.035)
        np.testing.assert_allclose(sf.tip_m, [0.185, 0.0, 0.0], atol=1e-12)

    def test_vertical_spoke(self):
        spokes = [spoke(0.0, elevation=1.0)] + [spoke(-2.0 + i, built=False) for i in range(4)]
        sf = build_skeleton(design([[segment()]], spokes=spokes)).spokes[0]
        np.testing.assert_allclose(sf.tip_m, [0.024, 0.0, math.sqrt(0.08**2 - 0.024**2)], atol=1e-12)
        np.testing.assert_allclose(sf.R_world_base[:, 1], [0.0, 1.0, 0.0])

    def test_unbuilt_spokes_place_feet(self):
        sk = build_skeleton(three_chains())
        assert [s.built for s in sk.spokes] == [True, True, True, False, False]
        np.testing.assert_allclose(sk.spokes[4].foot_m, 0.024 * np.array([math.cos(3.0), math.sin(3.0), 0]))

    def test_bends_rotate_the_next_segment(self):
        spokes = [spoke(0.0)] + [spoke(-2.0 + i, built=False) for i in range(4)]
        d = design(
            [[segment(yaw_bend_rad=0.2), segment(pitch_bend_rad=0.25, hinge_axis="normal")]], spokes=spokes
        )
        s0, s1 = build_skeleton(d).segments
        np.testing.assert_allclose(s0.joint_m, [0.08, 0, 0], atol=1e-12)
        np.testing.assert_allclose(s0.T_world_segment[:3, 0], [math.cos(0.2), math.sin(0.2), 0], atol=1e-12)
        np.testing.assert_allclose(s1.joint_m, [0.08 + 0.04 * math.cos(0.2), 0.04 * math.sin(0.2), 0])
        # Pitch turns toward the face (+z for a horizontal spoke).
        x1 = s1.T_world_segment[:3, 0]
        np.testing.assert_allclose(
            x1, [math.cos(0.2) * math.cos(0.25), math.sin(0.2) * math.cos(0.25), math.sin(0.25)], atol=1e-12
        )
        # Joint 0 lateral: the spoke's side axis; joint 1 normal: segment 0's depth axis.
        np.testing.assert_allclose(s0.hinge_axis_world, [0, 1, 0], atol=1e-12)
        np.testing.assert_allclose(s1.hinge_axis_world, [0, 0, 1], atol=1e-12)


class TestChannels:
    @pytest.fixture(scope="class")
    @classmethod
    def compiled(cls):
        return compile_design(three_chains())

    def test_valid(self, compiled):
        assert compiled.valid and compiled.reasons == []

    def test_labels_and_channels(self, compiled):
        ch0, ch1, lab = compiled.channels[0], compiled.channels[1], compiled.labels
        assert compiled.channels.dtype == np.float32 and compiled.channels.shape == (2, 128, 128, 128)
        assert lab.dtype == np.int16
        assert set(np.unique(ch0)) == {-1.0, 1.0}
        assert np.all((ch0 == 1.0) == (lab == 1))
        assert np.all(ch1[lab <= 1] == -1.0)
        expected = {"a0_s0": 0.0, "a1_s0": 0.0, "a1_s1": 1.0, **{f"a2_s{k}": k / 4 for k in range(5)}}
        for p in compiled.parts[1:]:
            values = ch1[lab == p.part_id]
            assert values.size > 0, p.name
            assert np.all(values == np.float32(expected[p.name])), p.name
        assert sorted(np.unique(ch1[lab > 1]).tolist()) == [0.0, 0.25, 0.5, 0.75, 1.0]

    def test_graph(self, compiled):
        g = compiled.graph
        assert len(g.positions_m) == 1 + 8
        assert g.features.shape == (9, 6)
        want = [[0, 1], [0, 2], [2, 3], [0, 4], [4, 5], [5, 6], [6, 7], [7, 8]]
        np.testing.assert_array_equal(g.edges, want)
        d = np.array([math.cos(AZ3[2]), math.sin(AZ3[2]), 0.0])
        for k in range(5):  # straight chain: joints 4 cm apart along the spoke direction
            np.testing.assert_allclose(g.positions_m[4 + k], (0.08 + 0.04 * k) * d, atol=1e-12)
            np.testing.assert_allclose(g.axes[4 + k], [-d[1], d[0], 0.0], atol=1e-12)
        np.testing.assert_allclose(g.axes[0], [0, 0, 1])
        dd = g.to_dict()
        assert dd["nodes"][0]["kind"] == "root" and dd["nodes"][3]["segment"] == 1
        assert dd["nodes"][3]["appendage"] == 1

    def test_report(self, compiled):
        r = compiled.report().to_dict()
        assert r["topology"] == [5, 2, 1] and r["n_joints"] == 8 and r["n_appendages"] == 3
        assert r["appendage_length_m"] == pytest.approx(0.32)
        assert r["volume_m3"] == pytest.approx(np.count_nonzero(compiled.labels) * (0.64 / 128) ** 3)
        assert r["resolution"] == 128 and r["compile_ms"] > 0 and r["valid"] is True
        # The 5-segment chain reaches 0.08 + 0.2 m plus its end cap (1 cm).
        far = max(abs(v) for v in np.asarray(r["extent_m"]).ravel())
        assert 0.28 < far < 0.30

    @pytest.mark.parametrize("res", [32, 64])
    def test_lower_resolutions(self, res):
        cd = compile_design(three_chains(), resolution=res)
        assert cd.channels.shape == (2, res, res, res) and cd.valid
        assert set(np.unique(cd.labels)) <= set(range(10))


class TestValidity:
    def test_out_of_grid(self):
        spokes = [spoke(0.0)] + [spoke(-2.0 + i, built=False) for i in range(4)]
        cd = compile_design(design([[segment(length_m=0.06)] * 25], spokes=spokes))
        assert [r.code for r in cd.reasons] == ["outside_grid"]
        # 0.08 m spoke + k * 6 cm: segment 4 ends at 0.38 m > 0.32 m half-side.
        assert cd.reasons[0].parts[0] == "a0_s3" and not cd.geometric_valid

    def test_overlap(self):
        spokes = [spoke(0.5), spoke(0.5)] + [spoke(-2.0 + i, built=False) for i in range(3)]
        cd = compile_design(design([[segment()] * 2, [segment()] * 3], spokes=spokes))
        assert [r.code for r in cd.reasons] == ["appendage_overlap"]
        assert cd.reasons[0].message == "appendages 0 and 1 overlap"
        assert not cd.geometric_valid

    def test_curled_chain_hits_itself_and_the_root(self):
        d = design([[segment(pitch_bend_rad=0.26, length_m=0.03, width_m=0.03, depth_m=0.03)] * 24])
        cd = compile_design(d)
        codes = {r.code for r in cd.reasons}
        assert codes == {"self_intersection", "appendage_root_intersection"}
        assert cd.geometric_valid and not cd.valid

    def test_touching_neighbours_are_not_self_intersection(self):
        # A straight chain's consecutive knuckles overlap by construction.
        assert compile_design(design([[segment()] * 5])).valid


class TestMeshes:
    def test_part_meshes_are_watertight_with_the_voxel_volume(self):
        cd = compile_design(three_chains())
        pitch = 0.002
        for part in cd.parts:
            mesh = part_mesh(part, pitch_m=pitch)
            assert mesh.is_watertight and mesh.volume > 0, part.name
            b = part.bounds_m
            shape = tuple(np.ceil((b[1] - b[0]) / pitch).astype(int) + 5)
            n_inside = np.count_nonzero(part.evaluate_lattice(b[0] - 2 * pitch, pitch, shape) < 0)
            assert mesh.volume == pytest.approx(n_inside * pitch**3, rel=0.06), part.name

    def test_evaluate_matches_lattice(self):
        part = compile_design(three_chains()).parts[0]
        origin, pitch, shape = np.array([-0.1, -0.1, -0.02]), 0.01, (20, 20, 4)
        lat = part.evaluate_lattice(origin, pitch, shape)
        idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
        pts = origin + pitch * idx
        full = part.evaluate(pts)
        # Same sign everywhere; same value near the surface, where culling changes nothing.
        np.testing.assert_array_equal(full < 0, lat.reshape(-1) < 0)
        near = np.abs(full) < 0.004
        assert near.sum() > 50
        np.testing.assert_allclose(full[near], lat.reshape(-1)[near], atol=1e-5)


def test_grid_geometry():
    g = GridSpec(128)
    assert g.pitch_m == pytest.approx(GRID_SIDE_M / 128) == pytest.approx(0.005)
    np.testing.assert_allclose(
        g.centres_m(np.array([[0, 0, 0], [127, 127, 127]])), [[-0.3175] * 3, [0.3175] * 3]
    )
    np.testing.assert_array_equal(g.index_of(np.array([[0.0, -0.32, 0.3199]])), [[64, 0, 127]])
    with pytest.raises(ValueError, match="resolution must be in"):
        GridSpec(4)


def test_sampled_designs_compile_with_consistent_reports():
    for d in sample_designs(30, seed=11):
        cd = compile_design(d, resolution=64)
        assert cd.valid == (cd.reasons == [])
        assert len(cd.graph.positions_m) == 1 + d.n_joints
        assert cd.report().topology == d.topology
