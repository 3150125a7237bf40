"""Shared designs and kits for the fabrication tests (built once per session, coarse)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from backend.design import Design, Hub, Segment, Spoke
from backend.fabrication import PRESETS, SweepConfig, build_kit


def segment(**kw) -> Segment:
    """A fat, straight segment (4 × 4 cm section, 6 cm long) unless overridden."""
    base = dict(
        yaw_bend_rad=0.0,
        hinge_axis="lateral",
        pitch_bend_rad=0.0,
        length_m=0.06,
        asymmetry=0.0,
        gain=0.55,
        lobe=0.4,
        phase_rad=0.0,
        width_m=0.04,
        depth_m=0.04,
        taper=1.0,
        twist_rad=0.0,
    )
    base.update(kw)
    return Segment(**base)


def arm_design(segments: list[Segment], *, spoke_radius_m: float = 0.03) -> Design:
    """One appendage on spoke 0 (along +x, in the hub plane) of a solid round hub."""
    spokes = [
        Spoke(
            azimuth_rad=0.0,
            activation=1.0,
            elevation=0.0,
            radius_m=spoke_radius_m,
            length_m=0.1,
            web_radius=1.0,
            web_reach=1.0,
        )
    ] + [
        Spoke(
            azimuth_rad=a,
            activation=-0.5,
            elevation=0.0,
            radius_m=0.01,
            length_m=0.06,
            web_radius=1.0,
            web_reach=1.0,
        )
        for a in (1.2, 2.4, -2.4, -1.2)
    ]
    hub = Hub(aspect=1.0, ring_fraction=0.5, radius_m=0.03, infill=4.0)
    return Design(hub=hub, spokes=tuple(spokes), appendages=(tuple(segments),))


COARSE = dataclasses.replace(
    PRESETS["preview"], pitch_m=0.003, sweep=SweepConfig(step_rad=float(np.deg2rad(15.0)))
)
"""Test config: 3 mm lattice, 15° sweep steps (fast; the same code paths as ``print``)."""


@pytest.fixture(scope="session")
def two_joint_design() -> Design:
    return arm_design([segment(), segment(hinge_axis="normal")])


@pytest.fixture(scope="session")
def two_joint_kit(two_joint_design):
    return build_kit(two_joint_design, config=COARSE)
