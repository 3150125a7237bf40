"""PPO with rsl-rl (``rsl-rl-lib==6.1.0``) on a :class:`~backend.simulation._vecenv.TaskVecEnv`.

The policy and the value function are rsl-rl ``RNNModel``\\ s: one GRU layer, then an MLP,
sizes from a :class:`~backend.simulation._presets.PolicyPreset` (the paper: GRU 256 +
MLP 512-256-128, ELU). The actor reads the ``policy`` observation group and the critic the
``critic`` group (privileged state, as the paper trains in simulation). Actions are a
Gaussian around the actor's output, clipped to the task's [-1, 1] range by the env adapter.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from backend.simulation._presets import PolicyPreset
from backend.simulation._vecenv import TaskVecEnv, env_info

RSL_RL_VERSION = "6.1.0"
"""The rsl-rl-lib release whose API this module uses (pinned in pyproject.toml)."""


def rsl_rl_train_cfg(preset: PolicyPreset) -> dict[str, Any]:
    """The rsl-rl ``train_cfg`` of ``preset`` (``OnPolicyRunner``'s second argument)."""
    model = {
        "class_name": "RNNModel",
        "rnn_type": "gru",
        "rnn_hidden_dim": preset.rnn_hidden_dim,
        "rnn_num_layers": 1,
        "hidden_dims": list(preset.hidden_dims),
        "activation": preset.activation,
        "obs_normalization": preset.obs_normalization,
    }
    return {
        "num_steps_per_env": preset.num_steps_per_env,
        # Checkpoints are written by the run (atomically, with the env's RNG); rsl-rl's own
        # periodic saves are switched off in _Runner.save.
        "save_interval": preset.save_interval,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "logger": "tensorboard",
        "check_for_nan": True,
        "actor": {
            **model,
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": preset.init_noise_std,
                "std_type": "scalar",
            },
        },
        "critic": dict(model),
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": preset.num_learning_epochs,
            "num_mini_batches": preset.num_mini_batches,
            "clip_param": preset.clip_param,
            "gamma": preset.gamma,
            "lam": preset.lam,
            "value_loss_coef": preset.value_loss_coef,
            "entropy_coef": preset.entropy_coef,
            "learning_rate": preset.learning_rate,
            "max_grad_norm": preset.max_grad_norm,
            "use_clipped_value_loss": True,
            "schedule": preset.schedule,
            "desired_kl": preset.desired_kl,
            "use_mixed_precision": preset.mixed_precision,
        },
    }


