"""The vectorised environment against a serial ``mj_step`` loop, resets, reward terms, backends."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from backend.simulation._vecenv import (
    BackendUnavailableError,
    BatchTask,
    TaskVecEnv,
    cuda_available,
    decimation_of,
    resolve_backend,
)
from tests.simulation.learn_tiny_task import TinyTask


def test_tiny_task_is_a_batch_task():
    assert isinstance(TinyTask(), BatchTask)


def test_decimation_from_the_physics_dt():
    assert decimation_of(1 / 30, 1 / 240) == 8
    assert decimation_of(1 / 30, 0.004) == 8  # 8.33 rounds to 8: the env reports 32 ms
    assert decimation_of(1 / 30, 0.05) == 1
    env = TaskVecEnv(TinyTask(), num_envs=2, nthread=1)
    assert env.decimation == 8
    assert env.control_dt_s == pytest.approx(8 / 240, abs=1e-15)
    with pytest.raises(ValueError):
        decimation_of(0.0, 0.004)


def test_matches_a_serial_mj_step_loop_bit_for_bit():
    task = TinyTask(episode_steps=10_000)
    env = TaskVecEnv(task, num_envs=5, nthread=2, seed=3)
    m = task.model
    datas = []
    for i in range(env.num_envs):
        d = mujoco.MjData(m)
        d.qpos[:] = env.qpos[i]
        d.qvel[:] = env.qvel[i]
        d.ctrl[:] = env.ctrl[i]
        mujoco.mj_forward(m, d)
        datas.append(d)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange.T
    for _ in range(25):
        a = rng.uniform(-1, 1, size=(env.num_envs, m.nu))
        out = env.step(a)
        assert not out.terminated.any() and not out.truncated.any()
        for i, d in enumerate(datas):
            d.ctrl[:] = (hi + lo) / 2 + (hi - lo) / 2 * a[i]
            for _ in range(env.decimation):
                mujoco.mj_step(m, d)
            np.testing.assert_array_equal(env.qpos[i], d.qpos)
            np.testing.assert_array_equal(env.qvel[i], d.qvel)
    # the joints moved and the cube sat on the floor, so contact dynamics were compared too
    assert np.abs(env.qpos[:, 0:2]).max() > 0.02
    assert all(d.ncon >= 4 for d in datas)


def test_reward_is_the_weighted_sum_of_the_terms():
    env = TaskVecEnv(TinyTask(), num_envs=3, nthread=1)
    a = np.array([[0.5, -0.5], [1.0, 0.0], [0.0, 0.0]])
    out = env.step(a)
    # action_rate from a zero previous action: Σ a², weighted -0.01
    np.testing.assert_allclose(out.terms["action_rate"], [-0.01 * 0.5, -0.01 * 1.0, 0.0])
    np.testing.assert_allclose(out.terms["cube_spin"], env.qvel[:, 2 + 5])
    np.testing.assert_array_equal(out.reward, out.terms["cube_spin"] + out.terms["action_rate"])


def test_time_outs_reset_only_the_envs_that_ran_out():
    task = TinyTask(episode_steps=3)
    env = TaskVecEnv(task, num_envs=4, nthread=1)
    env.episode_step[:] = [0, 1, 2, 0]
    out = env.step(np.zeros((4, 2)))
    np.testing.assert_array_equal(out.truncated, [False, False, True, False])
    np.testing.assert_array_equal(env.episode_step, [1, 2, 0, 1])


def test_terminated_envs_are_reset_to_a_fresh_start():
    task = TinyTask(episode_steps=1000)
    env = TaskVecEnv(task, num_envs=3, nthread=1, seed=1)
    cube_z = task.model.joint("cube_free").qposadr[0] + 2
    env.step(np.zeros((3, 2)))
    env.qpos[1, cube_z] = -0.5  # env 1 drops its cube below the floor
    env.batch.forward([1])
    out = env.step(np.zeros((3, 2)))
    np.testing.assert_array_equal(out.terminated, [False, True, False])
    assert env.qpos[1, cube_z] == pytest.approx(0.03, abs=1e-9)  # back at the start height
    np.testing.assert_array_equal(env.episode_step, [2, 0, 2])


def test_fitness_mode_never_resets():
    task = TinyTask(episode_steps=2)
    env = TaskVecEnv(task, num_envs=2, nthread=1, auto_reset=False)
    for _ in range(5):
        out = env.step(np.zeros((2, 2)))
        assert not out.truncated.any()
    np.testing.assert_array_equal(env.episode_step, [5, 5])


def test_seeded_resets_reproduce():
    a = TaskVecEnv(TinyTask(), num_envs=4, nthread=1, seed=7)
    b = TaskVecEnv(TinyTask(), num_envs=4, nthread=1, seed=7)
    c = TaskVecEnv(TinyTask(), num_envs=4, nthread=1, seed=8)
    np.testing.assert_array_equal(a.qpos, b.qpos)
    assert not np.array_equal(a.qpos, c.qpos)


def test_bad_actions_and_sizes_are_refused():
    env = TaskVecEnv(TinyTask(), num_envs=2, nthread=1)
    with pytest.raises(ValueError, match="action must be"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="num_envs"):
        TaskVecEnv(TinyTask(), num_envs=0)


@pytest.mark.skipif(cuda_available(), reason="this check is for machines without CUDA")
def test_warp_backend_is_refused_with_the_reason_on_a_cpu_machine():
    assert resolve_backend("auto") == "cpu"
    with pytest.raises(BackendUnavailableError, match="CUDA device"):
        resolve_backend("warp")
    with pytest.raises(BackendUnavailableError):
        TaskVecEnv(TinyTask(), num_envs=1, backend="warp")
    with pytest.raises(ValueError, match="unknown physics backend"):
        resolve_backend("gpu")  # type: ignore[arg-type]
