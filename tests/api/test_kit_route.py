"""``POST /api/designs/kit``: the same bytes as ``morpho kit``, and rejections as 422."""

from __future__ import annotations

import io
import zipfile

import pytest
from fastapi.testclient import TestClient

from app.cli import main
from backend.api import DesignService, ServiceConfig, create_app, load_build_kit, load_gallery
from tests.factories import design, segment


@pytest.fixture(scope="module")
def kit_client():
    build_kit, detail = load_build_kit()
    assert build_kit is not None, detail
    return TestClient(create_app(DesignService(ServiceConfig(resolution=64), build_kit=build_kit)))


def test_kit_zip_is_byte_identical_to_the_cli(kit_client, tmp_path):
    g = next(g for g in load_gallery() if g.id == "a1-0")  # buildable, one joint: quick
    r = kit_client.post("/api/designs/kit", json={"design": g.design.to_dict()})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"] == "application/zip"
    assert r.headers["content-disposition"] == 'attachment; filename="kit.zip"'
    path = tmp_path / "d.json"
    path.write_text(g.design.to_json())
    out = tmp_path / "kit.zip"
    assert main(["kit", str(path), "--out", str(out), "--quiet"]) == 0
    assert r.content == out.read_bytes()
    with zipfile.ZipFile(io.BytesIO(r.content)) as zf:
        assert zf.testzip() is None and "robot.urdf" in zf.namelist()


def test_a_design_the_fabrication_stage_rejects_is_422_with_its_reasons(kit_client):
    # Valid geometry, but 1 cm segments cannot hold a 20 × 34 × 26 mm servo.
    thin = design([[segment(width_m=0.01, depth_m=0.01), segment(width_m=0.01, depth_m=0.01)]])
    r = kit_client.post("/api/designs/kit", json={"design": thin.to_dict()})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail.startswith("the design cannot be built: ")
    assert "a0_s" in detail and any(
        c in detail for c in ("servo_not_enclosed", "hardware_clash", "not_backed")
    )
    # An invalid design is rejected by the compiler's reasons, named.
    far = design([[segment(length_m=0.06) for _ in range(8)]])
    r = kit_client.post("/api/designs/kit", json={"design": far.to_dict()})
    assert r.status_code == 422 and "outside_grid" in r.json()["detail"]
