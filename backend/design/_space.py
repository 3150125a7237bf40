"""The parameter table of the design space: the single source of truth for ranges and bins.

Every number here is the paper's Table "Design-space parameters" (Appx. A), exactly.
The tokenizer, the sampler, validation and the studio all read these specs; nothing else
in the code base states a range or a bin count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

MAX_APPENDAGES = 5
"""A design has one root and 1 to 5 appendages (one per built spoke)."""
N_SPOKES = 5
"""The root always has five spokes, each built or not."""
MAX_SEGMENTS = 25
"""At most 25 segments (= joints) in a whole design."""
SPOKE_FOOT_TO_TIP_M = (0.035, 0.16)
"""A spoke's foot-to-tip length is clamped to 3.5-16 cm."""

HINGE_AXES: tuple[str, str] = ("lateral", "normal")
"""Hinge axis choices, in token order: lateral (across the previous segment's width,
folds toward its face) or normal (across its depth, swings toward its side)."""


@dataclass(frozen=True)
class ParamSpec:
    """One design parameter: its range, its token bins and its unit."""

    name: str
    """Field name in the design model and in JSON, unit suffix included (``radius_m``)."""
    low: float
    """Lower end of the range (inclusive)."""
    high: float
    """Upper end of the range (inclusive)."""
    bins: int
    """Number of uniform bins that write this parameter as a token."""
    unit: str
    """Physical unit: ``m``, ``rad`` or ``1`` (dimensionless)."""
    kind: Literal["continuous", "binary", "categorical"] = "continuous"
    """``binary`` (activation: sign matters), ``categorical`` (hinge axis) or continuous."""
    label: str = ""
    """The paper's name for the parameter."""

    def bin_of(self, value: float | np.ndarray) -> np.ndarray:
        """Index of the uniform bin holding ``value`` (clipped to the range).

        Shape: same as ``value``; dtype int64.
        """
        v = np.asarray(value, dtype=np.float64)
        frac = (v - self.low) / (self.high - self.low)
        return np.clip(np.floor(frac * self.bins), 0, self.bins - 1).astype(np.int64)

    def bin_centre(self, index: int | np.ndarray) -> np.ndarray:
        """Centre value of bin ``index``: what decoding a token yields."""
        i = np.asarray(index, dtype=np.float64)
        return self.low + (i + 0.5) * (self.high - self.low) / self.bins

    @property
    def bin_width(self) -> float:
        """Width of one bin in the parameter's unit."""
        return (self.high - self.low) / self.bins


def _p(name: str, low: float, high: float, bins: int, unit: str, label: str, **kw) -> ParamSpec:
    return ParamSpec(name=name, low=low, high=high, bins=bins, unit=unit, label=label, **kw)


HUB_PARAMS: tuple[ParamSpec, ...] = (
    _p("aspect", 0.8, 3.0, 12, "1", "root hub aspect"),
    _p("ring_fraction", 0.5, 1.0, 12, "1", "root hub ring fraction"),
    _p("radius_m", 0.02, 0.05, 12, "m", "root hub radius"),
    _p("infill", 1.0, 4.0, 8, "1", "root hub infill"),
)
"""The hub's four parameters, in token order."""

SPOKE_PARAMS: tuple[ParamSpec, ...] = (
    _p("azimuth_rad", -math.pi, math.pi, 128, "rad", "root spoke azimuth"),
    # Built iff > 0; the paper gives no numeric range, we sample and store it in [-1, 1].
    _p("activation", -1.0, 1.0, 2, "1", "root spoke activation", kind="binary"),
    _p("elevation", -1.0, 1.0, 64, "1", "root spoke elevation"),
    _p("radius_m", 0.01, 0.03, 8, "m", "root spoke radius"),
    _p("length_m", 0.06, 0.10, 32, "m", "root spoke length"),
    _p("web_radius", 0.6, 1.2, 8, "1", "root web radius"),
    _p("web_reach", 0.7, 1.0, 8, "1", "root web reach"),
)
"""Each spoke's seven parameters (with its web), in token order."""

SEGMENT_PARAMS: tuple[ParamSpec, ...] = (
    _p("yaw_bend_rad", -0.24, 0.24, 32, "rad", "appendage joint yaw bend"),
    _p("hinge_axis", 0.0, 2.0, 2, "1", "appendage joint hinge axis", kind="categorical"),
    _p("pitch_bend_rad", -0.26, 0.26, 32, "rad", "appendage joint pitch bend"),
    _p("length_m", 0.03, 0.06, 32, "m", "appendage joint length"),
    _p("asymmetry", 0.0, 2.0, 8, "1", "appendage segment asymmetry"),
    _p("gain", 0.55, 1.20, 8, "1", "appendage segment gain"),
    _p("lobe", 0.40, 1.10, 8, "1", "appendage segment lobe"),
    _p("phase_rad", -math.pi, math.pi, 16, "rad", "appendage segment phase"),
    _p("width_m", 0.01, 0.04, 12, "m", "appendage segment width"),
    _p("depth_m", 0.01, 0.04, 24, "m", "appendage segment depth"),
    _p("taper", 0.10, 1.5, 12, "1", "appendage segment taper"),
    _p("twist_rad", -1.20, 1.20, 8, "rad", "appendage segment twist"),
)
"""Each segment's twelve parameters (four of its joint, eight of the segment), in token order."""

N_ROOT_PARAMS = len(HUB_PARAMS) + N_SPOKES * len(SPOKE_PARAMS)
"""39: the root's parameter count."""
N_SEGMENT_PARAMS = len(SEGMENT_PARAMS)
"""12: one segment's parameter count (with its joint)."""

assert N_ROOT_PARAMS == 39 and N_SEGMENT_PARAMS == 12


def root_param_specs() -> list[ParamSpec]:
    """The 39 root specs in token order: hub (4), then spoke 0..4 (7 each)."""
    return list(HUB_PARAMS) + [s for _ in range(N_SPOKES) for s in SPOKE_PARAMS]


def spec_table() -> list[dict[str, object]]:
    """The whole table as rows (``group``, ``name``, ``low``, ``high``, ``bins``, ``unit``)."""
    rows: list[dict[str, object]] = []
    for group, specs in (("hub", HUB_PARAMS), ("spoke", SPOKE_PARAMS), ("segment", SEGMENT_PARAMS)):
        rows.extend(
            {
                "group": group,
                "name": s.name,
                "low": s.low,
                "high": s.high,
                "bins": s.bins,
                "unit": s.unit,
                "label": s.label,
            }
            for s in specs
        )
    return rows
