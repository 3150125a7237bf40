"""The rsl-rl configuration of a preset, the VecEnv adapter, and the installed rsl-rl version."""

from __future__ import annotations

from importlib.metadata import version

import numpy as np
import torch

from backend.simulation._ppo import RSL_RL_VERSION, RslRlVecEnv, make_runner, rsl_rl_train_cfg
from backend.simulation._presets import FULL, QUICK
from backend.simulation._vecenv import TaskVecEnv
from tests.simulation.learn_tiny_task import TinyTask


def test_the_installed_rsl_rl_is_the_pinned_one():
    assert version("rsl-rl-lib") == RSL_RL_VERSION


def test_full_preset_maps_to_the_papers_gru_and_ppo():
    cfg = rsl_rl_train_cfg(FULL)
    for net in ("actor", "critic"):
        m = cfg[net]
        assert (m["class_name"], m["rnn_type"], m["rnn_hidden_dim"], m["rnn_num_layers"]) == (
            "RNNModel",
            "gru",
            256,
            1,
        )
        assert (m["hidden_dims"], m["activation"]) == ([512, 256, 128], "elu")
    assert "distribution_cfg" in cfg["actor"] and "distribution_cfg" not in cfg["critic"]
    alg = cfg["algorithm"]
    assert (alg["learning_rate"], alg["desired_kl"], alg["value_loss_coef"], alg["entropy_coef"]) == (
        5e-4,
        0.02,
        4.0,
        0.0,
    )
    assert (alg["num_learning_epochs"], alg["num_mini_batches"], alg["max_grad_norm"]) == (5, 1, 1.0)
    assert cfg["num_steps_per_env"] == 32
    assert cfg["obs_groups"] == {"actor": ["policy"], "critic": ["critic"]}


def test_adapter_speaks_rsl_rl_and_builds_the_models():
    env = TaskVecEnv(TinyTask(episode_steps=2), num_envs=3, nthread=1)
    torch.manual_seed(0)
    p = QUICK.replace(num_envs=3, rnn_hidden_dim=8, hidden_dims=(16,))
    runner, renv = make_runner(env, p)
    assert isinstance(renv, RslRlVecEnv)
    obs = renv.get_observations()
    assert obs["policy"].shape == (3, 7) and obs["critic"].shape == (3, 17)
    # the paper's recurrent actor: a GRU in front of the MLP
    assert isinstance(runner.alg.actor.rnn.rnn, torch.nn.GRU) and runner.alg.actor.rnn.rnn.hidden_size == 8
    big = torch.full((3, 2), 5.0)  # unbounded Gaussian samples are clipped to the [-1, 1] range
    _, rew, dones, extras = renv.step(big)
    np.testing.assert_array_equal(env.ctrl, np.tile(env.task.model.actuator_ctrlrange[:, 1], (3, 1)))
    assert rew.dtype == torch.float32 and rew.shape == (3,)
    assert set(extras["log"]) == {"Reward/cube_spin", "Reward/action_rate", "Episode/fitness_progress"}
    _, _, dones, extras = renv.step(big)
    assert dones.tolist() == [1, 1, 1] and extras["time_outs"].tolist() == [True, True, True]
    assert renv.stats.steps == 6 and renv.stats.episodes_ended == 3
