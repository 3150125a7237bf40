"""The API's edge: extreme but finite genomes, strict types, parse errors, offline docs."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from backend.api import GenomeMsg

HUGE = [
    pytest.param([1e154] * 32, id="1e154"),
    pytest.param([1.7e308] * 32, id="1.7e308"),
    pytest.param([1e300] + [0.1] * 31, id="1e300-then-small"),
    pytest.param([-1.7e308] + [1.7e308] * 31, id="both-signs-at-the-limit"),
]


def _unit(z: list[float]) -> np.ndarray:
    """The expected direction, worked without overflow (scale by the largest entry first)."""
    a = np.asarray(z, dtype=np.float64)
    a = a / np.abs(a).max()
    return a / np.linalg.norm(a)


@pytest.mark.parametrize("z", HUGE)
def test_huge_finite_genomes_decode(genome_client, z):
    r = genome_client.post("/api/genomes/decode", json={"z": z})
    assert r.status_code == 200, r.text
    same = genome_client.post("/api/genomes/decode", json={"z": _unit(z).tolist()}).json()
    assert r.json()["design"] == same["design"]  # the same point of S³¹, so the same design


@pytest.mark.parametrize("z", HUGE)
def test_huge_finite_genomes_slerp(genome_client, z):
    e1 = [0.0, 1.0] + [0.0] * 30
    r = genome_client.post("/api/genomes/slerp", json={"a": z, "b": e1, "t": 0.0})
    assert r.status_code == 200, r.text
    np.testing.assert_allclose(r.json()["z"], _unit(z), atol=1e-12)


def test_a_tiny_genome_is_not_the_zero_vector(genome_client):
    r = genome_client.post("/api/genomes/slerp", json={"a": [1e-160] * 32, "b": [1e-300] * 32, "t": 0.5})
    assert r.status_code == 200, r.text
    np.testing.assert_allclose(r.json()["z"], [32**-0.5] * 32, atol=1e-12)
    assert genome_client.post("/api/genomes/decode", json={"z": [1e-160] * 32}).status_code == 200
    r = genome_client.post("/api/genomes/decode", json={"z": [0.0] * 31 + [5e-324]})
    assert r.status_code == 200  # the smallest subnormal still has a direction


finite = st.floats(allow_nan=False, allow_infinity=False)
anything = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=300, deadline=None)
@given(st.lists(anything, min_size=32, max_size=32))
def test_the_genome_validator_gives_a_unit_vector_or_a_one_line_error(z):
    try:
        msg = GenomeMsg(z=z)
    except ValidationError as exc:
        assert len(exc.errors()) == 1
        text = exc.errors()[0]["msg"]
        assert "\n" not in text and ("NaN or infinite" in text or "zero vector" in text), text
        assert not all(np.isfinite(z)) or not any(z)
        return
    assert all(np.isfinite(z)) and any(z)
    u = np.asarray(msg.z)
    assert np.isfinite(u).all() and abs(np.linalg.norm(u) - 1.0) < 1e-12
    np.testing.assert_allclose(u, _unit(z), atol=1e-12)
    assert not u.flags.writeable  # checked once: the engine passes it on as is


@settings(max_examples=100, deadline=None)
@given(st.lists(finite, min_size=0, max_size=40).filter(lambda z: len(z) != 32))
def test_the_genome_validator_names_a_wrong_length(z):
    with pytest.raises(ValidationError, match=f"z must have 32 numbers, got {len(z)}"):
        GenomeMsg(z=z)


@pytest.mark.parametrize(
    ("path", "body", "field"),
    [
        ("/api/genomes/decode", {"z": [True] + [0.1] * 31}, "z[0]"),
        ("/api/genomes/decode", {"z": ["0.5"] + [0.1] * 31}, "z[0]"),
        ("/api/genomes/decode", {"z": [0.1] * 32, "geometric_masking": "yes"}, "geometric_masking"),
        ("/api/genomes/decode", {"z": [0.1] * 32, "geometric_masking": 1}, "geometric_masking"),
        ("/api/genomes/slerp", {"a": [0.1] * 32, "b": [0.2] * 32, "t": "0.5"}, "t"),
        ("/api/genomes/slerp", {"a": [0.1] * 32, "b": [0.2] * 32, "t": True}, "t"),
        ("/api/designs/compile", {"design": {}, "resolution": "128"}, "resolution"),
        ("/api/designs/compile", {"design": {}, "resolution": 64.5}, "resolution"),
    ],
)
def test_strict_types_at_the_edge(client, path, body, field):
    r = client.post(path, json=body)
    assert r.status_code == 422, r.text
    want = rf"(^|; ){re.escape(field)}: Input should be a valid (number|boolean|integer)"
    assert re.search(want, r.json()["detail"]), r.text


@pytest.mark.parametrize(
    ("body", "detail"),
    [
        (b'{"z": [0.1, "\xff\xfe"]}', "request body is not valid UTF-8 (byte 13)"),
        (b"\x80", "request body is not valid UTF-8 (byte 0)"),
        (b"[" * 100_000 + b"]" * 100_000, "request body is not valid JSON: nested too deeply"),
        (b'{"z": ' + b"[" * 5000 + b"]" * 5000 + b"}", "request body is not valid JSON: nested too deeply"),
    ],
)
def test_parse_errors_are_422(client, body, detail):
    r = client.post("/api/genomes/decode", content=body, headers={"content-type": "application/json"})
    assert (r.status_code, r.json()["detail"]) == (422, detail)


def test_docs_are_served_offline(client):
    page = client.get("/docs")
    assert page.status_code == 200 and "swagger-ui" in page.text
    urls = re.findall(r"""(?:src|href|url)\s*[:=]\s*['"]([^'"]+)['"]""", page.text)
    assert urls and not [u for u in urls if re.match(r"(https?:)?//", u)], urls
    assert not re.search(r"https?://", page.text)
    for u in urls:
        asset = client.get(u)
        assert asset.status_code == 200, u
    js = client.get("/docs/assets/swagger-ui-bundle.js")
    assert js.status_code == 200 and len(js.content) > 500_000
    assert client.get("/redoc").status_code == 404  # ReDoc would need a CDN: not offered
