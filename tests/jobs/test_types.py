from __future__ import annotations

import math

import pytest

from backend.jobs import InvalidJobId, Job, JobEvent, Progress, UnknownJob, check_job_id
from backend.jobs._types import new_job_id


def test_new_ids_pass_the_check_and_differ():
    ids = {new_job_id() for _ in range(200)}
    assert len(ids) == 200
    assert all(check_job_id(i) == i for i in ids)


@pytest.mark.parametrize(
    "bad",
    [
        "",
        "../../etc/passwd",
        "0" * 31,
        "0" * 33,
        "A" * 32,  # upper case: one spelling per id
        "g" * 32,
        "0" * 31 + "/",
        "0" * 16 + "\x00" + "0" * 15,
        "%2e%2e%2f" + "0" * 23,
        "0" * 10_000,
        None,
        12,
        b"0" * 32,
    ],
)
def test_malformed_ids_are_refused_with_one_clean_error(bad):
    with pytest.raises(InvalidJobId, match="malformed job id") as info:
        check_job_id(bad)
    assert isinstance(info.value, ValueError)
    assert len(str(info.value)) < 120


def test_unknown_job_prints_its_message_not_a_repr():
    assert str(UnknownJob("no job abc")) == "no job abc"
    assert isinstance(UnknownJob("x"), KeyError)


@pytest.mark.parametrize("fraction", [-0.01, 1.01, math.nan, math.inf, "0.5", True, None])
def test_progress_fraction_must_be_a_number_in_unit_interval(fraction):
    with pytest.raises(ValueError, match="fraction"):
        Progress("s", fraction)


def test_progress_and_job_round_trip_to_dicts():
    p = Progress("compile", 0.25, "1/4")
    assert p.to_dict() == {"stage": "compile", "fraction": 0.25, "message": "1/4"}
    assert Progress(**p.to_dict()) == p
    ev = JobEvent(id=3, job_id="a" * 32, type="log", payload={"line": "x"}, time=1.5)
    assert ev.to_dict() == {"id": 3, "job_id": "a" * 32, "type": "log", "payload": {"line": "x"}, "time": 1.5}
    assert set(Job.__dataclass_fields__) >= {
        "id",
        "state",
        "progress",
        "result",
        "error",
        "attempts",
        "run_dir",
    }
