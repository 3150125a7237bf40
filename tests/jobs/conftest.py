from __future__ import annotations

import pytest

import tests.jobs._kinds  # noqa: F401 (registers the test job kinds)
from backend.jobs import JobStore


@pytest.fixture
def store(tmp_path) -> JobStore:
    return JobStore(tmp_path / "jobs.sqlite")
