from __future__ import annotations

import csv
import json
import os
import signal
import threading

import pytest

from backend.jobs import RunDir, StopOnSigterm, atomic_write, atomic_write_text

FIELDS = ("step", "loss", "lr")


def test_config_round_trips_and_is_rewritten_whole(tmp_path):
    run = RunDir(tmp_path / "run", metric_fields=FIELDS)
    run.write_config({"b": 2, "a": {"x": [1, 2]}})
    assert run.read_config() == {"a": {"x": [1, 2]}, "b": 2}
    run.write_config('{"already": "json"}\n\n')
    assert run.config_path.read_text() == '{"already": "json"}\n'
    assert sorted(os.listdir(run.path)) == ["config.json"]  # no temporary file left


def test_metrics_append_then_resume_truncates_rows_after_the_checkpoint_step(tmp_path):
    run = RunDir(tmp_path, metric_fields=FIELDS)
    with run.metrics() as log:
        for step in (10, 20, 30, 40):
            log.write({"step": step, "loss": 1 / step, "lr": 0.1})
    assert run.truncate_metrics(25) == 2
    assert [r["step"] for r in run.read_metrics()] == [10.0, 20.0]
    with run.metrics() as log:  # appending to the truncated file writes no second header
        log.write({"step": 30, "loss": 0.5, "lr": 0.1})
    lines = run.metrics_path.read_text().splitlines()
    assert lines[0] == "step,loss,lr" and len(lines) == 4
    assert run.truncate_metrics(30) == 0  # nothing after step 30: the file is left alone
    assert run.read_metrics()[-1] == {"step": 30.0, "loss": 0.5, "lr": 0.1}


def test_truncate_upgrades_an_old_header_with_new_columns_as_zero(tmp_path):
    (tmp_path / "metrics.csv").write_text("step,loss\n10,0.5\n20,0.4\n")
    run = RunDir(tmp_path, metric_fields=FIELDS)
    assert run.truncate_metrics(100) == 0
    with run.metrics_path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows == [{"step": "10", "loss": "0.5", "lr": "0"}, {"step": "20", "loss": "0.4", "lr": "0"}]


def test_truncate_without_a_file_and_bad_fields(tmp_path):
    assert RunDir(tmp_path, metric_fields=FIELDS).truncate_metrics(5) == 0
    with pytest.raises(ValueError, match="step column"):
        RunDir(tmp_path, metric_fields=())


def test_checkpoints_are_replaced_atomically_and_a_failed_write_keeps_the_old_one(tmp_path):
    run = RunDir(tmp_path, metric_fields=FIELDS, checkpoint_name="ck.bin")
    assert not run.has_checkpoint() and run.load_checkpoint_json() is None
    run.save_checkpoint(lambda p: p.write_bytes(b"one"))
    assert run.checkpoint_path.read_bytes() == b"one"

    def broken(p):
        p.write_bytes(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        run.save_checkpoint(broken)
    assert run.checkpoint_path.read_bytes() == b"one"
    run.save_checkpoint(lambda p: p.write_bytes(b"two"))
    assert run.checkpoint_path.read_bytes() == b"two"
    assert not (tmp_path / "ck.bin.tmp").exists()
    atomic_write_text(tmp_path / "deep" / "x.txt", "é")
    assert (tmp_path / "deep" / "x.txt").read_text(encoding="utf-8") == "é"
    assert atomic_write(tmp_path / "y", lambda p: p.write_text("y")) == tmp_path / "y"


def test_json_checkpoint_round_trip(tmp_path):
    run = RunDir(tmp_path, metric_fields=FIELDS, checkpoint_name="state.json")
    run.save_checkpoint_json({"generation": 3, "best": [0.5, 1.5]})
    assert run.has_checkpoint()
    assert (
        json.loads(run.checkpoint_path.read_text())
        == run.load_checkpoint_json()
        == {
            "generation": 3,
            "best": [0.5, 1.5],
        }
    )


def test_sigterm_becomes_a_flag_inside_and_is_restored_after():
    before = signal.getsignal(signal.SIGTERM)
    with StopOnSigterm() as stop:
        assert not stop.requested
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested  # the handler ran; the process lives on
    assert signal.getsignal(signal.SIGTERM) is before
    stop = StopOnSigterm()
    stop.request()
    assert stop.requested


def test_sigterm_off_the_main_thread_only_offers_the_flag():
    got = []

    def run():
        with StopOnSigterm() as stop:
            got.append(stop.requested)

    t = threading.Thread(target=run)
    t.start()
    t.join()
    assert got == [False]
