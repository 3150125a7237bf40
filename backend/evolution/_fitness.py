"""What one evaluation returns, the rejection stages and graded rejection.

The paper gives every rejected design a flat fitness by the stage where it failed
(Table "CMA-ES hyperparameters"): −1000 failed to compile, −950 motors do not fit,
−900 no initial pose found, −850 object dropped before training. Most of the landscape
is rejected (97 % of sampled valid designs fail the motor fit), so a run from a random
start can see one flat value for whole generations and CMA-ES gets no direction.

Graded rejection (beyond the paper, default on): within a stage the pipeline reports
``stage_score`` ∈ [0, 1], how close the body came to passing that stage (share of joints
whose motor fits, how near the segments came to the object, …), and the fitness becomes

    fitness = stage_value + GRADE_SPAN * stage_score,   GRADE_SPAN = 49 < 50,

so a design stays strictly inside its stage's band [v, v + 50) and every design of a
later stage still beats every design of an earlier one (stage order holds). ``flat``
keeps the paper's values exactly (the ablation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

STAGE_VALUES: dict[str, float] = {
    "compile": -1000.0,
    "motor_fit": -950.0,
    "pose": -900.0,
    "drop": -850.0,
}
"""Fitness of a design rejected at each stage, in pipeline order (the paper's table)."""

STAGE_ORDER: tuple[str, ...] = ("error", *STAGE_VALUES, "ok")
"""Every stage an evaluation can end in, worst first. ``error``: the fitness function
raised (its message is stored); ``ok``: the design was evaluated on the task."""

ERROR_FITNESS = STAGE_VALUES["compile"]
"""What CMA-ES is told for an evaluation that raised: it needs a number, and a design
whose evaluation crashes is no better than one that does not compile."""

BAND_WIDTH = 50.0
"""Distance between neighbouring stage values."""
GRADE_SPAN = 49.0
"""Largest graded bonus: strictly below :data:`BAND_WIDTH`, so bands never touch."""

Rejection = Literal["graded", "flat"]


@dataclass(frozen=True)
class Outcome:
    """What an objective returns for one design."""

    fitness: float
    """Task fitness for ``stage == "ok"`` (higher is better); for a rejected design the
    stage's flat value (:data:`STAGE_VALUES`), graded later by :func:`graded_fitness`."""
    stage: str
    """One of :data:`STAGE_ORDER`."""
    stage_score: float = 0.0
    """∈ [0, 1]: how close a rejected design came to passing its stage (1 for ``ok``)."""
    details: dict[str, Any] = field(default_factory=dict)
    """Named terms the objective measured (each logged with the evaluation)."""

    def __post_init__(self) -> None:
        if self.stage not in STAGE_ORDER:
            raise ValueError(f"unknown stage {self.stage!r}; expected one of {STAGE_ORDER}")
        if not math.isfinite(self.fitness):
            raise ValueError(f"fitness must be finite, got {self.fitness}")
        if not 0.0 <= self.stage_score <= 1.0:
            raise ValueError(f"stage_score must lie in [0, 1], got {self.stage_score}")


def rejected(stage: str, score: float = 0.0, **details: Any) -> Outcome:
    """The outcome of a design rejected at ``stage`` with closeness ``score`` ∈ [0, 1]."""
    return Outcome(STAGE_VALUES[stage], stage, float(min(max(score, 0.0), 1.0)), dict(details))


def graded_fitness(outcome: Outcome, rejection: Rejection) -> float:
    """The number search sees: task fitness for ``ok``, the stage value (+ graded bonus)
    otherwise. ``error`` is :data:`ERROR_FITNESS`, never graded."""
    if outcome.stage == "ok":
        return float(outcome.fitness)
    if outcome.stage == "error":
        return ERROR_FITNESS
    base = STAGE_VALUES[outcome.stage]
    if rejection == "flat":
        return base
    return base + GRADE_SPAN * float(outcome.stage_score)
