"""Fixtures for the studio's end-to-end tests in headless Chromium (``-m browser``)."""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable

import pytest

from frontend.headless import CHROMIUM, CHROMIUM_ARGS


def wait_until(predicate: Callable[[], bool], *, timeout_s: float = 30.0, what: str = "condition") -> None:
    """Poll ``predicate`` until it holds; fail the test naming ``what`` otherwise."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.05)
    pytest.fail(f"timed out after {timeout_s:g} s waiting for {what}")


@pytest.fixture(scope="session")
def browser_context():
    """A fresh Chromium profile (Debian's Chromium, never a downloaded one)."""
    if shutil.which(CHROMIUM) is None:
        pytest.fail(f"{CHROMIUM} is missing: run `make browser` (scripts/install-browser.sh)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw, tempfile.TemporaryDirectory(prefix="morpho-chromium-") as profile:
        ctx = pw.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            args=CHROMIUM_ARGS,
            headless=True,
            accept_downloads=True,
            viewport={"width": 1400, "height": 900},
        )
        yield ctx
        ctx.close()


@pytest.fixture
def page(browser_context):
    p = browser_context.new_page()
    yield p
    p.close()
