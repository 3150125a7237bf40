"""Design rules, validation and the JSON round trip."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.design import Design, DesignError, sample_design, sample_designs
from tests.factories import design, hub, segment, spoke


class TestBuiltSpokes:
    def test_built_iff_activation_positive(self):
        spokes = [spoke(0.1 * i, built=False) for i in range(5)]
        spokes[1] = spoke(0.1, activation=1e-9)
        spokes[3] = spoke(0.3, activation=0.7)
        d = design([[segment()], [segment()]], spokes=spokes)
        assert d.built_spokes == (1, 3)

    def test_zero_activation_is_not_built(self):
        spokes = [spoke(0.1 * i, activation=-0.2) for i in range(5)]
        spokes[2] = spoke(0.2, activation=0.0)
        spokes[4] = spoke(0.4, activation=0.3)
        assert design([[segment()]], spokes=spokes).built_spokes == (4,)

    def test_none_active_builds_the_largest(self):
        acts = [-0.9, -0.1, -0.5, -0.05, -0.7]
        spokes = [spoke(0.1 * i, activation=a) for i, a in enumerate(acts)]
        assert design([[segment()]], spokes=spokes).built_spokes == (3,)

    def test_none_active_tie_builds_the_lowest_index(self):
        spokes = [spoke(0.1 * i, activation=-0.5) for i in range(5)]
        assert design([[segment()]], spokes=spokes).built_spokes == (0,)

    def test_appendage_count_must_match_built_spokes(self):
        with pytest.raises(DesignError, match="2 spoke\\(s\\) are built .* got 3"):
            design(
                [[segment()], [segment()], [segment()]],
                spokes=[spoke(0.0), spoke(1.0)] + [spoke(-2.0 + i, built=False) for i in range(3)],
            )


def test_web_reach_is_the_smaller_of_the_two():
    spokes = [spoke(0.0, web_reach=0.9), spoke(1.0, web_reach=0.75)] + [
        spoke(-2.0 + i, built=False) for i in range(3)
    ]
    d = design([[segment()], [segment()]], spokes=spokes)
    assert d.web_reach(0, 1) == d.web_reach(1, 0) == 0.75


def test_topology_is_sorted_descending_and_counts():
    d = design([[segment()] * 2, [segment()] * 3, [segment()]])
    assert d.topology == (3, 2, 1)
    assert d.n_joints == 6 and d.n_appendages == 3
    assert d.appendage_length_m == pytest.approx(6 * 0.04)


class TestLimits:
    def test_25_segments_is_allowed(self):
        assert design([[segment()] * 25]).n_joints == 25

    def test_26_segments_is_rejected(self):
        with pytest.raises(DesignError, match="26 segments in all, at most 25"):
            design([[segment()] * 13, [segment()] * 13])

    def test_empty_appendage_is_rejected(self):
        with pytest.raises(DesignError, match=r"appendages\[1\].segments: an appendage needs"):
            design([[segment()], []])

    @pytest.mark.parametrize(
        ("field", "value", "match"),
        [
            ("width_m", 0.05, r"segment.width_m = 0.05 is out of range \[0.01, 0.04\]"),
            ("taper", float("nan"), "segment.taper: must be finite"),
            ("length_m", float("inf"), "segment.length_m: must be finite"),
            ("hinge_axis", "diagonal", "segment.hinge_axis: expected one of"),
            ("gain", "1.0", "segment.gain: expected a number, got str"),
            ("lobe", True, "segment.lobe: expected a number, got bool"),
        ],
    )
    def test_bad_segment_values_name_the_field(self, field, value, match):
        with pytest.raises(DesignError, match=match):
            segment(**{field: value})


class TestJson:
    def test_round_trip_is_exact(self):
        import numpy as np

        for seed in range(20):
            d = sample_design(np.random.default_rng(seed))
            text = d.to_json()
            back = Design.from_json(text)
            assert back == d
            assert back.to_json() == text

    def _doc(self):
        return json.loads(design([[segment(), segment()], [segment()]]).to_json())

    @pytest.mark.parametrize(
        ("mutate", "match"),
        [
            (
                lambda d: d["appendages"][1]["segments"][0].update(width_m=1.0),
                r"^appendages\[1\].segments\[0\].width_m = 1 is out of range",
            ),
            (
                lambda d: d["spokes"][3].update(elevation=float("nan")),
                r"^spokes\[3\].elevation: must be finite",
            ),
            (lambda d: d["hub"].pop("infill"), r"^hub: missing field\(s\) \['infill'\]"),
            (lambda d: d["hub"].update(colour=1), r"^hub: unknown field\(s\) \['colour'\]"),
            (lambda d: d["spokes"].pop(), r"^spokes: expected 5 spokes, got 4"),
            (lambda d: d.update(appendages={}), r"^appendages: expected a list"),
            (lambda d: d.update(format="other/2"), r"^format: expected"),
            (
                lambda d: d["appendages"][0]["segments"].extend([d["appendages"][0]["segments"][0]] * 24),
                r"^appendages: 27 segments in all, at most 25",
            ),
        ],
    )
    def test_invalid_documents_name_the_field(self, mutate, match):
        doc = self._doc()
        mutate(doc)
        with pytest.raises(DesignError, match=match):
            Design.from_json(json.dumps(doc))

    def test_broken_json(self):
        with pytest.raises(DesignError, match="does not parse"):
            Design.from_json('{"hub": ')
        with pytest.raises(DesignError, match="expected a JSON object, got list"):
            Design.from_json("[1, 2]")
        with pytest.raises(DesignError, match="bytes, at most"):
            Design.from_json(" " * 300_000)


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda c: st.lists(c, max_size=6) | st.dictionaries(st.text(max_size=12), c, max_size=6),
    max_leaves=40,
)


@settings(max_examples=300, deadline=None)
@given(_json)
def test_arbitrary_json_gives_design_error_never_a_crash(doc):
    with pytest.raises(DesignError):
        Design.from_dict(doc)


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_fuzzed_valid_document_fields(data):
    """Replacing one field of a valid design by an arbitrary value never crashes."""
    doc = json.loads(design([[segment()], [segment(), segment()]]).to_json())
    where = data.draw(st.sampled_from(["hub", "spoke", "segment"]))
    target = (
        doc["hub"]
        if where == "hub"
        else (
            doc["spokes"][data.draw(st.integers(0, 4))]
            if where == "spoke"
            else doc["appendages"][1]["segments"][data.draw(st.integers(0, 1))]
        )
    )
    key = data.draw(st.sampled_from(sorted(target)))
    target[key] = data.draw(_json)
    try:
        d = Design.from_dict(doc)
    except DesignError:
        return
    assert isinstance(d, Design)


def test_hub_validation():
    with pytest.raises(DesignError, match=r"hub.aspect = 3.5 is out of range \[0.8, 3\]"):
        hub(aspect=3.5)
    assert math.isclose(hub(aspect=3.0).aspect, 3.0)


def test_canonical_order_keeps_the_body_and_puts_the_longest_appendage_first():
    from backend.compiler import compile_design

    for d in sample_designs(12, seed=31):
        c = d.canonical()
        assert c.topology == d.topology and c.n_joints == d.n_joints
        counts = [len(chain) for chain in c.appendages]
        assert counts == sorted(counts, reverse=True)
        assert c.built_spokes == tuple(range(c.n_appendages))
        assert c.canonical() == c  # one order per body
        assert sorted(s.azimuth_rad for s in c.spokes) == sorted(s.azimuth_rad for s in d.spokes)
        a, b = compile_design(d, resolution=64), compile_design(c, resolution=64)
        # Voxel for voxel the same body: occupancy, root, and each segment's voxels (segment
        # labels are numbered in appendage order, so compare them as a set of masks).
        np.testing.assert_array_equal(a.labels > 0, b.labels > 0)
        np.testing.assert_array_equal(a.labels == 1, b.labels == 1)
        masks_a = {(a.labels == v).tobytes() for v in np.unique(a.labels) if v >= 2}
        masks_b = {(b.labels == v).tobytes() for v in np.unique(b.labels) if v >= 2}
        assert masks_a == masks_b
        assert a.geometric_valid == b.geometric_valid
