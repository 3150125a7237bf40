"""GenomeModel: load, encode, decode, bad genomes; the shipped model."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from backend.compiler import compile_design
from backend.design import Design, sample_designs
from backend.genome import SHIPPED_MODEL, GenomeModel, export_model
from backend.genome._model import generate


@pytest.fixture(scope="module")
def model(tiny_run, tmp_path_factory):
    path = export_model(tiny_run / "checkpoint.pt", tmp_path_factory.mktemp("m") / "genome.pt")
    return GenomeModel.load(path)


@pytest.fixture(scope="module")
def designs():
    return list(sample_designs(3, seed=21))


def test_encode_gives_unit_genomes_and_is_deterministic(model, designs):
    z = model.encode(designs)
    assert z.shape == (3, 32) and z.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(z, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(model.encode(designs), z)
    # Batch composition does not change a design's genome (BatchNorm in eval mode).
    np.testing.assert_allclose(model.encode(designs[1:2])[0], z[1], atol=1e-5)
    assert model.encode([]).shape == (0, 32)


def test_decode_returns_designs_and_masking_keeps_them_geometrically_valid(model, designs):
    z = model.encode(designs)
    out = model.decode(z, geometric_masking=True)
    assert len(out) == 3 and all(isinstance(d, Design) for d in out)
    assert all(compile_design(d, resolution=128).geometric_valid for d in out)
    again = model.decode(z, geometric_masking=True)
    assert [d.to_json() for d in again] == [d.to_json() for d in out]
    # A single (32,) genome and a non-unit vector name the same point.
    one = model.decode(3.0 * z[0], geometric_masking=True)
    assert one[0].to_json() == out[0].to_json()
    s1 = model.decode(z, greedy=False, seed=4, geometric_masking=False)
    s2 = model.decode(z, greedy=False, seed=4, geometric_masking=False)
    assert [d.to_json() for d in s1] == [d.to_json() for d in s2]


def test_best_of_keeps_the_candidate_whose_genome_is_nearest(model, designs):
    z = model.encode(designs)
    k = 4
    picked = model.decode(z, geometric_masking=True, best_of=k, seed=3)
    # The candidates by hand: the greedy decode and k - 1 samples drawn with the same seed.
    greedy = model.decode(z, geometric_masking=True)
    samples = model.decode(np.repeat(z, k - 1, axis=0), geometric_masking=True, greedy=False, seed=3)
    for i, d in enumerate(picked):
        cands = [greedy[i]] + samples[i * (k - 1) : (i + 1) * (k - 1)]
        dist = np.linalg.norm(model.encode(cands) - z[i], axis=1)
        assert d.to_json() == cands[int(dist.argmin())].to_json()
        assert compile_design(d, resolution=128).geometric_valid
    # best_of=1 is the plain greedy decode; bad values are refused.
    assert [d.to_json() for d in model.decode(z, best_of=1)] == [d.to_json() for d in greedy]
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match="best_of must be a positive integer"):
            model.decode(z, best_of=bad)


@pytest.mark.parametrize(
    ("z", "match"),
    [
        (np.zeros(31), "32 numbers, got 31"),
        (np.r_[np.ones(31), np.nan], "NaN"),
        (np.zeros(32), "zero vector"),
        (np.ones((2, 3, 32)), "32 numbers"),
    ],
)
def test_decode_rejects_bad_genomes(model, z, match):
    with pytest.raises(ValueError, match=match):
        model.decode(z)


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such genome checkpoint"):
        GenomeModel.load(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="not a genome checkpoint"):
        GenomeModel.load(junk)


def test_shipped_model_loads_without_a_path(designs):
    assert SHIPPED_MODEL.is_file(), f"the shipped model {SHIPPED_MODEL} is missing"
    m = GenomeModel.load()
    assert m.config.profile == "cpu"
    z = m.encode(designs[:1])
    np.testing.assert_allclose(np.linalg.norm(z, axis=1), 1.0, atol=1e-5)
    assert isinstance(m.decode(z)[0], Design)


def test_small_batches_decode_on_one_thread_and_restore_the_setting(model, designs):
    import torch

    z = model.encode(designs)
    old = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        out = model.decode(z[:1])
        assert torch.get_num_threads() == 2
        torch.set_num_threads(1)
        assert model.decode(z[:1])[0].to_json() == out[0].to_json()
    finally:
        torch.set_num_threads(old)


def test_the_topology_head_plans_the_decoded_topology(model):
    z = np.random.default_rng(3).normal(size=(12, 32)).astype(np.float32)
    plan = model.topology_plan(z)
    assert plan.shape == (12, 5) and (plan[:, 0] >= 1).all() and (np.diff(plan, axis=1) <= 0).all()
    out = model.decode(z, geometric_masking=False, plan_topology=True)
    assert [d.topology for d in out] == [tuple(int(n) for n in row if n) for row in plan]
    # By default the decoder's own control tokens decide: plain grammar-masked decoding.
    free = model.decode_tokens(z, geometric_masking=False)
    unit = torch.from_numpy(z / np.linalg.norm(z, axis=1, keepdims=True))
    np.testing.assert_array_equal(free, generate(model.net.decoder, unit, geometric=False))


def test_a_model_without_a_topology_head_has_no_plan(tiny_data, tmp_path):
    from backend.genome import get_config, train

    cfg = get_config("tiny").replace(train={"topology_weight": 0.0, "steps": 1})
    train(cfg, tmp_path / "r", data_root=tiny_data, progress=False)
    m = GenomeModel.load(export_model(tmp_path / "r" / "checkpoint.pt", tmp_path / "g.pt"))
    assert m.net.topology_head is None and m.topology_plan(np.ones((2, 32))) is None
    assert len(m.decode(np.ones((2, 32)), geometric_masking=False)) == 2
