import numpy as np
import pytest

from backend.compiler import compile_design, part_mesh
from backend.service import DesignService, ServiceConfig
from tests.factories import design, segment


@pytest.fixture(scope="module")
def service():
    return DesignService(ServiceConfig(resolution=64, view_pitch_m=0.006, cache_size=2, compile_cache_size=2))


def test_compile_matches_the_compiler_and_is_memoised(service):
    d = design([[segment(), segment()], [segment()]])
    cd = service.compile(d)
    ref = compile_design(d, resolution=64)
    np.testing.assert_array_equal(cd.labels, ref.labels)
    assert cd.report().topology == (2, 1)
    assert service.compile(d) is cd


def test_view_parts_are_the_compiler_meshes_at_the_display_pitch(service):
    d = design([[segment(), segment(length_m=0.06)]])
    parts = service.view_parts(d)
    assert [p.name for p in parts] == ["root", "a0_s0", "a0_s1"]
    assert [(p.appendage, p.segment, p.count) for p in parts] == [(-1, -1, 0), (0, 0, 2), (0, 1, 2)]
    ref = part_mesh(service.compile(d).parts[2], pitch_m=0.006)
    np.testing.assert_allclose(parts[2].vertices, ref.vertices, atol=1e-6)
    np.testing.assert_array_equal(parts[2].faces, ref.faces)
    assert parts[2].vertices.dtype == np.float32 and parts[2].faces.dtype == np.uint32
    # The 6 cm segment reaches 6 cm past its joint (plus its rounded end).
    extent = parts[2].vertices.max(axis=0) - parts[2].vertices.min(axis=0)
    assert 0.055 < extent.max() < 0.09
    assert service.view_parts(d) is parts


def test_cache_evicts_the_least_recently_used(service):
    a, b, c = (design([[segment(length_m=x)]]) for x in (0.03, 0.04, 0.05))
    ca = service.compile(a)
    cb = service.compile(b)
    assert service.compile(a) is ca  # a is now the most recent
    service.compile(c)  # evicts b, the least recent
    assert service.compile(a) is ca
    assert service.compile(b) is not cb


def test_a_genome_is_checked_once_at_the_edge(monkeypatch):
    import backend.service._service as engine
    from backend.service import unit_genome

    calls = []
    real = engine.check_genome
    monkeypatch.setattr(engine, "check_genome", lambda z, **kw: calls.append(1) or real(z, **kw))

    class Model:
        def decode(self, z, **_):
            return [design([[segment()]]) for _ in z]

        def encode(self, designs):
            raise NotImplementedError

    svc = DesignService(ServiceConfig(resolution=32, prefetch=False), genome=Model())
    z = unit_genome([3.0] + [0.0] * 31)  # the edge: one check
    assert len(calls) == 1 and not z.flags.writeable and z[0] == 1.0
    d = svc.decode(z)
    assert svc.cached_decode(z) is d and svc.decode(z) is d
    assert unit_genome(z) is z
    assert len(calls) == 1  # the engine trusts a checked genome: no second check
    # A genome that only looks checked (read-only, but off the sphere) is checked again.
    off = np.full(32, 0.5)
    off.setflags(write=False)
    assert np.linalg.norm(unit_genome(off)) == pytest.approx(1.0) and len(calls) == 2
