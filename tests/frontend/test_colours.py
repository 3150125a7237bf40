import colorsys

import pytest

from frontend.studio import part_rgb
from frontend.studio._colours import APPENDAGE_HUES, ROOT_RGB


def _hls(rgb):
    return colorsys.rgb_to_hls(*(c / 255 for c in rgb))


def test_root_is_the_neutral_tone():
    assert part_rgb(-1, -1, 0) == ROOT_RGB == (150, 156, 168)


@pytest.mark.parametrize("appendage", range(5))
def test_each_appendage_keeps_its_hue_and_lightens_distally(appendage):
    shades = [part_rgb(appendage, k, 6) for k in range(6)]
    hls = [_hls(c) for c in shades]
    for h, _, _ in hls:
        # Hue survives the 8-bit rounding to within a degree (or wraps at red).
        assert min(abs(h - APPENDAGE_HUES[appendage]), 1 - abs(h - APPENDAGE_HUES[appendage])) < 0.01
    lightness = [x[1] for x in hls]
    assert lightness[0] == pytest.approx(0.38, abs=0.01)
    assert lightness[-1] == pytest.approx(0.72, abs=0.01)
    assert all(a < b for a, b in zip(lightness, lightness[1:], strict=False))


def test_appendages_are_told_apart_and_one_segment_takes_the_middle_shade():
    firsts = {part_rgb(a, 0, 3) for a in range(5)}
    assert len(firsts) == 5
    assert _hls(part_rgb(2, 0, 1))[1] == pytest.approx(0.55, abs=0.01)
    assert part_rgb(7, 0, 2) == part_rgb(2, 0, 2)  # hues cycle past five
