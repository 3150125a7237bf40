"""The grammar automaton: masks for hand-built prefixes and its properties."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.design import MAX_SEGMENTS, sample_design
from backend.genome import (
    ACTIVATION_POSITIONS,
    BOS,
    EOS,
    EXTEND,
    MAX_LEN,
    NEW_APPENDAGE,
    PAD,
    POSITION_BINS,
    SEGMENTS_START,
    VALUE_OFFSET,
    VOCAB_SIZE,
    GrammarBatch,
    GrammarError,
    accepts,
    allowed_next,
    design_to_tokens,
    designs_to_tokens,
    sample_sequences,
    tokens_to_design,
)

SEGMENT_VALUES = [VALUE_OFFSET] * 12
"""A segment's 12 value tokens, every parameter at bin 0 (legal for all)."""


def _root(active: list[int]) -> list[int]:
    """BOS and 39 root tokens, bin 0 everywhere except the given active spokes."""
    t = [BOS] + [VALUE_OFFSET] * 39
    for i in active:
        t[ACTIVATION_POSITIONS[i]] = VALUE_OFFSET + 1
    return t


def _body(counts: list[int]) -> list[int]:
    out: list[int] = []
    for n in counts:
        for k in range(n):
            out += [NEW_APPENDAGE if k == 0 else EXTEND] + SEGMENT_VALUES
    return out


def _legal(prefix: list[int]) -> set[int]:
    return set(np.flatnonzero(allowed_next(prefix)).tolist())


def test_value_positions_admit_exactly_their_bins():
    assert _legal([BOS]) == set(range(5, 5 + 12))  # hub aspect: 12 bins
    prefix = [BOS] + [VALUE_OFFSET] * 4
    assert _legal(prefix) == set(range(5, 5 + 128))  # spoke 0 azimuth
    assert _legal(prefix + [VALUE_OFFSET]) == {5, 6}  # activation
    full = _root([0]) + [NEW_APPENDAGE]
    assert _legal(full) == set(range(5, 5 + 32))  # yaw
    assert _legal(full + [5]) == {5, 6}  # hinge axis


def test_fifth_activation_forced_when_none_active():
    prefix = _root([])[: ACTIVATION_POSITIONS[-1]]
    assert _legal(prefix) == {VALUE_OFFSET + 1}
    prefix = _root([2])[: ACTIVATION_POSITIONS[-1]]
    assert _legal(prefix) == {VALUE_OFFSET, VALUE_OFFSET + 1}


def test_control_rules_by_hand():
    # After the root the first control must start an appendage.
    assert _legal(_root([0, 3])) == {NEW_APPENDAGE}
    # Two active spokes, one appendage of one segment: extend or start the second, no end.
    assert _legal(_root([0, 3]) + _body([1])) == {NEW_APPENDAGE, EXTEND}
    # Both started: extend or end, never a third appendage.
    assert _legal(_root([0, 3]) + _body([1, 2])) == {EXTEND, EOS}
    # One active spoke: never a second appendage.
    assert _legal(_root([4]) + _body([3])) == {EXTEND, EOS}


def test_segment_budget_and_feasibility():
    # 25 segments: only EOS.
    assert _legal(_root([1]) + _body([25])) == {EOS}
    # 5 active, the first appendage has 21 segments: 4 still to start need 4 segments, so
    # extending would leave no room (21 + 1 + 4 > 25).
    assert _legal(_root([0, 1, 2, 3, 4]) + _body([21])) == {NEW_APPENDAGE}
    assert _legal(_root([0, 1, 2, 3, 4]) + _body([20])) == {NEW_APPENDAGE, EXTEND}
    assert _legal(_root([0, 1, 2, 3, 4]) + _body([21, 1, 1, 1, 1])) == {EOS}
    assert _legal(_root([0, 1, 2, 3, 4]) + _body([20, 1, 1, 1, 1])) == {EXTEND, EOS}


def test_finished_rows_admit_only_pad():
    seq = _root([0]) + _body([1]) + [EOS]
    assert _legal(seq) == {PAD}
    g = GrammarBatch(2)
    other = _root([0, 1]) + _body([1, 1]) + [EOS]
    for a, b in zip(seq + [PAD] * (len(other) - len(seq)), other, strict=True):
        if a == BOS:
            continue
        g.step(np.array([a, b]))
    assert g.finished and g.lengths.tolist() == [len(seq), len(other)]
    assert [d.topology for d in g.designs()] == [(1,), (1, 1)]