class IterationStats:
    """Sums of one iteration's transitions, read and cleared by the run after each iteration."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.steps = 0
        """Transitions (environments × control steps) summed."""
        self.reward = 0.0
        self.terms: dict[str, float] = {}
        self.fitness_progress = 0.0
        self.episodes_ended = 0
        self.terminated = 0
        self.physics_failed = 0

    def means(self) -> dict[str, float]:
        """Per-transition means: ``reward``, ``reward/<term>``, ``fitness_progress``; and counts."""
        n = max(self.steps, 1)
        out = {"reward": self.reward / n}
        out.update({f"reward/{k}": v / n for k, v in self.terms.items()})
        out["fitness_progress"] = self.fitness_progress / n
        out["episodes_ended"] = float(self.episodes_ended)
        out["terminated"] = float(self.terminated)
        out["physics_failed"] = float(self.physics_failed)
        return out


class RslRlVecEnv(VecEnv):
    """rsl-rl ``VecEnv`` over a :class:`TaskVecEnv` (torch tensors on the CPU).

    Observations are a ``TensorDict`` with the groups ``policy`` ((num_envs, d_policy)) and
    ``critic`` ((num_envs, d_critic)); ``extras["time_outs"]`` marks time-outs (PPO
    bootstraps them) and ``extras["log"]`` carries the mean of every weighted reward term
    as ``Reward/<term>``, which rsl-rl writes to TensorBoard each iteration.
    """

    def __init__(self, env: TaskVecEnv) -> None:
        self.env = env
        self.num_envs = env.num_envs
        self.num_actions = env.num_actions
        self.max_episode_length = int(env.task.episode_steps)
        self.device = "cpu"
        self.cfg: dict[str, Any] = env_info(env)
        self.episode_length_buf = torch.zeros(env.num_envs, dtype=torch.long)
        self.stats = IterationStats()

    def get_observations(self) -> TensorDict:
        return TensorDict(
            {
                "policy": torch.from_numpy(self.env.obs_policy.copy()),
                "critic": torch.from_numpy(self.env.obs_critic.copy()),
            },
            batch_size=[self.num_envs],
        )

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        # Gaussian samples are unbounded; the task's actions lie in [-1, 1].
        a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -1.0, 1.0)
        out = self.env.step(a)
        self.episode_length_buf = torch.from_numpy(self.env.episode_step.copy())
        dones = out.terminated | out.truncated
        s = self.stats
        s.steps += self.num_envs
        s.reward += float(out.reward.sum())
        for k, v in out.terms.items():
            s.terms[k] = s.terms.get(k, 0.0) + float(v.sum())
        s.fitness_progress += float(out.fitness_progress.sum())
        s.episodes_ended += int(dones.sum())
        s.terminated += int(out.terminated.sum())
        s.physics_failed += int(out.physics_failed.sum())
        log: dict[str, Any] = {f"Reward/{k}": float(v.mean()) for k, v in out.terms.items()}
        log["Episode/fitness_progress"] = float(out.fitness_progress.mean())
        extras = {"time_outs": torch.from_numpy(out.truncated.copy()), "log": log}
        return (
            self.get_observations(),
            torch.from_numpy(out.reward.astype(np.float32)),
            torch.from_numpy(dones.astype(np.int64)),
            extras,
        )


class _Runner(OnPolicyRunner):
    """``OnPolicyRunner`` whose own ``model_<it>.pt`` saves are off: the run checkpoints itself."""

    def save(self, path: str, infos: dict | None = None) -> None:
        pass


def make_runner(
    env: TaskVecEnv,
    preset: PolicyPreset,
    *,
    log_dir: str | None = None,
    console: io.TextIOBase | None = None,
) -> tuple[OnPolicyRunner, RslRlVecEnv]:
    """An rsl-rl PPO runner on ``env`` with ``preset``'s numbers.

    ``log_dir``: where rsl-rl writes TensorBoard events (None: no logging). rsl-rl prints
    the models and a block per iteration to stdout; they go to ``console`` (discarded when
    None).
    """
    torch.set_num_threads(preset.torch_threads)
    rsl_env = RslRlVecEnv(env)
    with contextlib.redirect_stdout(console or io.StringIO()):
        runner = _Runner(rsl_env, rsl_rl_train_cfg(preset), log_dir=log_dir, device="cpu")
    # rsl-rl would store a git diff of the repository around its install (here: the project).
    runner.logger.git_status_repos = []
    return runner, rsl_env


def learn(
    runner: OnPolicyRunner,
    iterations: int,
    *,
    on_iteration: Callable[[int, dict[str, float], dict[str, float]], None] | None = None,
    console: io.TextIOBase | None = None,
) -> None:
    """Run ``iterations`` PPO iterations, calling ``on_iteration(it, losses, stats)`` after each."""
    if on_iteration is not None:
        runner.iteration_callbacks = [lambda _r, it, losses, stats: on_iteration(it, losses, stats)]
    with contextlib.redirect_stdout(console or io.StringIO()):
        runner.learn(num_learning_iterations=iterations)


def training_state(runner: OnPolicyRunner) -> dict[str, Any]:
    """Everything a checkpoint needs besides the env: models, optimizer, iteration, torch RNG."""
    state = runner.alg.save()
    state["iter"] = runner.current_learning_iteration
    state["torch_rng"] = torch.get_rng_state()
    return state


def load_training_state(runner: OnPolicyRunner, state: dict[str, Any]) -> None:
    """Inverse of :func:`training_state`."""
    runner.alg.load(state, None, strict=True)
    runner.current_learning_iteration = state["iter"]
    torch.set_rng_state(state["torch_rng"])
