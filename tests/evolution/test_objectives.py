"""The objective registry: every registered objective runs on a design; geometric objectives
against hand-worked numbers."""

from __future__ import annotations

import numpy as np
import pytest

from backend.design import sample_design
from backend.evolution import STAGE_ORDER, ObjectiveError, get_objective, list_objectives, objective_keys
from backend.evolution._geometric import tip_reach_m, topology_distance


def test_every_registered_objective_evaluates_a_design() -> None:
    keys = objective_keys()
    assert {"reach/screen", "reach/full", "topology-reach/screen", "topology-reach/full"} <= set(keys)
    design = sample_design(np.random.default_rng(4))
    for obj in list_objectives():
        if obj.physics or obj.name.startswith("test-"):
            continue  # physics tasks are the simulation stage's to test; test-* are fixtures
        params = {"topology": [2, 1]} if obj.params else {}
        out = obj.evaluate(design, obj.tier, 0, obj.check_params(params))
        assert out.stage in STAGE_ORDER and out.stage != "error"
        assert obj.description and obj.key == f"{obj.name}/{obj.tier}"


def test_lookup_by_name_and_tier_and_errors() -> None:
    assert get_objective("reach").key == "reach/screen"
    assert get_objective("reach", "full").key == get_objective("reach/full").key == "reach/full"
    with pytest.raises(ObjectiveError, match="unknown objective 'jump/screen'"):
        get_objective("jump/screen")
    with pytest.raises(ObjectiveError, match="needs parameter"):
        get_objective("topology-reach/screen").check_params({})
    with pytest.raises(ObjectiveError, match="not a design's"):
        get_objective("topology-reach/screen").check_params({"topology": [20, 10]})
    with pytest.raises(ObjectiveError, match="takes no parameter"):
        get_objective("reach/screen").check_params({"topology": [1]})
    assert get_objective("topology-reach/screen").check_params({"topology": "1, 3,2"}) == {
        "topology": [3, 2, 1]
    }


def test_topology_distance_by_hand() -> None:
    assert topology_distance((3, 3, 2), (3, 3, 2)) == 0
    assert topology_distance((2, 3, 3), (3, 3, 2)) == 0  # order does not matter
    assert topology_distance((4, 1), (3, 3, 2)) == 1 + 2 + 2
    assert topology_distance((1,), (1, 1, 1, 1, 1)) == 4


def test_reach_scores_a_buildable_body_by_its_length() -> None:
    # Find a sampled design whose motors all fit and check the objective's numbers by hand.
    rng = np.random.default_rng(0)
    reach = get_objective("reach/screen")
    seen = set()
    for _ in range(60):
        d = sample_design(rng, segment_counts=[1])
        out = reach.evaluate(d, "screen", 0, {})
        seen.add(out.stage)
        if out.stage == "ok":
            assert (
                out.fitness
                == pytest.approx(d.appendage_length_m)
                == pytest.approx(d.appendages[0][0].length_m)
            )
            topo = get_objective("topology-reach/screen").evaluate(d, "screen", 0, {"topology": [2]})
            from backend.compiler import compile_design

            r = float(tip_reach_m(compile_design(d, resolution=32)).mean())
            assert topo.details["tip_reach_m"] == pytest.approx(r)
            assert topo.fitness == pytest.approx(r - 0.05 * 1)
            return
        assert out.fitness in (-1000.0, -950.0) and 0.0 <= out.stage_score <= 1.0
    pytest.fail(f"no one-segment design passed the fit in 60 draws (stages seen: {seen})")
