"""Shared fixtures of the evolution tests: a tiny genome model file, a failing objective."""

from __future__ import annotations

from pathlib import Path

import pytest

from backend.evolution import Objective, get_objective, register_objective
from backend.evolution._fitness import Outcome


@pytest.fixture(scope="session")
def tiny_model_file(tmp_path_factory) -> Path:
    """The ``tiny`` test genome model (random weights, seed 0) as a model file."""
    from backend.genome._checkpoint import MODEL_FORMAT, save_atomic
    from tests.api.tiny_model import tiny_genome_model

    model = tiny_genome_model(0)
    path = tmp_path_factory.mktemp("model") / "tiny.pt"
    save_atomic(
        {"format": MODEL_FORMAT, "config": model.config.to_dict(), "model": model.net.state_dict()}, path
    )
    return path


def _flaky(design, tier, seed, params) -> Outcome:
    """Raises for designs with an odd number of joints, else reach."""
    if design.n_joints % 2:
        raise RuntimeError(f"simulated crash on a {design.n_joints}-joint body")
    return Outcome(design.appendage_length_m, "ok", 1.0)


@pytest.fixture(scope="session")
def flaky_objective() -> str:
    """An objective that raises on some designs (registered once in this process)."""
    try:
        return get_objective("test-flaky/screen").key
    except ValueError:
        obj = Objective("test-flaky", "screen", "test objective that raises on odd joint counts", 0.0, _flaky)
        register_objective(obj)
        return obj.key


def _length(design, tier, seed, params) -> Outcome:
    """Total appendage length, no fit check: an objective cheap enough for loop tests."""
    return Outcome(design.appendage_length_m, "ok", 1.0)


@pytest.fixture(scope="session")
def cheap_objective() -> str:
    """A registered objective that costs microseconds (in-process executors only)."""
    try:
        return get_objective("test-length/screen").key
    except ValueError:
        obj = Objective("test-length", "screen", "test objective: total appendage length", 0.0, _length)
        register_objective(obj)
        return obj.key


@pytest.fixture(scope="session")
def euclidean_model_file(tmp_path_factory) -> Path:
    """A ``tiny`` model without the sphere (``latent="euclidean"``, random weights, seed 0)."""
    import torch

    from backend.genome import get_config
    from backend.genome._checkpoint import MODEL_FORMAT, save_atomic
    from backend.genome._net import GenomeNet

    torch.manual_seed(0)
    cfg = get_config("tiny").replace(train={"latent": "euclidean"})
    path = tmp_path_factory.mktemp("model") / "tiny-euclidean.pt"
    save_atomic({"format": MODEL_FORMAT, "config": cfg.to_dict(), "model": GenomeNet(cfg).state_dict()}, path)
    return path
