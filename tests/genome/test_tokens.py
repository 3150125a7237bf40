"""Token layout, tokenizer round trip and decoding errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.design import (
    HINGE_AXES,
    HUB_PARAMS,
    SEGMENT_PARAMS,
    SPOKE_PARAMS,
    Design,
    DesignError,
    sample_design,
    sample_designs,
)
from backend.genome import (
    ACTIVATION_POSITIONS,
    BOS,
    EOS,
    EXTEND,
    MAX_LEN,
    NEW_APPENDAGE,
    PAD,
    POSITION_BINS,
    POSITION_IS_CONTROL,
    POSITION_PARAM_INDEX,
    POSITION_SPECS,
    VALUE_OFFSET,
    VOCAB_SIZE,
    TokenError,
    design_to_tokens,
    designs_to_tokens,
    pad_batch,
    tokens_to_design,
)
from tests.factories import design, segment, spoke


def test_vocabulary_and_length_constants():
    assert (PAD, BOS, EOS, NEW_APPENDAGE, EXTEND, VALUE_OFFSET) == (0, 1, 2, 3, 4, 5)
    assert VOCAB_SIZE == 133
    assert MAX_LEN == 1 + 39 + 25 * 13 + 1 == 366
    assert ACTIVATION_POSITIONS == (6, 13, 20, 27, 34)


def test_position_metadata_by_hand():
    # BOS, hub aspect (12 bins), spoke 0 azimuth (128), activation (2), first control.
    assert POSITION_BINS[0] == 0 and POSITION_SPECS[0] is None
    assert POSITION_BINS[1] == 12 and POSITION_SPECS[1].name == "aspect"
    assert POSITION_BINS[5] == 128 and POSITION_SPECS[5].name == "azimuth_rad"
    assert POSITION_BINS[6] == 2 and POSITION_SPECS[6].name == "activation"
    assert POSITION_SPECS[39].name == "web_reach" and POSITION_PARAM_INDEX[39] == 38
    assert POSITION_IS_CONTROL[40] and POSITION_BINS[40] == 0 and POSITION_SPECS[40] is None
    assert POSITION_SPECS[41].name == "yaw_bend_rad" and POSITION_BINS[41] == 32
    assert POSITION_SPECS[42].name == "hinge_axis" and POSITION_BINS[42] == 2
    assert POSITION_SPECS[52].name == "twist_rad" and POSITION_PARAM_INDEX[52] == 11
    controls = np.flatnonzero(POSITION_IS_CONTROL)
    assert controls.tolist() == [40 + 13 * k for k in range(26)]
    assert controls[-1] == MAX_LEN - 1
    assert POSITION_BINS.max() == 128 and not POSITION_BINS.flags.writeable


def test_hand_worked_tokens():
    """Factory design: one appendage of two segments on spoke 0 (azimuth -4π/5)."""
    d = design([[segment(), segment(length_m=0.05, hinge_axis="normal")]])
    t = design_to_tokens(d)
    assert t.dtype == np.int64 and t.shape == (41 + 2 * 13,)
    assert t[0] == BOS and t[-1] == EOS
    # Hub: aspect 1.0 → floor(0.2/2.2·12) = 1; ring 0.8 → floor(0.6·12) = 7; infill 2.5 → 4.
    assert (t[1], t[2], t[4]) == (5 + 1, 5 + 7, 5 + 4)
    # Spoke 0: azimuth -4π/5 → floor(0.1·128) = 12; built → 1; elevation 0 → 32;
    # radius 0.015 → 2; length 0.08 → 16; web radius 0.8 → floor(2.67) = 2; reach 0.8 → 2.
    assert t[5:12].tolist() == [5 + 12, 5 + 1, 5 + 32, 5 + 2, 5 + 16, 5 + 2, 5 + 2]
    # Unbuilt spokes 1..4: activation bin 0.
    assert [t[p] for p in ACTIVATION_POSITIONS] == [6, 5, 5, 5, 5]
    # Segment 0: yaw 0 → 16, lateral → 0, pitch 0 → 16, length 0.04 → floor(10.67) = 10,
    # asym/gain/lobe at their lows → 0, phase 0 → 8, width 0.02 → 4, depth 0.02 → 8,
    # taper 1.0 → floor(7.71) = 7, twist 0 → 4.
    assert t[40] == NEW_APPENDAGE
    assert (t[41:53] - 5).tolist() == [16, 0, 16, 10, 0, 0, 0, 8, 4, 8, 7, 4]
    # Segment 1: EXTEND, hinge normal → 1, length 0.05 → floor(21.33) = 21.
    assert t[53] == EXTEND and t[55] == 5 + 1 and t[57] == 5 + 21


def test_decoding_takes_bin_centres():
    d = design([[segment()]])
    back = tokens_to_design(design_to_tokens(d))
    # Azimuth bin 12 of 128 over [-π, π]: centre -π + 12.5·2π/128.
    assert back.spokes[0].azimuth_rad == pytest.approx(-math.pi + 12.5 * 2 * math.pi / 128, abs=1e-12)
    assert back.spokes[0].activation == 0.5 and back.spokes[1].activation == -0.5
    assert back.appendages[0][0].length_m == pytest.approx(0.03 + 10.5 * 0.03 / 32, abs=1e-12)
    assert back.appendages[0][0].asymmetry == pytest.approx(0.125)
    assert back.appendages[0][0].hinge_axis == "lateral"


def test_all_inactive_spokes_tokenize_with_one_active():
    spokes = [spoke(-3.0 + i, built=False, activation=-0.9 + 0.1 * i) for i in range(5)]
    spokes[2] = spoke(-1.0, built=False, activation=-0.05)  # the largest: built
    d = design([[segment()]], spokes=spokes)
    assert d.built_spokes == (2,)
    t = design_to_tokens(d)
    assert [t[p] - 5 for p in ACTIVATION_POSITIONS] == [0, 0, 1, 0, 0]
    back = tokens_to_design(t)
    assert back.built_spokes == (2,) and back.topology == (1,)


def test_zero_activation_is_not_built():
    # activation 0.0 falls in the upper bin by bin_of, but a spoke at 0 is not built.
    spokes = [spoke(-3.0 + i, built=i == 0) for i in range(5)]
    spokes[1] = spoke(-2.0, built=False, activation=0.0)
    d = design([[segment()]], spokes=spokes)
    assert d.built_spokes == (0,)
    assert design_to_tokens(d)[ACTIVATION_POSITIONS[1]] == VALUE_OFFSET


def _check_round_trip(d: Design) -> None:
    t = design_to_tokens(d)
    back = tokens_to_design(t)
    assert back.topology == d.topology and back.built_spokes == d.built_spokes
    assert [len(c) for c in back.appendages] == [len(c) for c in d.appendages]
    for spec in HUB_PARAMS:
        assert abs(getattr(back.hub, spec.name) - getattr(d.hub, spec.name)) <= spec.bin_width / 2 + 1e-12
    for s0, s1 in zip(d.spokes, back.spokes, strict=True):
        for spec in SPOKE_PARAMS:
            if spec.kind != "binary":
                assert abs(getattr(s1, spec.name) - getattr(s0, spec.name)) <= spec.bin_width / 2 + 1e-12
    for c0, c1 in zip(d.appendages, back.appendages, strict=True):
        for g0, g1 in zip(c0, c1, strict=True):
            for spec in SEGMENT_PARAMS:
                a, b = getattr(g0, spec.name), getattr(g1, spec.name)
                if spec.kind == "categorical":
                    assert a == b and a in HINGE_AXES
                else:
                    assert abs(a - b) <= spec.bin_width / 2 + 1e-12
    # Decoding lands on bin centres, so re-tokenizing is exact.
    np.testing.assert_array_equal(design_to_tokens(back), t)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_round_trip_sampled_designs(seed):
    _check_round_trip(sample_design(np.random.default_rng(seed)))


@pytest.mark.parametrize("counts", [[25], [1], [1, 1, 1, 1, 1], [5, 5, 5, 5, 5], [21, 1, 1, 1, 1], [12, 13]])
def test_round_trip_special_topologies(counts):
    d = sample_design(np.random.default_rng(sum(counts)), segment_counts=counts)
    t = design_to_tokens(d)
    assert len(t) == 41 + 13 * sum(counts)
    assert (t[POSITION_IS_CONTROL[: len(t)]] != EOS).sum() == sum(counts)
    _check_round_trip(d)


def test_batch_helpers_pad():
    ds = [sample_design(np.random.default_rng(s), segment_counts=c) for s, c in ((0, [1]), (1, [25]))]
    b = designs_to_tokens(ds)
    assert b.shape == (2, MAX_LEN) and b.dtype == np.int64
    assert (b[0, 54:] == PAD).all() and b[0, 53] == EOS and b[1, -1] == EOS
    assert pad_batch([design_to_tokens(ds[0])]).shape == (1, 54)
    with pytest.raises(ValueError, match="longer than length 54"):
        pad_batch([design_to_tokens(ds[1])], length=54)
    for row, d in zip(b, ds, strict=True):
        assert tokens_to_design(row).topology == d.topology


def _good() -> np.ndarray:
    return design_to_tokens(design([[segment(), segment()], [segment()]]))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t[1:], "position 0: expected BOS"),
        (lambda t: t[:30], "position 30: sequence ends inside the root"),
        (lambda t: _set(t, 1, 5 + 12), "position 1: token 17 is not a bin of aspect"),
        (lambda t: _set(t, 6, 5 + 2), "position 6: token 7 is not a bin of activation"),
        (lambda t: _set(t, 40, EXTEND), "position 40: EXTEND before any NEW_APPENDAGE"),
        (lambda t: _set(t, 53, NEW_APPENDAGE), "NEW_APPENDAGE would start appendage 3"),
        (lambda t: _set(t, 66, EOS), "position 66: EOS after 1 appendage"),
        (lambda t: _set(t, 40, 9), "position 40: expected a control token"),
        (lambda t: t[:-1], "sequence ends without EOS"),
        (lambda t: t[:-5], "sequence ends inside a segment"),
        (lambda t: np.concatenate([t, [PAD, 7]]), "only PAD may follow EOS"),
        (lambda t: _set(t, 42, 5 + 2), "position 42: token 7 is not a bin of hinge_axis"),
    ],
)
def test_invalid_sequences_name_the_position(edit, message):
    with pytest.raises(TokenError, match=message):
        tokens_to_design(edit(_good()))


def _set(t: np.ndarray, i: int, v: int) -> np.ndarray:
    t = t.copy()
    t[i] = v
    return t


def test_no_active_spoke_and_bad_input_types():
    t = design_to_tokens(design([[segment()]]))
    t[ACTIVATION_POSITIONS[0]] = VALUE_OFFSET
    with pytest.raises(TokenError, match="position 34: no spoke is active"):
        tokens_to_design(t)
    with pytest.raises(TokenError, match="1-D integer"):
        tokens_to_design(np.zeros((2, 3), dtype=np.int64))
    with pytest.raises(TokenError, match="1-D integer"):
        tokens_to_design(np.array([1.0, 2.0]))
    with pytest.raises(TokenError, match="position 0"):
        tokens_to_design([])
    assert issubclass(TokenError, DesignError)


def test_over_25_segments_rejected():
    d = sample_design(np.random.default_rng(3), segment_counts=[25])
    t = design_to_tokens(d)
    extra = np.concatenate([t[:-1], t[53:66], [EOS]])
    extra[-14] = EXTEND
    with pytest.raises(TokenError, match=r"position 365: expected EOS after 25 segments"):
        tokens_to_design(extra)


def test_tokens_use_param_spec_bins_exactly():
    """Every value token is ``ParamSpec.bin_of`` of the field, edges of the ranges included."""
    for d in [*sample_designs(30, seed=9), _extreme("low"), _extreme("high")]:
        t = design_to_tokens(d)
        expect = [int(s.bin_of(getattr(d.hub, s.name))) for s in HUB_PARAMS]
        for sp in d.spokes:
            expect += [int(s.bin_of(getattr(sp, s.name))) for s in SPOKE_PARAMS if s.kind != "binary"]
        got = [int(t[1 + i]) - VALUE_OFFSET for i in range(4)]
        got += [
            int(t[5 + 7 * i + j]) - VALUE_OFFSET
            for i in range(5)
            for j in range(7)
            if SPOKE_PARAMS[j].kind != "binary"
        ]
        assert got == expect
        for k, seg in enumerate(s for c in d.appendages for s in c):
            row = t[41 + 13 * k : 53 + 13 * k] - VALUE_OFFSET
            want = [
                HINGE_AXES.index(seg.hinge_axis)
                if s.kind == "categorical"
                else int(s.bin_of(getattr(seg, s.name)))
                for s in SEGMENT_PARAMS
            ]
            assert row.tolist() == want


def _extreme(end: str) -> Design:
    """Every continuous segment field at the low (or high) end of its range."""
    pick = (lambda s: s.low) if end == "low" else (lambda s: s.high)
    seg = segment(**{s.name: pick(s) for s in SEGMENT_PARAMS if s.kind == "continuous"})
    d = design([[seg, seg], [seg]])
    t = design_to_tokens(d)
    # Lows land in bin 0, highs in the last bin (the range is inclusive at both ends).
    conts = [j for j, s in enumerate(SEGMENT_PARAMS) if s.kind == "continuous"]
    want = [0 if end == "low" else SEGMENT_PARAMS[j].bins - 1 for j in conts]
    assert [int(t[54 + j]) - VALUE_OFFSET for j in conts] == want
    return d
