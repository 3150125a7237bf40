"""Session fixtures of the fabrication tests (the coarse two-joint kit is built once)."""

from __future__ import annotations

import pytest

from backend.design import Design
from backend.fabrication import build_kit
from tests.fabrication._designs import COARSE, arm_design, segment


@pytest.fixture(scope="session")
def two_joint_design() -> Design:
    return arm_design([segment(), segment(hinge_axis="normal")])


@pytest.fixture(scope="session")
def two_joint_kit(two_joint_design):
    return build_kit(two_joint_design, config=COARSE)
