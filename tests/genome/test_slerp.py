"""Slerp on S³¹, the four-corner pad, random genomes and genome validation."""

from __future__ import annotations

import numpy as np
import pytest

from backend.genome import check_genomes, random_genome, slerp, slerp4


@pytest.fixture
def pair():
    rng = np.random.default_rng(0)
    return random_genome(rng), random_genome(rng)


def test_slerp_endpoints_unit_norm_and_constant_speed(pair):
    a, b = pair
    np.testing.assert_allclose(slerp(a, b, 0.0), a, atol=1e-12)
    np.testing.assert_allclose(slerp(a, b, 1.0), b, atol=1e-12)
    t = np.linspace(0, 1, 11)
    path = slerp(a, b, t)
    assert path.shape == (11, 32)
    np.testing.assert_allclose(np.linalg.norm(path, axis=1), 1.0, atol=1e-12)
    # Equal steps of t are equal angles: arccos(a·p(t)) = t * arccos(a·b).
    omega = np.arccos(a @ b)
    np.testing.assert_allclose(np.arccos(np.clip(path @ a, -1, 1)), t * omega, atol=1e-9)
    # The path stays in the plane of a and b.
    basis = np.linalg.qr(np.stack([a, b], 1))[0]
    np.testing.assert_allclose(basis @ (basis.T @ path.T), path.T, atol=1e-12)


def test_slerp_normalises_inputs_and_handles_degenerate_pairs(pair):
    a, b = pair
    np.testing.assert_allclose(slerp(3 * a, 0.2 * b, 0.5), slerp(a, b, 0.5), atol=1e-12)
    np.testing.assert_allclose(slerp(a, a, 0.3), a, atol=1e-12)
    mid = slerp(a, -a, 0.5)
    assert abs(mid @ a) < 1e-12 and np.linalg.norm(mid) == pytest.approx(1.0)
    np.testing.assert_allclose(slerp(a, -a, 1.0), -a, atol=1e-12)


def test_slerp4_corners_and_edges():
    c = random_genome(np.random.default_rng(1), 4)
    for (u, v), k in zip([(0, 0), (1, 0), (0, 1), (1, 1)], range(4), strict=True):
        np.testing.assert_allclose(slerp4(c, u, v), c[k], atol=1e-12)
    # Edges v = 0 and v = 1 are the great-circle arcs between their corners.
    np.testing.assert_allclose(slerp4(c, 0.3, 0.0), slerp(c[0], c[1], 0.3), atol=1e-12)
    np.testing.assert_allclose(slerp4(c, 0.3, 1.0), slerp(c[2], c[3], 0.3), atol=1e-12)
    uu, vv = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 4))
    grid = slerp4(c, uu, vv)
    assert grid.shape == (4, 5, 32)
    np.testing.assert_allclose(np.linalg.norm(grid, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        grid[2, 3], slerp(slerp(c[0], c[1], 0.75), slerp(c[2], c[3], 0.75), 2 / 3), atol=1e-12
    )


def test_random_genome_is_uniform_on_the_sphere():
    z = random_genome(np.random.default_rng(2), 20000)
    np.testing.assert_allclose(np.linalg.norm(z, axis=1), 1.0, atol=1e-12)
    # Uniform on S^31: mean ~0, second moment of each coordinate 1/32.
    assert np.abs(z.mean(0)).max() < 0.01
    np.testing.assert_allclose((z**2).mean(0), 1 / 32, atol=0.003)
    assert random_genome(np.random.default_rng(3)).shape == (32,)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.zeros(31), "must have 32 numbers, got 31"),
        (np.full(32, np.nan), "NaN or infinite"),
        (np.zeros(32), "zero vector"),
        ("abc", "list of 32 numbers"),
    ],
)
def test_bad_genomes_raise_clear_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        check_genomes(bad)
    if not isinstance(bad, str):
        with pytest.raises(ValueError, match=match):
            slerp(bad, np.ones(32), 0.5)