def test_illegal_tokens_raise_with_row_and_position():
    g = GrammarBatch(2)
    with pytest.raises(GrammarError, match=r"row 1, position 1: token 17 is not allowed"):
        g.step(np.array([5, 17]))
    with pytest.raises(GrammarError, match="expected 2 integers"):
        g.step(np.array([5]))
    with pytest.raises(GrammarError, match="expected 2 integers"):
        g.step(np.array([5.0, 6.0]))
    with pytest.raises(GrammarError, match="token -1 is not allowed"):
        g.step(np.array([5, -1]))
    with pytest.raises(GrammarError, match="token 999 is not allowed"):
        g.step(np.array([999, 5]))
    with pytest.raises(ValueError, match="batch_size"):
        GrammarBatch(0)
    with pytest.raises(GrammarError, match="position 0"):
        allowed_next([5])
    with pytest.raises(GrammarError, match="position 40"):
        allowed_next(_root([0]) + [EXTEND])
    with pytest.raises(GrammarError, match="have not ended"):
        g.designs()


def test_non_strict_step_ends_offending_rows():
    g = GrammarBatch(3)
    ok = g.step(np.array([5, 200, 6]), strict=False)
    assert ok.tolist() == [True, False, True]
    assert g.done.tolist() == [False, True, False]
    assert g.allowed()[1].tolist() == [t == PAD for t in range(VOCAB_SIZE)]


def test_accepts_rejects_broken_sequences():
    good = design_to_tokens(sample_design(np.random.default_rng(0), segment_counts=[2, 1]))
    truncated = good[:-1]
    early = good.copy()
    early[SEGMENTS_START + 13] = EOS  # after the first segment, one appendage short
    trailing = np.concatenate([good, [PAD, 9]])
    out_of_range = good.copy()
    out_of_range[1] = VALUE_OFFSET + 12  # aspect has 12 bins
    no_bos = good.copy()
    no_bos[0] = PAD
    rows = [good, truncated, early, trailing, out_of_range, no_bos]
    padded = np.stack([np.pad(r, (0, MAX_LEN + 2 - len(r))) for r in rows])
    assert accepts(padded).tolist() == [True, False, False, False, False, False]
    assert accepts(good).tolist() == [True]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_sampled_sequences_decode_to_valid_designs(seed):
    seqs = sample_sequences(16, seed=seed)
    assert seqs.shape == (16, MAX_LEN) and seqs[:, 0].tolist() == [BOS] * 16
    assert accepts(seqs).all()
    for row in seqs:
        d = tokens_to_design(row)  # raises on anything Design validation rejects
        assert 1 <= d.n_appendages <= 5 and d.n_joints <= MAX_SEGMENTS
        assert d.n_appendages == int((row[list(ACTIVATION_POSITIONS)] == VALUE_OFFSET + 1).sum())
        np.testing.assert_array_equal(np.pad(design_to_tokens(d), (0, MAX_LEN - 41 - 13 * d.n_joints)), row)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_tokens_of_sampled_designs_are_accepted(seed):
    rng = np.random.default_rng(seed)
    ds = [sample_design(rng) for _ in range(8)]
    assert accepts(designs_to_tokens(ds)).all()


@pytest.mark.parametrize("counts", [[25], [1], [1, 1, 1, 1, 1], [5, 5, 5, 5, 5], [21, 1, 1, 1, 1], [24, 1]])
def test_special_topologies_are_accepted(counts):
    d = sample_design(np.random.default_rng(len(counts)), segment_counts=counts)
    assert accepts(design_to_tokens(d)).all()


def test_all_inactive_design_is_accepted():
    d = sample_design(np.random.default_rng(5), segment_counts=[3])
    spokes = tuple(replace(s, activation=-0.5 + 0.1 * i) for i, s in enumerate(d.spokes))
    d2 = replace(d, spokes=spokes)
    assert d2.built_spokes == (4,)
    assert d2.n_appendages == 1
    assert accepts(design_to_tokens(d2)).all()


