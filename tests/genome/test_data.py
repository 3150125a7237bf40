"""Dataset shards: resumable, growable, and refusing to mix settings."""

from __future__ import annotations

import json

import numpy as np
import pytest

from backend.genome import build_dataset
from backend.genome._data import load_split

SMALL = {"n_test": 2, "n_topology_per_count": 4, "resolution": 8, "oversample": 1, "shard_size": 4}


def _build(root, n_train: int, **kw):
    return build_dataset(root, n_train=n_train, **(SMALL | kw), workers=1, progress=False)


def test_growing_n_train_keeps_the_shards_and_redraws_a_partial_one(tmp_path):
    grown, fresh = tmp_path / "grown", tmp_path / "fresh"
    _build(grown, 6)  # shards 0 (4 designs) and 1 (2 designs: partial)
    first = (grown / "train" / "shard_00000.npz").read_bytes()
    _build(grown, 10)
    _build(fresh, 10)
    assert (grown / "train" / "shard_00000.npz").read_bytes() == first
    assert json.loads((grown / "meta.json").read_text())["n_train"] == 10
    a, b = load_split(grown, "train"), load_split(fresh, "train")
    assert len(a) == len(b) == 10
    # The grown set is exactly the set a fresh build of 10 makes (shard 1 was redrawn at 4).
    assert a.design_json.tobytes() == b.design_json.tobytes()
    np.testing.assert_array_equal(a.vox_label, b.vox_label)


def test_other_settings_are_refused(tmp_path):
    _build(tmp_path, 4)
    with pytest.raises(ValueError, match=r"other settings \(resolution\)"):
        _build(tmp_path, 4, resolution=16)
