"""Graded rejection keeps stage order; flat is the paper's table."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from backend.evolution import STAGE_VALUES, Outcome, graded_fitness
from backend.evolution._fitness import ERROR_FITNESS, GRADE_SPAN, rejected


def test_flat_values_are_the_papers_table() -> None:
    assert STAGE_VALUES == {"compile": -1000.0, "motor_fit": -950.0, "pose": -900.0, "drop": -850.0}
    for stage, value in STAGE_VALUES.items():
        assert graded_fitness(rejected(stage, 0.7), "flat") == value


def test_graded_is_inside_the_band_and_keeps_stage_order() -> None:
    scores = np.linspace(0.0, 1.0, 11)
    stages = list(STAGE_VALUES)
    for s in stages:
        f = [graded_fitness(rejected(s, float(x)), "graded") for x in scores]
        assert f[0] == STAGE_VALUES[s] and f[-1] == STAGE_VALUES[s] + GRADE_SPAN
        assert np.all(np.diff(f) > 0)  # closer to passing, higher
    # Every design of a later stage beats every design of an earlier one, whatever the scores.
    for (a, b), x, y in itertools.product(itertools.combinations(stages, 2), scores, scores):
        assert graded_fitness(rejected(a, float(x)), "graded") < graded_fitness(
            rejected(b, float(y)), "graded"
        )
    worst_ok = graded_fitness(Outcome(0.0, "ok", 1.0), "graded")
    assert graded_fitness(rejected("drop", 1.0), "graded") == -801.0 < worst_ok


def test_error_is_never_graded() -> None:
    assert graded_fitness(Outcome(5.0, "error", 1.0), "graded") == ERROR_FITNESS == -1000.0


@pytest.mark.parametrize(
    "kw",
    [
        {"fitness": float("nan"), "stage": "ok"},
        {"fitness": 0.0, "stage": "flying"},
        {"fitness": 0.0, "stage": "ok", "stage_score": 1.5},
    ],
)
def test_bad_outcomes_raise(kw) -> None:
    with pytest.raises(ValueError):
        Outcome(**kw)
