"""The parameter table equals the paper's Table "Design-space parameters", exactly."""

import math

import numpy as np
import pytest

from backend.design import HUB_PARAMS, N_ROOT_PARAMS, SEGMENT_PARAMS, SPOKE_PARAMS, root_param_specs

# Copied by hand from the paper (Appx. A); activation's range is ours (built iff > 0).
PAPER_HUB = [
    ("aspect", 0.8, 3.0, 12),
    ("ring_fraction", 0.5, 1.0, 12),
    ("radius_m", 0.02, 0.05, 12),
    ("infill", 1.0, 4.0, 8),
]
PAPER_SPOKE = [
    ("azimuth_rad", -math.pi, math.pi, 128),
    ("activation", -1.0, 1.0, 2),
    ("elevation", -1.0, 1.0, 64),
    ("radius_m", 0.01, 0.03, 8),
    ("length_m", 0.06, 0.10, 32),
    ("web_radius", 0.6, 1.2, 8),
    ("web_reach", 0.7, 1.0, 8),
]
PAPER_SEGMENT = [
    ("yaw_bend_rad", -0.24, 0.24, 32),
    ("hinge_axis", 0.0, 2.0, 2),
    ("pitch_bend_rad", -0.26, 0.26, 32),
    ("length_m", 0.03, 0.06, 32),
    ("asymmetry", 0.0, 2.0, 8),
    ("gain", 0.55, 1.20, 8),
    ("lobe", 0.40, 1.10, 8),
    ("phase_rad", -math.pi, math.pi, 16),
    ("width_m", 0.01, 0.04, 12),
    ("depth_m", 0.01, 0.04, 24),
    ("taper", 0.10, 1.5, 12),
    ("twist_rad", -1.20, 1.20, 8),
]


@pytest.mark.parametrize(
    ("specs", "paper"),
    [(HUB_PARAMS, PAPER_HUB), (SPOKE_PARAMS, PAPER_SPOKE), (SEGMENT_PARAMS, PAPER_SEGMENT)],
)
def test_table_equals_paper(specs, paper):
    assert [(s.name, s.low, s.high, s.bins) for s in specs] == paper


def test_root_has_39_parameters_in_token_order():
    specs = root_param_specs()
    assert N_ROOT_PARAMS == len(specs) == 39
    assert [s.name for s in specs[:4]] == ["aspect", "ring_fraction", "radius_m", "infill"]
    assert [s.name for s in specs[4:11]] == [s.name for s in SPOKE_PARAMS]
    assert len(SEGMENT_PARAMS) == 12


def test_bins_are_uniform_and_centres_invert():
    s = SEGMENT_PARAMS[3]  # length_m, 0.03..0.06, 32 bins
    assert s.bin_width == pytest.approx(0.03 / 32)
    assert s.bin_of(0.03) == 0 and s.bin_of(0.06) == 31
    assert s.bin_of(0.03 + 0.03 / 32 * 5.5) == 5
    assert s.bin_centre(5) == pytest.approx(0.03 + 5.5 * 0.03 / 32)
    v = np.linspace(s.low, s.high, 1001)
    assert np.all(np.abs(s.bin_centre(s.bin_of(v)) - v) <= s.bin_width / 2 + 1e-12)
