"""Hand-built designs for tests: every value chosen, nothing random."""

from __future__ import annotations

import math

from backend.design import Design, Hub, Segment, Spoke


def segment(**kw) -> Segment:
    """A straight, symmetric, untwisted 4 cm segment, 2 cm wide and deep."""
    base = dict(
        yaw_bend_rad=0.0,
        hinge_axis="lateral",
        pitch_bend_rad=0.0,
        length_m=0.04,
        asymmetry=0.0,
        gain=0.55,
        lobe=0.4,
        phase_rad=0.0,
        width_m=0.02,
        depth_m=0.02,
        taper=1.0,
        twist_rad=0.0,
    )
    base.update(kw)
    return Segment(**base)


def spoke(azimuth_rad: float, *, built: bool = True, **kw) -> Spoke:
    """A horizontal 8 cm spoke, 1.5 cm radius."""
    base = dict(
        azimuth_rad=azimuth_rad,
        activation=0.5 if built else -0.5,
        elevation=0.0,
        radius_m=0.015,
        length_m=0.08,
        web_radius=0.8,
        web_reach=0.8,
    )
    base.update(kw)
    return Spoke(**base)


def hub(**kw) -> Hub:
    base = dict(aspect=1.0, ring_fraction=0.8, radius_m=0.03, infill=2.5)
    base.update(kw)
    return Hub(**base)


def design(
    chains: list[list[Segment]],
    *,
    azimuths: list[float] | None = None,
    spokes: list[Spoke] | None = None,
    **hub_kw,
) -> Design:
    """A design whose first ``len(chains)`` spokes are built, spread evenly unless
    ``azimuths`` or ``spokes`` are given."""
    n = len(chains)
    if spokes is None:
        az = azimuths or [-math.pi + (i + 0.5) * 2 * math.pi / 5 for i in range(5)]
        spokes = [spoke(az[i], built=i < n) for i in range(5)]
    return Design(hub=hub(**hub_kw), spokes=tuple(spokes), appendages=tuple(tuple(c) for c in chains))
