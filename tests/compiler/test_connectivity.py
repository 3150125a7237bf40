"""Connectivity: face-connected pieces of hand-made grids, and a needle segment that breaks a chain."""

import numpy as np
import pytest

from backend.compiler import CONNECTIVITY_CODES, GridSpec, build_parts, build_skeleton, compile_design
from backend.compiler._connectivity import checks_connectivity, connectivity_reasons, count_pieces
from tests.factories import design, segment


def test_pieces_share_a_face_not_an_edge_or_corner():
    g = np.zeros((6, 6, 6), dtype=bool)
    g[1, 1, 1] = g[1, 1, 2] = True  # face neighbours: one piece
    assert count_pieces(g)[1] == 1
    g[2, 2, 2] = True  # touches (1, 1, 2) along an edge only
    ids, n = count_pieces(g)
    assert n == 2 and ids[1, 1, 1] == ids[1, 1, 2] != ids[2, 2, 2]
    g[4, 4, 4] = True  # no contact at all
    assert count_pieces(g)[1] == 3
    assert count_pieces(np.zeros((4, 4, 4), dtype=bool))[1] == 0


def _two_segment_parts():
    d = design([[segment(), segment()]])
    return build_parts(d, build_skeleton(d))


def test_reasons_name_the_parts_away_from_the_root_and_the_split_part():
    parts = _two_segment_parts()  # ids: 1 root, 2 a0_s0, 3 a0_s1
    labels = np.zeros((8, 8, 8), dtype=np.int16)
    labels[0:2, 0:2, 0:2] = 1
    labels[2, 0:2, 0:2] = 2  # a0_s0 on the root's face
    labels[5:7, 5:7, 5:7] = 3  # a0_s1 floating
    s0_solid = np.zeros((3, 3, 3), dtype=bool)
    s0_solid[0, 0, 0] = s0_solid[2, 2, 2] = True  # a0_s0's own solid in two pieces
    solids = [(parts[0], labels[0:2, 0:2, 0:2] == 1), (parts[1], s0_solid), (parts[2], labels == 3)]
    reasons = connectivity_reasons(labels, parts, solids)
    assert [(r.code, r.parts) for r in reasons] == [
        ("body_disconnected", ("a0_s1",)),
        ("part_disconnected", ("a0_s0",)),
    ]
    assert reasons[0].message.startswith("the body is 2 separate pieces")
    # Joined by a face, with every solid whole: no reason.
    labels[3:7, 0:2, 0:2] = 3
    labels[5:7, 5:7, 5:7] = 0
    whole = [(p, labels == p.part_id) for p in parts]
    assert connectivity_reasons(labels, parts, whole) == []


def test_a_needle_segment_breaks_the_chain_at_the_validity_resolution():
    # A 1 cm segment tapering to 3 mm (taper 0.3) between two 2 cm ones: at 5 mm voxels its
    # thin end falls apart, and the segment after it no longer touches the body.
    needle = segment(width_m=0.01, depth_m=0.01, taper=0.3, length_m=0.06)
    d = design([[segment(), needle, segment()]])
    cd = compile_design(d, resolution=128)
    assert [(r.code, r.parts) for r in cd.reasons] == [
        ("body_disconnected", ("a0_s1", "a0_s2")),
        ("part_disconnected", ("a0_s1",)),
    ]
    assert not cd.valid and cd.geometric_valid  # the paper's check does not see it
    # Untapered, the 1 cm segment stays whole: the same chain is valid.
    even = segment(width_m=0.01, depth_m=0.01, taper=1.0, length_m=0.06)
    assert compile_design(design([[segment(), even, segment()]]), resolution=128).valid


@pytest.mark.parametrize(("resolution", "checked"), [(64, False), (96, False), (128, True), (192, True)])
def test_connectivity_is_judged_at_5_mm_voxels_or_finer(resolution, checked):
    assert checks_connectivity(GridSpec(resolution=resolution)) is checked
    needle = segment(width_m=0.01, depth_m=0.01, taper=0.3, length_m=0.06)
    cd = compile_design(design([[segment(), needle, segment()]]), resolution=resolution)
    # A 3 mm tip breaks at 5 mm and at 3.3 mm voxels; coarser grids give no verdict.
    assert bool({r.code for r in cd.reasons} & set(CONNECTIVITY_CODES)) is checked
