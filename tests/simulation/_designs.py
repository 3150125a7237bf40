"""Hand-built designs for the simulation tests (fat segments with room for a servo)."""

from __future__ import annotations

import numpy as np

from backend.design import Design, Hub, Segment, Spoke
from tests import factories


def fat_segment(**kw) -> Segment:
    """A 4 x 4 cm section, 6 cm long straight segment (a servo fits)."""
    return factories.segment(**{"length_m": 0.06, "width_m": 0.04, "depth_m": 0.04, **kw})


def gripper(n_appendages: int = 2, n_segments: int = 2, *, elevation: float = 0.4) -> Design:
    """``n_appendages`` appendages of ``n_segments`` fat segments, evenly round a solid hub,
    their spokes raised by ``elevation`` (toward +z, where rotate puts the object)."""
    az = np.linspace(-np.pi, np.pi, n_appendages + 1)[:-1]
    spokes = [
        Spoke(
            azimuth_rad=float(az[i]) if i < n_appendages else float(np.pi * (0.25 + 0.15 * i) - np.pi),
            activation=1.0 if i < n_appendages else -1.0,
            elevation=elevation if i < n_appendages else 0.0,
            radius_m=0.03 if i < n_appendages else 0.01,
            length_m=0.1 if i < n_appendages else 0.06,
            web_radius=0.8,
            web_reach=0.8,
        )
        for i in range(5)
    ]
    arms = tuple(tuple(fat_segment() for _ in range(n_segments)) for _ in range(n_appendages))
    return Design(
        hub=Hub(aspect=1.0, ring_fraction=0.5, radius_m=0.04, infill=4.0),
        spokes=tuple(spokes),
        appendages=arms,
    )
