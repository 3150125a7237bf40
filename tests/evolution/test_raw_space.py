"""The raw-parameter baseline's vector: every vector is a design; designs round-trip."""

from __future__ import annotations

import numpy as np

from backend.design import sample_design
from backend.evolution._raw_space import RAW_DIM, SLOT_SEGMENTS, design_to_vector, vector_to_design


def test_dimension_is_the_stated_layout() -> None:
    assert RAW_DIM == 39 + 5 * (1 + 10 * 12) == 644


def test_a_bin_centred_design_round_trips() -> None:
    rng = np.random.default_rng(3)
    n = 0
    for _ in range(30):
        d = vector_to_design(design_to_vector(sample_design(rng)))  # snapped to bin centres
        if max(d.topology) > SLOT_SEGMENTS:
            continue
        again = vector_to_design(design_to_vector(d))
        assert again == d
        n += 1
    assert n >= 20


def test_any_vector_decodes_to_a_valid_design() -> None:
    rng = np.random.default_rng(0)
    for x in rng.uniform(-0.5, 1.5, (50, RAW_DIM)):
        d = vector_to_design(x)
        assert 1 <= d.n_appendages <= 5 and d.n_joints <= 25
        assert max(d.topology) <= SLOT_SEGMENTS
    ones = vector_to_design(np.ones(RAW_DIM))  # every spoke built, every slot full: trimmed to 25
    assert ones.n_appendages == 5 and ones.n_joints == 25 and ones.topology == (5, 5, 5, 5, 5)
