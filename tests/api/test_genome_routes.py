"""The genome routes with a real (tiny, untrained) genome model loaded."""

from __future__ import annotations

import numpy as np
import pytest

from backend.genome import random_genome, slerp
from backend.service import unit_genome
from tests.factories import design, segment


def _z(seed: int) -> list[float]:
    return random_genome(np.random.default_rng(seed)).tolist()


def test_decode_returns_the_models_design_and_its_report(genome_client, genome_service):
    z = _z(1)
    r = genome_client.post("/api/genomes/decode", json={"z": z})
    assert r.status_code == 200, r.text
    body = r.json()
    expected = genome_service.genome.decode(np.asarray([z]))[0]
    assert body["design"] == expected.to_dict()
    assert body["report"]["topology"] == list(expected.topology)
    assert body["report"]["n_joints"] == expected.n_joints and body["report"]["resolution"] == 64
    # A genome off the sphere names the same point: it decodes to the same design.
    far = (7.5 * np.asarray(z)).tolist()
    assert genome_client.post("/api/genomes/decode", json={"z": far}).json()["design"] == body["design"]


def test_geometric_masking_keeps_decoded_bodies_in_the_grid(genome_client):
    for seed in range(3):
        body = genome_client.post("/api/genomes/decode", json={"z": _z(seed)}).json()
        assert body["report"]["geometric_valid"] is True, body["report"]["reasons"]


def test_encode_gives_a_unit_genome_that_matches_the_model(genome_client, genome_service):
    d = design([[segment(), segment()], [segment()]])
    r = genome_client.post("/api/genomes/encode", json={"design": d.to_dict()})
    assert r.status_code == 200
    z = np.asarray(r.json()["z"])
    assert z.shape == (32,) and np.linalg.norm(z) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(z, genome_service.genome.encode([d])[0], atol=1e-6)


def test_slerp_stays_on_the_sphere_and_matches_the_genome_stage(genome_client):
    a, b = _z(2), _z(3)
    for t in (0.0, 0.25, 0.5, 1.0):
        r = genome_client.post("/api/genomes/slerp", json={"a": a, "b": b, "t": t})
        assert r.status_code == 200
        z = np.asarray(r.json()["z"])
        assert np.linalg.norm(z) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(z, slerp(np.asarray(a), np.asarray(b), t), atol=1e-12)
    np.testing.assert_allclose(
        genome_client.post("/api/genomes/slerp", json={"a": a, "b": b, "t": 0.0}).json()["z"], a, atol=1e-12
    )
    # Halfway is equally far from both ends, along the great circle.
    mid = np.asarray(genome_client.post("/api/genomes/slerp", json={"a": a, "b": b, "t": 0.5}).json()["z"])
    ang = np.arccos(np.clip(np.asarray(a) @ np.asarray(b), -1, 1))
    assert np.arccos(np.clip(mid @ np.asarray(a), -1, 1)) == pytest.approx(ang / 2, abs=1e-9)


def test_gallery_entries_carry_their_genomes_with_a_model(genome_client, genome_service):
    e = genome_client.get("/api/gallery/a2-0").json()
    assert len(e["z"]) == 32 and np.linalg.norm(e["z"]) == pytest.approx(1.0, abs=1e-6)
    g = next(g for g in genome_service.gallery() if g.id == "a2-0")
    np.testing.assert_allclose(e["z"], genome_service.encode(g.design), atol=1e-9)


def test_service_prefetch_fills_the_decode_and_view_caches(genome_service):
    rng = np.random.default_rng(11)
    zs = np.stack([random_genome(rng) for _ in range(3)])
    assert all(genome_service.cached_decode(z) is None for z in zs)
    genome_service.prefetch(zs)
    assert genome_service.prefetch_idle(120)
    for z in zs:
        d = genome_service.cached_decode(z)
        assert d == genome_service.genome.decode(unit_genome(z)[None])[0]
        assert genome_service.cached_view(d) is not None


def test_cancelling_a_prefetch_only_drops_its_owners_work(genome_service):
    rng = np.random.default_rng(21)
    zs = np.stack([random_genome(rng) for _ in range(40)])
    mine, other = object(), object()
    genome_service.prefetch(zs, owner=mine)
    genome_service.cancel_prefetch(owner=other)  # not the owner: nothing happens
    assert genome_service._prefetch._todo  # still waiting
    genome_service.cancel_prefetch(owner=mine)
    assert genome_service.prefetch_idle(60)
    assert sum(genome_service.cached_decode(z) is not None for z in zs) < len(zs)
