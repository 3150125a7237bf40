"""The studio as a person uses it: headless Chromium against a live studio."""

from __future__ import annotations

import numpy as np
import pytest

from frontend.studio import Studio, StudioConfig
from tests.frontend.conftest import wait_until

pytestmark = pytest.mark.browser


@pytest.fixture
def studio():
    s = Studio(StudioConfig(port=0, seed=3))
    yield s
    s.stop()


def _open(page, studio: Studio):
    page.goto(f"http://127.0.0.1:{studio.port}/")
    page.wait_for_selector("canvas", timeout=30_000)
    wait_until(lambda: len(studio.sessions) == 1, what="the tab's session")
    session = next(iter(studio.sessions.values()))
    wait_until(lambda: session.updates >= 1, what="the first body")
    return session


def _canvas_png(page) -> np.ndarray:
    from io import BytesIO

    from PIL import Image

    png = page.locator("canvas").first.screenshot()
    return np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=np.int16)


def test_next_sample_shows_a_new_body(page, studio):
    session = _open(page, studio)
    first = session.design
    assert session.body.part_names[0] == "root"
    assert len(session.body.part_names) == 1 + first.n_joints
    page.wait_for_timeout(1500)  # let the renderer draw the first body
    before = _canvas_png(page)
    page.get_by_role("button", name="Next sample").click()
    wait_until(lambda: session.updates >= 2, what="the next body")
    page.get_by_role("tab", name="Inspect").click()
    page.get_by_text(f"joints {session.design.n_joints}").first.wait_for(timeout=10_000)
    page.get_by_role("tab", name="Explore").click()
    page.wait_for_timeout(1500)
    after = _canvas_png(page)
    assert session.design != first
    # The drawing changed: a visible share of the canvas' pixels differs.
    changed = np.abs(after - before).max(axis=2) > 30
    assert changed.mean() > 0.005
