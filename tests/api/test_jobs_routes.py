"""``/api/jobs`` and kit builds as jobs: follow live, reconnect, cancel, restart."""

from __future__ import annotations

import json
import threading
import time

import pytest
from fastapi.testclient import TestClient

from backend.api import create_app
from backend.jobs import JobStore
from backend.service import DesignService, ServiceConfig
from tests.api.fake_kits import FakeBuilder
from tests.factories import design, segment

TWO = design([[segment(), segment()]])  # two joints: the fake builds it
ONE = design([[segment()]])  # one joint: the fake rejects it


def _service(path, builder, *, worker: bool = True) -> DesignService:
    s = DesignService(ServiceConfig(resolution=32), build_kit=builder, jobs=JobStore(path))
    if worker:
        s.start_worker()
    return s


@pytest.fixture
def served(tmp_path):
    builder = FakeBuilder()
    service = _service(tmp_path / "jobs.sqlite", builder)
    yield TestClient(create_app(service)), service, builder
    service.close()


def _wait(client: TestClient, job_id: str, timeout_s: float = 30.0) -> dict:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        body = client.get(f"/api/jobs/{job_id}").json()
        if body["state"] in ("done", "failed", "cancelled"):
            return body
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} did not finish")


def _events(client: TestClient, job_id: str, *, last: int | None = None, stop_after: int | None = None):
    """(id, type, data) of the SSE stream until it ends (or ``stop_after`` events)."""
    headers = {} if last is None else {"Last-Event-ID": str(last)}
    out, cur = [], {}
    with client.stream("GET", f"/api/jobs/{job_id}/events", headers=headers) as r:
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
        for line in r.iter_lines():
            if line.startswith(("id:", "event:", "data:")):
                key, _, value = line.partition(": ")
                cur[key] = value
            elif line == "" and "event" in cur:
                if cur["event"] == "end":
                    return out
                out.append((int(cur["id"]), cur["event"], json.loads(cur["data"])))
                cur = {}
                if stop_after is not None and len(out) >= stop_after:
                    return out
            elif line == "":
                cur = {}
    return out


def test_a_kit_build_is_a_job(served):
    client, service, builder = served
    r = client.post("/api/kits", json={"design": TWO.to_dict()})
    assert r.status_code == 202
    job_id = r.json()["id"]
    job = _wait(client, job_id)
    assert job["kind"] == "kit.build" and job["state"] == "done" and job["attempts"] == 1
    assert job["result"]["rejected"] is False and job["result"]["zip"] == "kit.zip"
    # The job message is the store's Job, less its server-side fields, plus its events URL.
    stored = service.job(job_id).to_dict()
    for server_side in ("cpu", "worker", "run_dir"):
        del stored[server_side]
    assert job == {**stored, "events_url": f"/api/jobs/{job_id}/events"}
    kit = client.get(f"/api/kits/{job_id}").json()
    assert kit["state"] == "done" and kit["zip_url"] == f"/api/kits/{job_id}/zip"
    z = client.get(kit["zip_url"])
    assert z.status_code == 200 and z.content == b"PK-fake-kit:" + TWO.to_json().encode()
    listed = client.get("/api/jobs").json()
    assert [j["id"] for j in listed["jobs"]] == [job_id] and listed["counts"]["done"] == 1
    assert client.get("/api/jobs", params={"state": "queued"}).json()["jobs"] == []
    assert builder.calls == 1


def test_the_blocking_kit_route_is_a_job_too(served):
    client, _, builder = served
    r = client.post("/api/designs/kit", json={"design": TWO.to_dict()})
    assert r.status_code == 200 and r.content == b"PK-fake-kit:" + TWO.to_json().encode()
    (job,) = client.get("/api/jobs").json()["jobs"]
    assert job["kind"] == "kit.build" and job["state"] == "done" and builder.calls == 1
    r = client.post("/api/designs/kit", json={"design": ONE.to_dict()})
    assert r.status_code == 422 and "servo_not_enclosed" in r.json()["detail"]


