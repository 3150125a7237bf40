"""The sampler follows the paper's procedure and is reproducible."""

import numpy as np
import pytest

from backend.design import APPENDAGE_COUNT_RATIO, SEGMENT_PARAMS, sample_design, sample_designs
from backend.design._sampler import sample_segment_counts


def test_same_seed_same_designs():
    a = [d.to_json() for d in sample_designs(50, seed=7)]
    b = [d.to_json() for d in sample_designs(50, seed=7)]
    c = [d.to_json() for d in sample_designs(50, seed=8)]
    assert a == b
    assert a != c


def test_appendage_ratio_and_joint_rules_on_10k():
    designs = list(sample_designs(10_000, seed=0))
    counts = np.bincount([d.n_appendages for d in designs], minlength=6)[1:]
    expected = np.asarray(APPENDAGE_COUNT_RATIO) / sum(APPENDAGE_COUNT_RATIO)
    # Binomial standard error at n = 10k is ≤ 0.005; allow 4 of them.
    np.testing.assert_allclose(counts / 10_000, expected, atol=0.02)
    for d in designs:
        assert len(d.built_spokes) == d.n_appendages
        assert all(len(c) >= 1 for c in d.appendages)
        assert d.n_appendages <= d.n_joints <= 25
    # Total joints uniform over [n_app, 25] within each appendage count.
    five = np.array([d.n_joints for d in designs if d.n_appendages == 5])
    assert five.min() == 5 and five.max() == 25
    assert abs(five.mean() - 15.0) < 0.4


def test_parameters_uniform_in_range():
    designs = list(sample_designs(2000, seed=1))
    widths = np.array([s.width_m for d in designs for c in d.appendages for s in c])
    spec = SEGMENT_PARAMS[8]
    assert widths.min() >= spec.low and widths.max() <= spec.high
    assert abs(widths.mean() - (spec.low + spec.high) / 2) < 0.001
    axes = [s.hinge_axis for d in designs for c in d.appendages for s in c]
    assert abs(axes.count("lateral") / len(axes) - 0.5) < 0.03


def test_segment_counts_are_a_composition():
    rng = np.random.default_rng(3)
    for _ in range(500):
        n_app = int(rng.integers(1, 6))
        counts = sample_segment_counts(rng, n_app)
        assert len(counts) == n_app and min(counts) >= 1 and sum(counts) <= 25
    assert sample_segment_counts(rng, 3, 3) == [1, 1, 1]
    assert sample_segment_counts(rng, 1, 25) == [25]


def test_fixed_topology_and_filter_with_acceptance_stats():
    rng = np.random.default_rng(0)
    d = sample_design(rng, segment_counts=[3, 1, 2])
    assert [len(c) for c in d.appendages] == [3, 1, 2]
    from backend.design import SampleStats

    stats = SampleStats()
    kept = list(sample_designs(20, seed=2, accept=lambda d: d.n_appendages == 5, stats=stats))
    assert len(kept) == 20 and all(d.n_appendages == 5 for d in kept)
    assert stats.accepted == 20 and stats.drawn > 20
    assert stats.acceptance_rate == pytest.approx(20 / stats.drawn)


def test_filter_that_rejects_everything_stops():
    with pytest.raises(RuntimeError, match="only 0 of 3 designs accepted after 300 draws"):
        list(sample_designs(3, seed=0, accept=lambda d: False))
