"""Training: the schedule, exact resume after interruption, run-directory rules."""

from __future__ import annotations

import csv
import json

import pytest
import torch

from backend.genome import GenomeConfig, get_config, train
from backend.genome._train import lr_factor


def test_lr_schedule_by_hand():
    # 10 steps, 20 % warm-up = 2 steps: 1/2, 2/2, then cosine over the 8 remaining steps.
    f = [lr_factor(s, 10, 0.2) for s in range(11)]
    assert f[0] == pytest.approx(0.5) and f[1] == pytest.approx(1.0)
    assert f[2] == pytest.approx(1.0)  # cos(0)
    assert f[6] == pytest.approx(0.5)  # halfway through the cosine
    assert f[10] == pytest.approx(0.0, abs=1e-12)  # reaches zero at the planned end
    assert all(a >= b for a, b in zip(f[2:], f[3:], strict=False))


def _rows(path):
    with path.open() as fh:
        return [
            {k: v for k, v in r.items() if k not in ("samples_per_s", "train_seconds")}
            for r in csv.DictReader(fh)
        ]


def test_resume_equals_uninterrupted_run(tiny_data, tmp_path):
    cfg = get_config("tiny")
    straight = train(cfg, tmp_path / "a", data_root=tiny_data, progress=False)
    assert straight.finished and straight.step == cfg.train.steps
    # The same run killed twice (after 2 and 4 steps) and resumed each time.
    first = train(cfg, tmp_path / "b", data_root=tiny_data, progress=False, max_steps=2)
    assert not first.finished and first.step == 2
    train(cfg, tmp_path / "b", data_root=tiny_data, progress=False, resume=True, max_steps=2)
    resumed = train(cfg, tmp_path / "b", data_root=tiny_data, progress=False, resume=True)
    assert resumed.finished and resumed.step == cfg.train.steps
    a = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=True)
    for k in a["model"]:
        assert torch.equal(a["model"][k], b["model"][k]), k
    assert a["scheduler"] == b["scheduler"]
    assert _rows(tmp_path / "a" / "metrics.csv") == _rows(tmp_path / "b" / "metrics.csv")
    assert len(_rows(tmp_path / "a" / "metrics.csv")) == cfg.train.steps
    saved = GenomeConfig.from_dict(json.loads((tmp_path / "b" / "config.json").read_text()))
    assert saved == cfg


def test_metrics_logged_after_the_checkpoint_are_dropped_on_resume(tiny_data, tmp_path):
    cfg = get_config("tiny")
    train(cfg, tmp_path / "r", data_root=tiny_data, progress=False, max_steps=3)
    # Simulate a kill after logging step 4 but before its checkpoint: a stray row.
    with (tmp_path / "r" / "metrics.csv").open("a") as fh:
        fh.write("4,0.5,0.1,9,9,9,0,0,0,0,0,0\n")
    train(cfg, tmp_path / "r", data_root=tiny_data, progress=False, resume=True)
    steps = [int(r["step"]) for r in _rows(tmp_path / "r" / "metrics.csv")]
    assert steps == list(range(1, cfg.train.steps + 1))


def test_run_directory_rules(tiny_data, tmp_path, tiny_run):
    with pytest.raises(ValueError, match="already holds a run"):
        train(get_config("tiny"), tiny_run, data_root=tiny_data, progress=False)
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        train(get_config("tiny"), tmp_path / "empty", data_root=tiny_data, progress=False, resume=True)
    wrong = get_config("tiny").replace(data={"resolution": 24})
    with pytest.raises(ValueError, match="voxelised at 16"):
        train(wrong, tmp_path / "w", data_root=tiny_data, progress=False)
