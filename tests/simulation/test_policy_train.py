"""Policy training runs: files, seeded reproduction, resume, the noiseless fitness replay."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from backend.simulation._policy_train import ResumeMismatchError, RunExistsError, train_task
from backend.simulation._presets import QUICK
from tests.simulation.learn_tiny_task import TinyTask

TINY = QUICK.replace(
    name="tiny",
    num_envs=6,
    num_steps_per_env=8,
    rnn_hidden_dim=16,
    hidden_dims=(32,),
    num_mini_batches=1,
    num_learning_epochs=2,
    fitness_envs=3,
    save_interval=2,
    physics_threads=1,
)


def _rows(path):
    with (path / "metrics.csv").open() as fh:
        return list(csv.DictReader(fh))


def _task():
    return TinyTask(episode_steps=20, fitness_steps=30)


def test_a_run_writes_every_file_and_a_noiseless_fitness(tmp_path):
    res = train_task(_task(), TINY, tmp_path / "run", seed=0, iterations=3)
    d = tmp_path / "run"
    for name in (
        "config.json",
        "checkpoint.pt",
        "metrics.csv",
        "policy.pt",
        "fitness.json",
        "replay.npz",
        "scene.mjb",
    ):
        assert (d / name).is_file(), name
    assert any((d / "tensorboard").glob("events.out.tfevents.*"))
    rows = _rows(d)
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]
    assert [int(r["env_steps"]) for r in rows] == [48, 96, 144]
    cfg = json.loads((d / "config.json").read_text())
    assert cfg["preset"]["num_envs"] == 6 and cfg["env"]["decimation"] == 8 and cfg["iterations"] == 3
    fit = json.loads((d / "fitness.json").read_text())
    assert fit["fitness"] == pytest.approx(res.fitness)
    assert fit["fitness"] == pytest.approx(np.mean(fit["replay"]["per_env"]))
    assert fit["replay"]["window_s"] == pytest.approx(30 * 8 / 240)
    assert set(res.terms) == {"cube_spin", "action_rate"}
    # the replay has no exploration noise: the same policy replayed twice gives the same fitness
    res2 = train_task(_task(), TINY, d, resume=True, seed=0, iterations=3)
    assert res2.fitness == res.fitness and res2.details["resumed_from"] == 2
    assert len(_rows(d)) == 3


def test_seeded_runs_reproduce(tmp_path):
    a = train_task(_task(), TINY, tmp_path / "a", seed=4, iterations=2)
    b = train_task(_task(), TINY, tmp_path / "b", seed=4, iterations=2)
    train_task(_task(), TINY, tmp_path / "c", seed=5, iterations=2)

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    assert strip(_rows(tmp_path / "a")) == strip(_rows(tmp_path / "b"))
    assert a.fitness == b.fitness
    sa = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=False)["actor_state_dict"]
    sb = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["actor_state_dict"]
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert strip(_rows(tmp_path / "a")) != strip(_rows(tmp_path / "c"))


def test_resume_continues_iterations_and_metrics(tmp_path):
    d = tmp_path / "run"
    train_task(_task(), TINY, d, seed=0, iterations=3)  # checkpoints after iterations 1 and 2
    # simulate a run killed after iteration 3 was logged but before its checkpoint:
    # rows past the checkpoint must be dropped on resume
    state = torch.load(d / "checkpoint.pt", weights_only=False)
    assert state["iter"] == 2
    with (d / "metrics.csv").open("a") as fh:
        fh.write("3" + ",0" * (len(_rows(d)[0]) - 1) + "\n")
    res = train_task(_task(), TINY, d, resume=True, seed=0, iterations=6)
    assert res.details["resumed_from"] == 2 and res.iterations == 6
    rows = _rows(d)
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2, 3, 4, 5]
    assert [int(r["env_steps"]) for r in rows][-1] == 6 * 48
    walls = [float(r["wall_s"]) for r in rows]
    assert walls == sorted(walls)  # the wall clock continues from the checkpoint's
    assert torch.load(d / "checkpoint.pt", weights_only=False)["iter"] == 5


def test_an_existing_run_is_not_overwritten_and_resume_must_match(tmp_path):
    d = tmp_path / "run"
    train_task(_task(), TINY, d, seed=0, iterations=1)
    with pytest.raises(RunExistsError):
        train_task(_task(), TINY, d, seed=0, iterations=1)
    with pytest.raises(ResumeMismatchError, match="seed"):
        train_task(_task(), TINY, d, resume=True, seed=1, iterations=1)


def test_the_policy_train_job_kind_runs_through_the_job_store(tmp_path):
    """A design the compiler rejects ends the job at once with the paper's -1000 result."""
    import backend.simulation._policy_train  # noqa: F401  (registers policy.train)
    from backend.design import sample_designs
    from backend.jobs import JobStore, ThreadExecutor, Worker, registered_kinds

    assert "policy.train" in registered_kinds()
    # the first design of seed 7's stream reaches outside the grid (a compile rejection)
    design = next(iter(sample_designs(1, seed=7))).to_dict()
    store = JobStore(tmp_path / "jobs.sqlite")
    job = store.submit("policy.train", {"design": design, "task": "rotate"})
    with ThreadExecutor(1) as ex:
        Worker(store, executor=ex, max_cpu_jobs=1, poll_s=0.01).run(until_idle=True)
    done = store.get(job.id)
    assert done.state == "done", done.error
    assert done.result["fitness"] == -1000.0 and done.result["stage"] == "compile"
