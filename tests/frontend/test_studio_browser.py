"""The studio as a person uses it: headless Chromium against a live studio."""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

from backend.design import Design
from backend.service import DesignService, ServiceConfig, load_build_kit
from frontend.studio import Studio, StudioConfig
from tests.frontend.conftest import wait_until

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def genome_service():
    import torch

    from tests.api.tiny_model import tiny_genome_model

    torch.set_num_threads(1)
    build_kit, _ = load_build_kit()
    service = DesignService(
        ServiceConfig(resolution=64),
        genome=tiny_genome_model(),
        genome_detail="Test genome model: tiny profile, random weights.",
        build_kit=build_kit,
    )
    yield service
    service.close()


@pytest.fixture
def bare_studio():
    s = Studio(StudioConfig(port=0, seed=3), service=DesignService(ServiceConfig(resolution=64)))
    yield s
    s.stop()


@pytest.fixture
def genome_studio(genome_service):
    s = Studio(StudioConfig(port=0, seed=1), service=genome_service)
    yield s
    s.stop()
    genome_service.cancel_prefetch()  # the next test should not share the CPU with this track


def _open(page, studio: Studio, *, admitted: bool = True):
    page.goto(f"http://127.0.0.1:{studio.port}/")
    page.wait_for_selector("canvas", timeout=30_000)
    if not admitted:
        return None
    wait_until(lambda: len(studio.sessions) == 1, what="the tab's session")
    session = next(iter(studio.sessions.values()))
    wait_until(lambda: session.updates >= 1, timeout_s=60, what="the first body")
    page.wait_for_timeout(1500)  # let the renderer draw it
    return session


def _canvas(page) -> np.ndarray:
    from PIL import Image

    png = page.locator("canvas").first.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _changed_share(a: np.ndarray, b: np.ndarray) -> float:
    return float((np.abs(a - b).max(axis=2) > 30).mean())


def _by_label(page, label: str):
    """The element a viser label names (its ``for`` points at it)."""
    sid = page.locator("label", has_text=label).first.get_attribute("for")
    return page.locator(f"[id='{sid}']")


def _slider_thumb(page, label: str):
    return _by_label(page, label).locator("[role=slider]")


def test_next_sample_shows_a_new_body(page, bare_studio):
    session = _open(page, bare_studio)
    first = session.design
    assert session.body.part_names[0] == "root"
    assert "No genome model" in page.content()
    page.get_by_role("tab", name="Inspect").click()
    page.get_by_role("button", name="Pin the body on show").click()  # to compare with the next
    wait_until(lambda: session.pinned.part_names == session.body.part_names, what="the pinned body")
    page.get_by_role("tab", name="Explore").click()
    before = _canvas(page)
    page.get_by_role("button", name="Next sample").click()
    wait_until(lambda: session.updates >= 2, what="the next body")
    assert session.design != first
    assert session.pinned.part_names and session.pinned_what.startswith("Gallery design")  # still beside it
    assert len(session.body.part_names) == 1 + session.design.n_joints
    page.get_by_role("tab", name="Inspect").click()
    page.get_by_text(f"joints {session.design.n_joints}").first.wait_for(timeout=10_000)
    page.get_by_role("tab", name="Explore").click()
    page.wait_for_timeout(1500)
    assert _changed_share(before, _canvas(page)) > 0.005


def test_moving_the_slerp_slider_changes_the_body(page, genome_studio, tmp_path):
    session = _open(page, genome_studio)
    ex, svc = session.explorer, genome_studio.service
    a, b = ex.corner("A"), ex.corner("B")
    np.testing.assert_allclose(session.z, a, atol=1e-12)
    assert svc.decode(b) != session.design, "seed 1 gives corners that decode alike"
    before_design, before_png = session.design, _canvas(page)
    page.screenshot(path=str(tmp_path / "before.png"))
    thumb = _slider_thumb(page, "t (A→B)")
    thumb.focus()
    camera = np.array(session.client.camera.position)
    for _ in range(3):
        thumb.press("ArrowRight")  # a person nudging the slider, three steps
    wait_until(lambda: ex.state.t == 0.03, what="three steps")
    page.wait_for_timeout(500)  # the camera would have turned by now
    np.testing.assert_allclose(session.client.camera.position, camera, atol=1e-9)  # the slider kept its keys
    thumb.press("End")  # then all the way to B
    wait_until(lambda: ex.state.t == 1.0, what="the slider to reach t = 1")
    wait_until(lambda: session.source.endswith("t = 1.00"), timeout_s=60, what="the body at t = 1")
    np.testing.assert_allclose(session.z, b, atol=1e-12)
    assert session.design == svc.decode(b) and session.design != before_design
    page.wait_for_timeout(1500)
    page.screenshot(path=str(tmp_path / "after.png"))
    assert _changed_share(before_png, _canvas(page)) > 0.005
    # The genome panel follows: the copyable text is the genome on show.
    text = page.locator("textarea").first.input_value()  # the only multiline field
    np.testing.assert_allclose(json.loads(text)["z"], b, atol=1e-9)
    # A reload comes back to the same body (the walk is in the page's URL).
    assert "s=" in page.url
    page.reload()
    wait_until(lambda: len(genome_studio.sessions) == 1, what="the reloaded tab")
    again = next(iter(genome_studio.sessions.values()))
    page.get_by_text("Restored from the page address").first.wait_for(timeout=60_000)
    wait_until(lambda: again.source.endswith("t = 1.00"), timeout_s=120, what="the body at t = 1 again")
    np.testing.assert_allclose(again.z, b, atol=1e-12)
    # A pasted genome with huge values is used, and the page says what was done with it.
    page.locator("textarea").first.fill(json.dumps({"z": [1e300] * 16 + [-1e300] * 16}))
    page.wait_for_timeout(300)
    page.get_by_role("button", name="Use genome from text").click()
    page.get_by_text("Genome projected onto the sphere").first.wait_for(timeout=30_000)
    wait_until(lambda: again.z is not None and abs(again.z[0] - 32**-0.5) < 1e-9, what="the pasted genome")
    page.locator("textarea").first.fill('{"z": [1e400]}')
    page.wait_for_timeout(300)
    page.get_by_role("button", name="Use genome from text").click()
    page.get_by_text("Not a genome").first.wait_for(timeout=30_000)


