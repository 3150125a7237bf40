"""Shared fixtures of the genome-model tests: a tiny dataset and a tiny trained run."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.genome import build_dataset, get_config, train


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory) -> Path:
    """64 training, 16 test and 20 topology-set designs at 16³ (compiled at 32³)."""
    root = tmp_path_factory.mktemp("genome-data")
    cfg = get_config("tiny")
    build_dataset(
        root,
        n_train=cfg.data.n_train,
        n_test=16,
        n_topology_per_count=4,
        resolution=cfg.data.resolution,
        oversample=cfg.data.oversample,
        shard_size=cfg.data.shard_size,
        workers=1,
        progress=False,
    )
    return root


@pytest.fixture(scope="session")
def tiny_run(tiny_data, tmp_path_factory) -> Path:
    """A finished 6-step run of the ``tiny`` profile."""
    out = tmp_path_factory.mktemp("genome-run")
    train(get_config("tiny"), out, data_root=tiny_data, progress=False)
    return out
