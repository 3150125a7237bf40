"""The genome sphere: checks, projection, slerp, the four-corner pad, nudges, random genomes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.genome import (
    LATENT_DIM,
    check_genome,
    check_genomes,
    nudge,
    project_to_sphere,
    random_genome,
    slerp,
    slerp4,
)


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
        (["1.0"] * 32, "list of 32 numbers"),
        ([None] * 32, "list of 32 numbers"),
        ([1j] * 32, "list of 32 numbers"),
        (np.zeros((2, 2, 32)), "must have 32 numbers"),
        (np.full(32, np.inf), "NaN or infinite"),
    ],
)
def test_bad_genomes_raise_clear_errors(bad, match):
    with pytest.raises(ValueError, match=match):
        check_genomes(bad)
    for fn in (check_genome, project_to_sphere):
        with pytest.raises(ValueError, match=match):
            fn(bad)
    if not isinstance(bad, str):
        with pytest.raises(ValueError, match=match):
            slerp(bad, np.ones(32), 0.5)


@pytest.mark.parametrize(
    ("z", "expected"),
    [
        # Each would overflow (inf) or underflow (0) in a plain sqrt(sum(z**2)).
        ([1e154] * 32, np.full(32, 32**-0.5)),
        ([1.7e308] * 32, np.full(32, 32**-0.5)),
        ([-1.7e308] * 16 + [1.7e308] * 16, np.r_[-np.ones(16), np.ones(16)] * 32**-0.5),
        ([1e-160] * 32, np.full(32, 32**-0.5)),
        ([5e-324] + [0.0] * 31, np.eye(32)[0]),
        ([1e300] + [0.1] * 31, np.eye(32)[0]),
    ],
)
def test_extreme_magnitudes_project_without_overflow(z, expected):
    np.testing.assert_allclose(check_genome(z), expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(project_to_sphere(np.array([z, z])), [expected, expected], atol=1e-15)
    np.testing.assert_array_equal(check_genomes(z), [z])  # checked, not rescaled
    path = slerp(z, np.eye(32)[1], np.linspace(0, 1, 5))
    np.testing.assert_allclose(path[0], expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(path, axis=1), 1.0, atol=1e-12)


def test_check_genome_wants_exactly_one():
    with pytest.raises(ValueError, match="one genome"):
        check_genome(np.ones((2, 32)))
    assert project_to_sphere(np.ones((3, 32))).shape == (3, 32)
    assert project_to_sphere(np.ones(32)).shape == (32,)


def test_nudge_moves_exactly_the_angle_along_the_tangent(pair):
    a, b = pair
    out = nudge(a, b, 0.1)
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-12)
    assert np.arccos(np.clip(out @ a, -1, 1)) == pytest.approx(0.1, abs=1e-9)
    # Toward b: it is the point on the a -> b great circle 0.1 rad from a.
    omega = np.arccos(a @ b)
    np.testing.assert_allclose(out, slerp(a, b, 0.1 / omega), atol=1e-12)
    # Scale of either input does not matter; a negative angle goes the other way.
    np.testing.assert_allclose(nudge(1e300 * a, 1e-300 * b, 0.1), out, atol=1e-12)
    np.testing.assert_allclose(nudge(a, b, -0.1), nudge(a, -b, 0.1), atol=1e-12)
    with pytest.raises(ValueError, match="parallel"):
        nudge(a, -3 * a, 0.1)
    with pytest.raises(ValueError, match="zero vector"):
        nudge(a, np.zeros(32), 0.1)
    with pytest.raises(ValueError, match="finite"):
        nudge(a, b, float("nan"))


_floats = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True, width=64)


@settings(max_examples=300, deadline=None)
@given(st.lists(_floats, min_size=0, max_size=40))
def test_fuzz_any_float_list_is_a_unit_genome_or_one_clear_error(z):
    a = np.asarray(z, dtype=np.float64)
    ok = a.shape == (LATENT_DIM,) and np.isfinite(a).all() and (a != 0).any()
    if not ok:
        with pytest.raises(ValueError, match="32 numbers|NaN or infinite|zero vector"):
            check_genome(z)
        return
    u = check_genome(z)
    assert np.isfinite(u).all()
    assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-12)
    # Same direction: every entry keeps its sign, and ratios between the entries hold.
    assert (np.sign(u) == np.sign(a)).all()
    k = int(np.argmax(np.abs(a)))
    np.testing.assert_allclose(u / u[k], a / a[k], rtol=1e-12, atol=1e-300)


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.floats(-1e308, 1e308, allow_subnormal=True), min_size=32, max_size=32),
    st.lists(st.floats(-1e308, 1e308, allow_subnormal=True), min_size=32, max_size=32),
    st.floats(0.0, 1.0),
)
def test_fuzz_slerp_and_nudge_stay_on_the_sphere(a, b, t):
    if not (np.any(a) and np.any(b)):
        return
    p = slerp(a, b, t)
    assert np.isfinite(p).all() and np.linalg.norm(p) == pytest.approx(1.0, abs=1e-12)
    u, v = check_genome(a), check_genome(b)
    # The point lies t of the way along the arc (antipodal pairs take a half turn).
    omega = np.arccos(np.clip(u @ v, -1, 1))
    assert np.arccos(np.clip(p @ u, -1, 1)) == pytest.approx(t * omega, abs=1e-6)
    tangent = v - (v @ u) * u
    if np.linalg.norm(tangent) > 1e-6:
        q = nudge(a, b, 0.25)
        assert np.arccos(np.clip(q @ u, -1, 1)) == pytest.approx(0.25, abs=1e-9)
