"""The genome walk with a real (tiny, untrained) model behind the service."""

from __future__ import annotations

import numpy as np
import pytest

from backend.genome import slerp, slerp4
from backend.service import DesignService, ServiceConfig
from frontend.studio import Explorer
from tests.api.tiny_model import tiny_genome_model


@pytest.fixture(scope="module")
def service():
    service = DesignService(ServiceConfig(resolution=32), genome=tiny_genome_model())
    yield service
    service.close()


@pytest.fixture
def explorer(service):
    return Explorer(service, np.random.default_rng(5))


def test_the_walk_goes_from_a_to_b_on_the_sphere(explorer):
    a, b = explorer.corner("A"), explorer.corner("B")
    np.testing.assert_allclose(np.linalg.norm(explorer.state.corners, axis=1), 1.0)
    np.testing.assert_allclose(explorer.z, a, atol=1e-12)
    explorer.set_t(1.0)
    np.testing.assert_allclose(explorer.z, b, atol=1e-12)
    explorer.set_t(0.374)
    assert explorer.state.t == 0.37
    np.testing.assert_allclose(explorer.z, slerp(a, b, 0.37), atol=1e-12)


def test_the_pad_spans_the_four_corners(explorer):
    c = explorer.state.corners
    for (u, v), k in {(0, 0): 0, (1, 0): 1, (0, 1): 2, (1, 1): 3}.items():
        explorer.set_pad(u, v)
        np.testing.assert_allclose(explorer.z, c[k], atol=1e-12)
    explorer.set_pad(0.52, 0.26)
    assert (explorer.state.u, explorer.state.v) == (0.5, 0.25)
    np.testing.assert_allclose(explorer.z, slerp4(c, 0.5, 0.25), atol=1e-12)


def test_track_is_what_the_sliders_reach_nearest_first(explorer):
    explorer.set_t(0.3)
    track = explorer.track()
    assert len(track) == 101
    np.testing.assert_array_equal(track[0], explorer.z)  # bit-identical: one cache key
    explorer.set_t(0.31)
    assert any(np.array_equal(z, explorer.z) for z in track[1:3])
    explorer.set_pad(0.0, 0.0)
    pad = explorer.track(limit=10)
    assert len(pad) == 10
    np.testing.assert_array_equal(pad[0], explorer.z)


def test_nudge_and_back_restore_exactly(explorer):
    explorer.set_t(0.4)
    before_z, before_state = explorer.z.copy(), explorer.state
    explorer.nudge(0.25)
    assert np.arccos(np.clip(explorer.z @ before_z, -1, 1)) == pytest.approx(0.25, abs=1e-9)
    assert explorer.state.t == 0.0  # the nudged genome is corner A, on show
    explorer.nudge(-0.1, dim=7)
    explorer.randomise("B")
    assert len(explorer.history) == 3
    assert explorer.back() and explorer.back() and explorer.back()
    assert explorer.state is before_state
    np.testing.assert_array_equal(explorer.z, before_z)
    assert not explorer.back()


def test_start_from_a_design_genome(explorer, service):
    g = service.gallery()[0]
    z = service.encode(g.design)
    explorer.start_from(z)
    np.testing.assert_allclose(explorer.z, z / np.linalg.norm(z), atol=1e-12)
    d = service.decode(explorer.z)
    assert d.n_appendages >= 1 and service.view(d).report.geometric_valid


def test_neighbours_are_the_nearby_slider_positions_as_cache_keys(explorer):
    explorer.set_t(0.02)
    near = explorer.neighbours(reach=3)
    assert [w for w, _ in near] == ["t = 0.01", "t = 0.03", "t = 0.00", "t = 0.04", "t = 0.05"]
    a, b = explorer.corner("A"), explorer.corner("B")
    np.testing.assert_array_equal(near[1][1], explorer.service.slerp(a, b, 0.03))
    explorer.set_t(0.03)
    np.testing.assert_array_equal(explorer.z, near[1][1])  # the same key the slider makes
    assert explorer.where() == "t = 0.03"
    explorer.set_pad(1.0, 0.5)
    words = [w for w, _ in explorer.neighbours(reach=1)]
    # One step away (u = 1.05 snaps back onto the current position and is left out).
    assert set(words[:3]) == {"u = 1.00, v = 0.45", "u = 1.00, v = 0.55", "u = 0.95, v = 0.50"}
    assert len(words) == len(set(words)) == 5
    assert explorer.where() == "u = 1.00, v = 0.50"
