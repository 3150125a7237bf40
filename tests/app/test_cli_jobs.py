"""``morpho jobs`` and ``morpho worker``: output, exit codes, bad input, SIGTERM."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import tests.jobs._kinds  # noqa: F401 (registers the test job kinds)
from app.cli import main
from backend.jobs import JobStore
from tests.jobs._kinds import read_steps

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def store(tmp_path) -> JobStore:
    return JobStore(tmp_path / "jobs.sqlite")


def _run(store: JobStore, *argv: str) -> int:
    return main([*argv, "--store", str(store.path)])


def test_worker_runs_the_queue_then_list_and_show_report_it(store, capsys):
    echo = store.submit("test.echo", {"x": 1})
    fail = store.submit("test.fail", {"message": "bad gear"})
    assert _run(store, "worker", "--executor", "thread", "--until-idle") == 0
    err = capsys.readouterr().err
    assert f"running {echo.id} test.echo (attempt 1) on thread" in err and f"failed {fail.id}" in err
    assert _run(store, "jobs", "list") == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["id", "kind", "state", "progress", "tries", "age"]
    assert out[1].split()[:5] == [fail.id, "test.fail", "failed", "-", "1"]
    assert out[2].split()[:5] == [echo.id, "test.echo", "done", "100%", "1"]
    assert _run(store, "jobs", "list", "--state", "failed", "--json") == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(r["id"], r["error"]) for r in rows] == [(fail.id, "RuntimeError: bad gear")]
    assert _run(store, "jobs", "show", echo.id) == 0
    shown = capsys.readouterr().out
    assert f"{echo.id}  test.echo  done  attempts 1" in shown and '"params": {"x": 1}' in shown
    assert _run(store, "jobs", "show", fail.id, "--json") == 0
    assert json.loads(capsys.readouterr().out)["error"] == "RuntimeError: bad gear"


def test_cancel_and_retry_follow_the_state_machine(store, capsys):
    job = store.submit("test.echo")
    assert _run(store, "jobs", "cancel", job.id) == 0
    assert capsys.readouterr().out.strip() == f"{job.id} cancelled"
    assert _run(store, "jobs", "cancel", job.id) == 2
    assert "already cancelled; nothing to cancel" in capsys.readouterr().err
    assert _run(store, "jobs", "retry", job.id) == 0
    assert "queued again" in capsys.readouterr().out
    assert _run(store, "jobs", "retry", job.id) == 2
    assert "only failed or cancelled jobs can be retried" in capsys.readouterr().err
    assert store.get(job.id).state == "queued"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["jobs", "show", "../../etc/passwd"], "malformed job id"),
        (["jobs", "cancel", "0" * 31 + "G"], "malformed job id"),
        (["jobs", "retry", "0" * 32], "no job 00000000000000000000000000000000"),
        (["jobs", "show", "f" * 32], "no job ffffffffffffffffffffffffffffffff"),
    ],
)
def test_bad_ids_are_one_line_errors_with_exit_2(store, capsys, argv, message):
    assert _run(store, *argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("morpho: error: ") and message in err and err.count("\n") == 1


def test_missing_or_broken_store_files(tmp_path, capsys):
    missing = tmp_path / "none.sqlite"
    assert main(["jobs", "list", "--store", str(missing)]) == 0
    assert capsys.readouterr().out.strip() == f"no jobs (no store at {missing})"
    assert main(["jobs", "show", "0" * 32, "--store", str(missing)]) == 2
    assert "no job store here" in capsys.readouterr().err
    assert not missing.exists()
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database" * 100)
    assert main(["jobs", "list", "--store", str(junk)]) == 2
    assert "not a job store" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["worker", "--max-cpu-jobs", "0", "--store", str(junk)])
    assert info.value.code == 2
    assert main(["worker", "--executor", "thread", "--ray-address", "auto", "--store", str(missing)]) == 2
    assert "--ray-address needs --executor ray" in capsys.readouterr().err
    assert not missing.exists()


def test_sigterm_stops_the_worker_cleanly_and_the_job_waits_to_resume(store):
    job = store.submit("test.counter", {"n": 500, "sleep_s": 0.02})
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "worker", "--store", str(store.path), "--executor", "thread"],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
    )
    end = time.monotonic() + 60
    while len(read_steps(job.run_dir)) < 3:
        assert proc.poll() is None and time.monotonic() < end, "worker did not start the job"
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "SIGTERM: stopping" in err
    back = store.get(job.id)
    assert back.state == "queued" and back.attempts == 1
    assert 3 <= read_steps(job.run_dir)[-1][1] < 500
