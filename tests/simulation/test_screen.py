"""The neutral-pose search, the rejection stages on real kits, and the screen tier: a smoke
test over every registered task, seeded runs reproduce."""

import numpy as np
import pytest

from backend.simulation import (
    REJECTION_FITNESS,
    Rejection,
    ScreenConfig,
    Setup,
    evaluate_fitness,
    load,
    prepare,
    screen,
    task_names,
)
from tests.simulation._designs import gripper

pytestmark = pytest.mark.slow
TINY = ScreenConfig(n_samples=4, replan_every=6)


@pytest.mark.parametrize("name", task_names())
def test_smoke_every_registered_task(name, sim_design, sim_kit):
    task = load(name, {"objects": "cube_6cm"})
    setup = prepare(sim_design, task)
    assert isinstance(setup, Setup), getattr(setup, "reason", "")
    m = setup.models[0]
    assert setup.initial_state.shape == (1, len(setup.initial_state[0])) and m.nu == len(setup.q0)
    assert np.all(setup.q0 >= setup.layout.ctrl_low) and np.all(setup.q0 <= setup.layout.ctrl_high)
    res = screen(setup, window_s=0.5, config=TINY)
    assert np.isfinite(res.fitness)
    assert set(res.terms) == set(task.config.weights)  # every term of the paper's table is logged


def test_screen_is_seeded(sim_design, sim_kit):
    setup = prepare(sim_design, load("rotate", {"objects": "cube_6cm"}))
    a = screen(setup, seed=5, window_s=0.5, config=TINY)
    b = screen(setup, seed=5, window_s=0.5, config=TINY)
    assert a.fitness == b.fitness and a.terms == b.terms


def test_pose_search_rejects_a_body_that_cannot_reach_the_object():
    # fingers pointing steeply down from a root facing up: none comes near an object on the root
    rej = prepare(gripper(2, 1, elevation=-0.8), load("rotate", {"objects": "cube_6cm"}))
    assert isinstance(rej, Rejection), "a body with its fingers below the palm found a neutral pose"
    assert rej.stage == "pose" and rej.fitness == REJECTION_FITNESS["pose"] == -900.0
    assert 0.0 < rej.stage_score < 0.5 and "within 1.5 cm" in rej.reason  # graded by the tips, far off


def test_screen_fitness_result_is_recorded_with_its_tier(sim_design, sim_kit):
    res = evaluate_fitness(sim_design, task="rotate", tier="screen", overrides={"screen_window_s": 0.5})
    assert res.stage == "done" and res.stage_score == 1.0 and res.tier == "screen" and res.task == "rotate"
    assert res.details["object"] == "cube_6cm" and res.details["window_s"] == 0.5
    assert res.seconds > 0 and np.isfinite(res.fitness)