def test_a_rejected_kit_job_names_its_reasons(served):
    client, _, _ = served
    job_id = client.post("/api/kits", json={"design": ONE.to_dict()}).json()["id"]
    _wait(client, job_id)
    kit = client.get(f"/api/kits/{job_id}").json()
    assert kit["state"] == "rejected" and kit["zip_url"] is None
    assert kit["reasons"] == [
        {"code": "servo_not_enclosed", "message": "a0_s0 is too thin for its servo", "parts": ["a0_s0"]}
    ]
    r = client.get(f"/api/kits/{job_id}/zip")
    assert r.status_code == 422 and "servo_not_enclosed" in r.json()["detail"]


def test_events_stream_in_order_and_a_reconnect_misses_nothing(served):
    client, _, _ = served
    job_id = client.post("/api/kits", json={"design": TWO.to_dict()}).json()["id"]
    head = _events(client, job_id, stop_after=2)  # a client that drops after two events
    rest = _events(client, job_id, last=head[-1][0])  # ... and comes back
    everything = _events(client, job_id)
    assert head + rest == everything
    ids = [e[0] for e in everything]
    assert ids == sorted(set(ids))
    states = [e[2]["payload"]["state"] for e in everything if e[1] == "state"]
    assert states[0] == "queued" and states[-1] == "done" and "running" in states
    stages = [e[2]["payload"]["stage"] for e in everything if e[1] == "progress"]
    assert stages == ["compile", "fit", "mesh"]
    # From any event on, a reconnect gives exactly what followed it.
    for k in range(len(everything)):
        assert _events(client, job_id, last=ids[k]) == everything[k + 1 :]


def test_cancel_and_bad_ids(served):
    client, service, _ = served
    done = client.post("/api/kits", json={"design": TWO.to_dict()}).json()["id"]
    _wait(client, done)
    r = client.post(f"/api/jobs/{done}/cancel")
    assert r.status_code == 409 and done in r.json()["detail"]
    unknown = "0" * 32
    for method, path in [
        ("GET", f"/api/jobs/{unknown}"),
        ("GET", f"/api/jobs/{unknown}/events"),
        ("POST", f"/api/jobs/{unknown}/cancel"),
        ("GET", f"/api/kits/{unknown}"),
        ("GET", f"/api/kits/{unknown}/zip"),
    ]:
        r = client.request(method, path)
        assert r.status_code == 404 and r.json()["detail"] == f"unknown job id '{unknown}'", path
    for bad in ["0123abcd", "..%2F..%2Fetc%2Fpasswd", "%2e%2e", "A" * 32, "0" * 31 + "g", "0" * 33, "%00"]:
        for path in (f"/api/jobs/{bad}", f"/api/kits/{bad}/zip", f"/api/jobs/{bad}/events"):
            r = client.get(path)
            assert 400 <= r.status_code < 500 and r.status_code != 405, (path, r.status_code)
            assert r.status_code in (404, 422) and "\n" not in r.json()["detail"]
    r = client.get(f"/api/jobs/{done}/events", headers={"Last-Event-ID": "-1"})
    assert r.status_code == 422 and "Last-Event-ID" in r.json()["detail"]
    assert client.get("/api/jobs", params={"state": "finished"}).status_code == 422
    assert client.get("/api/jobs", params={"limit": 0}).status_code == 422
    assert client.get("/api/jobs", params={"limit": "5"}).status_code == 200  # a query string is text


def test_cancel_a_running_kit_build(tmp_path):
    builder = FakeBuilder(stages=tuple(f"s{i}" for i in range(200)), pause_s=0.02)
    service = _service(tmp_path / "jobs.sqlite", builder)
    try:
        client = TestClient(create_app(service))
        job_id = client.post("/api/kits", json={"design": TWO.to_dict()}).json()["id"]
        end = time.monotonic() + 20
        while client.get(f"/api/jobs/{job_id}").json()["state"] != "running" and time.monotonic() < end:
            time.sleep(0.02)
        r = client.post(f"/api/jobs/{job_id}/cancel")
        assert r.status_code == 200 and r.json()["cancel_requested"] is True
        job = _wait(client, job_id)
        assert job["state"] == "cancelled"
        assert client.get(f"/api/kits/{job_id}/zip").status_code == 409
        assert client.post(f"/api/jobs/{job_id}/cancel").status_code == 409
    finally:
        service.close()