def test_nudge_back_pad_and_open_a_design_file(page, genome_studio, tmp_path):
    session = _open(page, genome_studio)
    ex = session.explorer
    start_z, start_state = session.z.copy(), ex.state
    page.get_by_role("button", name="Nudge").click()
    wait_until(lambda: session.updates >= 2, timeout_s=60, what="the nudged body")
    assert np.arccos(np.clip(session.z @ start_z, -1, 1)) == pytest.approx(0.15, abs=1e-6)
    page.get_by_role("button", name="Back (1)").click()
    wait_until(lambda: session.updates >= 3, timeout_s=60, what="the body after Back")
    assert ex.state is start_state
    np.testing.assert_allclose(session.z, start_z, atol=1e-12)
    # The pad: corner B sits at u = 1, v = 0.
    page.get_by_role("combobox", name="Mode").click()
    page.get_by_role("option", name="pad A B C D").click()
    thumb = _slider_thumb(page, "pad u")
    thumb.focus()
    thumb.press("End")
    wait_until(lambda: ex.state.mode == "pad" and ex.state.u == 1.0, what="the pad at u = 1")
    wait_until(lambda: session.source.endswith("u = 1.00, v = 0.00"), timeout_s=60, what="the pad body")
    np.testing.assert_allclose(session.z, ex.corner("B"), atol=1e-12)
    # A design file from disk becomes the body on show, and its genome corner A.
    g = next(g for g in genome_studio.service.gallery() if g.id == "a2-1")
    path = tmp_path / "my-design.json"
    path.write_text(g.design.to_json(indent=2))
    with page.expect_file_chooser() as fc:
        page.get_by_role("button", name="Open design file").click()
    fc.value.set_files(str(path))
    wait_until(lambda: session.source.startswith("Design file my-design.json"), timeout_s=60, what="the file")
    assert session.design == g.design
    np.testing.assert_allclose(ex.corner("A"), genome_studio.service.encode(g.design), atol=1e-12)
    # Corner A is the design itself, not its decode: step away and back to A.
    page.get_by_role("combobox", name="Mode").click()
    page.get_by_role("option", name="slerp A→B").click()
    thumb = _slider_thumb(page, "t (A→B)")
    thumb.focus()
    thumb.press("ArrowRight")
    wait_until(lambda: session.source.endswith("t = 0.01"), timeout_s=60, what="the step away from A")
    thumb.press("Home")
    wait_until(lambda: session.source.startswith("The opened design itself"), timeout_s=60, what="A again")
    assert session.design == g.design
    # A broken file is refused with its reason, and the body stays.
    bad = tmp_path / "broken.json"
    bad.write_text('{"hub": 1}')
    with page.expect_file_chooser() as fc:
        page.get_by_role("button", name="Open design file").click()
    fc.value.set_files(str(bad))
    page.get_by_text("Not a valid design").wait_for(timeout=10_000)
    assert session.design == g.design


def test_download_kit_and_design(page, genome_studio, tmp_path):
    from tests.fabrication._designs import arm_design, segment

    # A design the fabrication stage builds (its own tests' two-joint arm), opened as a file.
    arm = arm_design([segment(), segment(hinge_axis="normal")])
    path = tmp_path / "arm.json"
    path.write_text(arm.to_json(indent=2))
    session = _open(page, genome_studio)
    with page.expect_file_chooser() as fc:
        page.get_by_role("button", name="Open design file").click()
    fc.value.set_files(str(path))
    wait_until(lambda: session.source.startswith("Design file arm.json"), timeout_s=60, what="the arm")
    design = session.design
    page.get_by_role("tab", name="Kit").click()
    with page.expect_download(timeout=180_000) as dl:
        page.get_by_role("button", name="Download kit (.zip)").click()
    data = Path(dl.value.path()).read_bytes()
    assert dl.value.suggested_filename == "kit.zip"
    kit = genome_studio.service.kit(design)
    assert data == kit.to_zip_bytes()  # the same bytes as `morpho kit`
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        assert zf.testzip() is None
        names = set(zf.namelist())
        assert {"robot.urdf", "robot.xml", "bom.csv", "parts/root.stl", "design.json"} <= names
        assert Design.from_json(zf.read("design.json")) == design
        with tempfile.TemporaryDirectory() as d:
            zf.extractall(d)
            import mujoco

            m = mujoco.MjModel.from_xml_path(str(Path(d) / "robot.xml"))
            assert m.njnt >= design.n_joints
    page.get_by_text("Kit ready").first.wait_for(timeout=10_000)
    page.get_by_text("Total").first.wait_for(timeout=10_000)  # the BOM table
    with page.expect_download(timeout=30_000) as dl:
        page.get_by_role("button", name="Download design (.json)").click()
    assert Design.from_json(Path(dl.value.path()).read_bytes()) == design


