"""Shared fixtures of the API tests: a service without optional stages, and its client."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from backend.api import create_app
from backend.service import DesignService, ServiceConfig


@pytest.fixture(scope="session")
def bare_service() -> DesignService:
    """Compile and mesh only: no genome model, no kit builder."""
    return DesignService(ServiceConfig(resolution=64))


@pytest.fixture(scope="session")
def client(bare_service) -> TestClient:
    return TestClient(create_app(bare_service))


@pytest.fixture(scope="session")
def genome_service() -> DesignService:
    """With an untrained ``tiny`` genome model (deterministic weights), no kit builder."""
    from tests.api.tiny_model import tiny_genome_model

    return DesignService(
        ServiceConfig(resolution=64), genome=tiny_genome_model(), genome_detail="tiny test model"
    )


@pytest.fixture(scope="session")
def genome_client(genome_service) -> TestClient:
    return TestClient(create_app(genome_service))