def test_a_kit_job_and_its_zip_survive_a_restart(tmp_path):
    path = tmp_path / "jobs.sqlite"
    first = _service(path, FakeBuilder())
    client = TestClient(create_app(first))
    job_id = client.post("/api/kits", json={"design": TWO.to_dict()}).json()["id"]
    before = _wait(client, job_id)
    zip_before = client.get(f"/api/kits/{job_id}/zip").content
    first.close()
    # A new process: a new engine and app on the same store, no worker, nothing cached.
    builder = FakeBuilder()
    second = _service(path, builder, worker=False)
    try:
        again = TestClient(create_app(second))
        assert again.get(f"/api/jobs/{job_id}").json() == before
        assert again.get(f"/api/kits/{job_id}").json()["state"] == "done"
        assert again.get(f"/api/kits/{job_id}/zip").content == zip_before
        assert builder.calls == 0  # nothing was rebuilt
    finally:
        second.close()


def test_a_kit_job_queued_before_a_restart_runs_after_it(tmp_path):
    path = tmp_path / "jobs.sqlite"
    first = _service(path, FakeBuilder(), worker=False)  # accepts the job, never runs it
    job_id = TestClient(create_app(first)).post("/api/kits", json={"design": TWO.to_dict()}).json()["id"]
    first.close()
    builder = FakeBuilder()
    second = _service(path, builder)
    try:
        job = _wait(TestClient(create_app(second)), job_id)
        assert job["state"] == "done" and builder.calls == 1
    finally:
        second.close()


def test_without_a_job_store_kit_jobs_are_503():
    client = TestClient(create_app(DesignService(ServiceConfig(resolution=32), build_kit=FakeBuilder())))
    r = client.post("/api/kits", json={"design": TWO.to_dict()})
    assert r.status_code == 503 and "job store" in r.json()["detail"]
    assert client.get("/api/jobs").status_code == 503


def test_the_studio_kit_call_goes_through_the_queue(served):
    client, service, builder = served
    seen: list[tuple[str, float]] = []
    kit = service.kit_via_job(TWO, progress=lambda stage, f: seen.append((stage, f)))
    assert kit.to_zip_bytes() == b"PK-fake-kit:" + TWO.to_json().encode() and builder.calls == 1
    jobs = client.get("/api/jobs", params={"kind": "kit.build"}).json()["jobs"]
    assert len(jobs) == 1 and jobs[0]["state"] == "done"  # the API sees the studio's build
    assert {stage for stage, _ in seen} <= {"queued", "running", "compile", "fit", "mesh"}
    assert service.kit_via_job(TWO) is kit and builder.calls == 1  # memoised, no second job
    assert len(client.get("/api/jobs").json()["jobs"]) == 1
    service.stop_worker()  # nobody runs the next one: cancelled from another thread while it waits

    def cancel_soon() -> None:
        time.sleep(0.3)
        (queued,) = service.jobs.list(state="queued")
        service.jobs.cancel(queued.id)

    threading.Thread(target=cancel_soon).start()
    with pytest.raises(RuntimeError, match=r"kit job [0-9a-f]{32} cancelled"):
        service.kit_via_job(ONE)


def test_runs_worker_says_whether_the_studio_s_kit_button_can_queue(served):
    # The studio's kit button queues a kit.build job only while the engine runs a worker;
    # without one it builds in place instead of waiting on a job nobody runs.
    _, service, _ = served
    assert service.runs_worker
    service.stop_worker()
    assert not service.runs_worker
