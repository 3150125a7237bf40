"""``morpho train`` / ``morpho replay``: bad input is one line and exit 2; a replay page from a run."""

from __future__ import annotations

import re

import numpy as np
import pytest

from app.cli import main
from backend.simulation._replay import NAMESPACE_URLS, Recorder
from backend.simulation._vecenv import TaskVecEnv
from tests.simulation.learn_tiny_task import TinyTask


def _run(argv: list[str]) -> int:
    """The exit code of ``morpho argv`` (argparse's usage errors exit through SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code)


def _err(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "missing.json", "--task", "rotate", "--out", "OUT"], "no such file"),
        (["train", "missing.json", "--task", "spin", "--out", "OUT"], "unknown task 'spin'"),
        (["train", "d.json", "--task", "rotate", "--out", "OUT", "--preset", "medium"], "invalid choice"),
        (["train", "d.json", "--task", "rotate", "--out", "OUT", "--iterations", "0"], "must be > 0"),
        (["train", "d.json", "--task", "rotate", "--out", "OUT", "--resume"], "holds no run to resume"),
        (["replay", "nowhere", "--out", "r.html"], "no such run directory"),
        (["replay", "RUN", "--out", "r.txt"], "must name an .html file"),
        (["replay", "RUN", "--out", "r.html"], "has no replay.npz"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / "RUN").mkdir()
    argv = [str(tmp_path / a) if a in ("OUT", "RUN", "d.json", "missing.json") else a for a in argv]
    assert _run(argv) == 2
    assert message in _err(capsys)


def test_an_existing_run_needs_resume(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "config.json").write_text("{}")
    (tmp_path / "d.json").write_text("{}")
    assert _run(["train", str(tmp_path / "d.json"), "--task", "rotate", "--out", str(tmp_path / "run")]) == 2
    assert "pass --resume" in _err(capsys)


def test_replay_writes_an_offline_page(tmp_path, capsys):
    env = TaskVecEnv(TinyTask(), num_envs=1, nthread=1, auto_reset=False)
    rec = Recorder(env)
    for _ in range(5):
        env.step(np.ones((1, 2)))
        rec.capture()
    rec.finish().save(tmp_path / "run")
    assert main(["replay", str(tmp_path / "run"), "--out", str(tmp_path / "r.html")]) == 0
    page = (tmp_path / "r.html").read_text()
    assert set(re.findall(r"https?://[^\s\"'<>)]*", page)) <= NAMESPACE_URLS
    assert "wrote" in capsys.readouterr().out