def test_sampling_covers_every_rule_and_is_reproducible():
    seqs = sample_sequences(512, seed=11, batch_size=128)
    np.testing.assert_array_equal(seqs, sample_sequences(512, seed=11, batch_size=128))
    ds = [tokens_to_design(r) for r in seqs]
    assert {d.n_appendages for d in ds} == {1, 2, 3, 4, 5}
    # Uniform choice at each activation: 1/2 each, so the share of 5-bin-0-first-four rows
    # (forced fifth) is 1/16: check the forced rule really applied there.
    forced = (seqs[:, list(ACTIVATION_POSITIONS[:4])] == VALUE_OFFSET).all(axis=1)
    assert forced.sum() > 10 and (seqs[forced, ACTIVATION_POSITIONS[4]] == VALUE_OFFSET + 1).all()
    # Every value token within its parameter's bins.
    vals = seqs[:, 1:SEGMENTS_START] - VALUE_OFFSET
    assert (vals >= 0).all() and (vals < POSITION_BINS[1:SEGMENTS_START]).all()


def test_sampling_reaches_the_segment_limit():
    # Drive a batch to 25 segments: extend whenever allowed.
    g = GrammarBatch(4)
    rng = np.random.default_rng(0)
    while not g.finished:
        m = g.allowed()
        pick = np.where(m[:, EXTEND], EXTEND, np.where(m[:, NEW_APPENDAGE], NEW_APPENDAGE, -1))
        keys = np.where(m, rng.random(m.shape), -1.0).argmax(axis=1)
        g.step(np.where(pick >= 0, pick, keys))
    ds = g.designs()
    assert all(d.n_joints == MAX_SEGMENTS for d in ds)
    assert all(len(r) == MAX_LEN for r in [design_to_tokens(d) for d in ds])


def _walk(g: GrammarBatch, rng: np.random.Generator) -> None:
    """Uniform choices among the allowed tokens until every row ends."""
    while not g.finished:
        m = g.allowed()
        g.step(np.where(m, rng.random(m.shape), -1.0).argmax(axis=1))


PLANS = np.array(
    [[1, 0, 0, 0, 0], [3, 2, 0, 0, 0], [5, 5, 5, 5, 5], [25, 0, 0, 0, 0], [4, 3, 3, 1, 1], [2, 2, 2, 0, 0]]
)


@pytest.mark.parametrize("seed", range(3))
def test_a_topology_plan_fixes_the_decoded_topology(seed):
    g = GrammarBatch(len(PLANS), topology=PLANS)
    _walk(g, np.random.default_rng(seed))
    got = [d.topology for d in g.designs()]
    assert got == [tuple(int(n) for n in row if n) for row in PLANS]
    assert g.planned.all()
    # The planned spokes are the first ones: canonical order.
    active = g.tokens[:, list(ACTIVATION_POSITIONS)] - VALUE_OFFSET
    assert active.tolist() == [[1] * int((row > 0).sum()) + [0] * int((row == 0).sum()) for row in PLANS]


def test_with_geometry_a_row_keeps_its_plan_or_drops_it_and_stays_legal():
    plans = np.repeat(PLANS, 4, axis=0)
    g = GrammarBatch(len(plans), geometric=True, topology=plans)
    _walk(g, np.random.default_rng(0))
    got = [d.topology for d in g.designs()]
    want = [tuple(int(n) for n in row if n) for row in plans]
    kept = np.array([a == b for a, b in zip(got, want, strict=True)])
    assert (kept | ~g.planned).all()
    assert g.planned.sum() >= len(plans) // 2
    assert accepts(g.tokens, geometric=True).all()


@pytest.mark.parametrize(
    "plan",
    [[0, 0, 0, 0, 0], [1, 2, 0, 0, 0], [20, 6, 0, 0, 0], [3, -1, 0, 0, 0], [1, 0, 1, 0, 0]],
)
def test_bad_topology_plans_are_refused(plan):
    with pytest.raises(ValueError, match="topology plan row 0"):
        GrammarBatch(1, topology=np.array([plan]))
    with pytest.raises(ValueError, match=r"expected \(2, 5\)"):
        GrammarBatch(2, topology=np.array([plan]))
