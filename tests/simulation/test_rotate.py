"""Rotate: reward terms against hand-worked states, the goal scheme, the early ends."""

import numpy as np
import pytest

from backend.simulation import load
from backend.simulation._quat import yaw_quat
from tests.simulation._fake import LAYOUT, stack, state

RNG = np.random.default_rng(0)


def _start(task, **kw):
    s0 = state(pos=(0.0, 0.0, 0.3))
    return task.init_state(LAYOUT, s0, np.array([0.1, -0.2]), RNG)


def test_reward_terms_hand_worked():
    task = load("rotate")
    ts = _start(task)
    # Object turned 22.5 deg about z = exactly on the first goal, moved 4 cm, spinning at 1 rad/s.
    s = state(pos=(0.04, 0.0, 0.3), quat=tuple(yaw_quat(np.deg2rad(22.5))), angvel_body=(0.0, 0.0, 1.0))
    action = np.array([[0.5, -1.0]])
    ctrl = np.array([[0.3, 0.0]])
    total, terms = task.reward(LAYOUT, s, ts, action, ctrl)
    expect = {
        "rotation_toward_goal": 1.0 / (0.0 + 0.1),
        "goal_reached": 250.0,
        "steady_rotation": 1.0,
        "object_displacement": -10.0 * 0.04,
        "object_drift": -0.1 * 0.01,
        "action_magnitude": -2e-4 * 1.25,
        "pose_deviation": -0.1 * (0.2**2 + 0.2**2),
        "drop": 0.0,
    }
    assert set(terms) == set(expect)
    for k, v in expect.items():
        assert terms[k][0] == pytest.approx(v, abs=1e-6), k
    assert total[0] == pytest.approx(sum(expect.values()), abs=1e-6)


def test_theta_and_steady_band():
    task = load("rotate")
    ts = _start(task)
    # at the start the goal is 22.5 deg ahead: theta = 0.3927, and 2 rad/s is out of the band
    s = state(pos=(0.0, 0.0, 0.3), angvel_body=(0.0, 0.0, 2.0))
    _, terms = task.reward(LAYOUT, s, ts, np.zeros((1, 2)), np.array([[0.1, -0.2]]))
    assert terms["rotation_toward_goal"][0] == pytest.approx(1.0 / (np.deg2rad(22.5) + 0.1))
    assert terms["goal_reached"][0] == 0.0 and terms["steady_rotation"][0] == 0.0
    assert terms["pose_deviation"][0] == 0.0


def test_angular_velocity_is_world_frame():
    # body-frame spin about x of an object lying on its side (rotated 90 deg about y) is world -z
    q = (np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0)
    s = state(quat=q, angvel_body=(1.0, 0.0, 0.0))
    np.testing.assert_allclose(s.object_angvel(LAYOUT)[0], [0.0, 0.0, -1.0], atol=1e-12)


def test_goal_advances_22_5_degrees_when_reached():
    task = load("rotate")
    ts = _start(task)
    at_goal = state(pos=(0.0, 0.0, 0.3), quat=tuple(yaw_quat(np.deg2rad(22.5 + 5.0))))  # within 0.2 rad
    ts1 = task.advance(LAYOUT, at_goal, ts, np.array([0.1]))
    np.testing.assert_allclose(ts1["goal"][0], yaw_quat(np.deg2rad(45.0)), atol=1e-12)
    assert ts1["goals_reached"][0] == 1
    ts2 = task.advance(LAYOUT, at_goal, ts1, np.array([0.2]))  # 17.5 deg short of 45: not reached
    np.testing.assert_allclose(ts2["goal"][0], ts1["goal"][0])
    assert ts2["goals_reached"][0] == 1


@pytest.mark.parametrize(
    ("kw", "ends"),
    [
        ({"pos": (0.0, 0.0, 0.3)}, False),
        ({"pos": (0.0, 0.0, 0.25)}, True),  # 5 cm below its start: fell off the root
        ({"pos": (0.09, 0.0, 0.3)}, True),  # drifted 9 cm
        ({"pos": (0.0, 0.0, 0.3), "quat": (np.cos(0.6), np.sin(0.6), 0.0, 0.0)}, True),  # tipped 69 deg
        ({"pos": (0.0, 0.0, 0.3), "quat": (np.cos(0.4), np.sin(0.4), 0.0, 0.0)}, False),  # tilted 46 deg
    ],
)
def test_terminations(kw, ends):
    task = load("rotate")
    ts = _start(task)
    assert bool(task.terminated(LAYOUT, state(**kw), ts)[0]) is ends


def test_functions_are_vectorised():
    task = load("rotate")
    s = stack(state(pos=(0.0, 0.0, 0.3)), state(pos=(0.0, 0.0, 0.2)), state(pos=(0.01, 0.0, 0.3)))
    ts = task.init_state(LAYOUT, stack(*[state(pos=(0.0, 0.0, 0.3))] * 3), np.zeros(2), RNG)
    assert task.terminated(LAYOUT, s, ts).tolist() == [False, True, False]
    obs = task.observe(LAYOUT, s, ts, np.zeros((3, 2)))
    assert obs.shape == (3, 2 + 2 + 3 + 4 + 4 + 3 + 3)
    total, terms = task.reward(LAYOUT, s, ts, np.zeros((3, 2)), np.zeros((3, 2)))
    assert total.shape == (3,) and all(v.shape == (3,) for v in terms.values())


def test_fitness_counts_rotation_in_hand_only():
    task = load("rotate")
    ts = _start(task)
    in_hand = state(pos=(0.01, 0.0, 0.3), angvel_body=(0.0, 0.0, 1.5))
    falling = state(pos=(0.01, 0.0, 0.2), angvel_body=(0.0, 0.0, 9.0))  # 10 cm below: dropped
    both = {k: np.repeat(v, 2, axis=0) for k, v in ts.items()}
    rate = task.fitness_rate(LAYOUT, stack(in_hand, falling), both)
    assert rate.tolist() == [1.5, 0.0]
    assert task.fitness_from_integral(np.array([45.0]), 30.0)[0] == 1.5  # net rotation / window