def test_the_studio_asks_for_its_token(page):
    s = Studio(StudioConfig(port=0, token="open-sesame"), service=DesignService(ServiceConfig(resolution=64)))
    try:
        _open(page, s, admitted=False)
        page.get_by_text("this studio needs its access token").wait_for(timeout=30_000)
        assert s.sessions == {}
        field = page.locator(
            "xpath=//label[normalize-space()='Access token']/../../following-sibling::div[1]//input"
        )
        assert field.get_attribute("type") == "password"
        field.fill("guess")
        page.wait_for_timeout(300)  # the value syncs to the server as it is typed
        page.get_by_role("button", name="Enter").click()
        page.get_by_text("Wrong token").wait_for(timeout=10_000)
        assert s.sessions == {}
        field.fill("open-sesame")
        page.wait_for_timeout(300)
        page.get_by_role("button", name="Enter").click()  # at once: the tab has to wait
        page.get_by_text("Too many tries").wait_for(timeout=10_000)
        assert s.sessions == {}
        page.wait_for_timeout(1200)  # the first miss costs one second
        page.wait_for_timeout(300)
        page.get_by_role("button", name="Enter").click()
        wait_until(lambda: len(s.sessions) == 1, what="admission")
        session = next(iter(s.sessions.values()))
        wait_until(lambda: session.updates >= 1, what="the first body")
        page.get_by_role("button", name="Next sample").wait_for(timeout=30_000)
    finally:
        s.stop()


def test_play_a_trained_policy_s_rollout_and_download_its_kit(page, tmp_path):
    from backend.jobs import JobStore, register_kind
    from tests.fabrication._designs import arm_design, segment
    from tests.frontend.test_rollout import _recording

    register_kind("policy.train", "backend.simulation._policy_train:_policy_train_job")
    store = JobStore(tmp_path / "jobs.sqlite")
    service = DesignService(ServiceConfig(resolution=64), build_kit=load_build_kit()[0], jobs=store)
    s = Studio(StudioConfig(port=0), service=service)
    try:
        session = _open(page, s)
        arm = arm_design([segment(), segment(hinge_axis="normal")])  # a design that builds
        path = tmp_path / "arm.json"
        path.write_text(arm.to_json())
        with page.expect_file_chooser() as fc:
            page.get_by_role("button", name="Open design file").click()
        fc.value.set_files(str(path))
        wait_until(lambda: session.design == arm, timeout_s=60, what="the arm")
        # A policy trained on it: its job's run directory holds the rollout and the policy.
        job = store.submit("policy.train", {"design": arm.to_dict(), "task": "pick"})
        rec = _recording(frames=60)  # 0.6 s at the recording's 10 ms a frame
        rec.save(job.run_dir)
        (job.run_dir / "policy.pt").write_bytes(b"torchscript policy")
        (job.run_dir / "fitness.json").write_text('{"fitness": 0.25}')
        page.get_by_role("tab", name="Kit").click()
        page.get_by_role("button", name="Find trained policies").click()
        page.get_by_text("1 trained policy").first.wait_for(timeout=20_000)
        assert session.policy_pick.value.startswith(f"pick · {job.id[:8]}")
        page.get_by_role("button", name="Play").click()
        wait_until(lambda: session.rollout.shown_frame == rec.num_frames - 1, what="the rollout's last frame")
        assert session.rollout.bodies == (0, 1)
        assert not any(session.body.handle(n).visible for n in session.body.part_names)
        page.get_by_role("button", name="Stop").click()
        wait_until(lambda: session.rollout.bodies == (), what="the rollout cleared")
        assert all(session.body.handle(n).visible for n in session.body.part_names)
        # The kit with the policy in it.
        page.get_by_role("button", name="Build kit").click()
        wait_until(lambda: service.cached_kit(arm) is not None, timeout_s=300, what="the kit")
        with page.expect_download(timeout=60_000) as dl:
            page.get_by_role("button", name="Download kit with policy (.zip)").click()
        with zipfile.ZipFile(io.BytesIO(Path(dl.value.path()).read_bytes())) as zf:
            names = set(zf.namelist())
            assert {"robot.xml", "policy/policy.pt", "policy/fitness.json"} <= names
            assert zf.read("policy/policy.pt") == b"torchscript policy"
    finally:
        s.stop()
