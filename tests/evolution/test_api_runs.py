"""``/api/runs``: launch a run, follow it to the end, read it back; bad input is a 4xx."""

from __future__ import annotations

import json
import time

import pytest
from fastapi.testclient import TestClient

from backend.api import create_app
from backend.jobs import JobStore
from backend.service import DesignService, ServiceConfig


@pytest.fixture
def api(tmp_path):
    service = DesignService(ServiceConfig(resolution=64), jobs=JobStore(tmp_path / "jobs.sqlite"))
    service.start_worker()
    try:
        yield TestClient(create_app(service))
    finally:
        service.stop_worker()


def _wait(api, run_id: str, state: str, timeout_s: float = 60.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        d = api.get(f"/api/runs/{run_id}").json()
        if d["state"] == state:
            return d
        time.sleep(0.2)
    raise AssertionError(f"run {run_id} did not reach {state}: {d['state']}")


def test_launch_follow_and_read_a_run(api) -> None:
    body = {
        "objective": "reach/screen",
        "method": "raw-cma",
        "generations": 2,
        "population": 3,
        "executor": "thread",
    }
    r = api.post("/api/runs", json=body)
    assert r.status_code == 201, r.text
    run_id = r.json()["id"]
    assert r.json()["config"]["objective"] == "reach/screen"
    d = _wait(api, run_id, "done")
    assert d["evaluations"] == 6 and [g["generation"] for g in d["generation_stats"]] == [0, 1]
    assert d["best"]["fitness"] == max(g["best"] for g in d["generation_stats"])
    assert all(abs(sum(g["stages"].values()) - 1.0) < 1e-9 for g in d["generation_stats"])
    assert [s["id"] for s in api.get("/api/runs").json()] == [run_id]
    page = api.get(f"/api/runs/{run_id}/evaluations", params={"limit": 4}).json()
    assert page["total"] == 6 and [(e["generation"], e["index"]) for e in page["evaluations"]] == [
        (0, 0),
        (0, 1),
        (0, 2),
        (1, 0),
    ]
    ranked = api.get(f"/api/runs/{run_id}/evaluations", params={"generation": 1, "order": "fitness"}).json()
    f = [e["fitness"] for e in ranked["evaluations"]]
    assert ranked["total"] == 3 and f == sorted(f, reverse=True) and f[0] == d["generation_stats"][1]["best"]
    # The event stream has every evaluation and both generations, then ends.
    with api.stream("GET", f"/api/runs/{run_id}/events") as s:
        text = "".join(s.iter_text())
    metrics = [
        json.loads(line[6:])["payload"] for line in text.splitlines() if line.startswith('data: {"id"')
    ]
    kinds = [m.get("event") for m in metrics if "event" in m]
    assert kinds.count("evaluation") == 6 and kinds.count("generation") == 2 and "event: end" in text
    assert api.post(f"/api/runs/{run_id}/cancel").status_code == 409
    assert api.post(f"/api/runs/{run_id}/resume").status_code == 409


@pytest.mark.parametrize(
    ("body", "fragment"),
    [
        ({"objective": "nope/screen"}, "unknown objective"),
        ({"objective": "reach/screen", "population": 1}, "population"),
        ({"objective": "reach/screen", "generations": -1}, "generations"),
        ({"objective": "reach/screen", "genome": "no-such-model"}, "unknown genome model"),
        ({"objective": "topology-reach/screen"}, "topology"),
        ({"objective": "reach/screen", "colour": "red"}, "colour"),
    ],
)
def test_bad_configs_are_422(api, body, fragment) -> None:
    r = api.post("/api/runs", json=body)
    assert r.status_code == 422 and fragment in r.json()["detail"], r.text
    assert api.get("/api/runs").json() == []


def test_unknown_runs_are_404(api) -> None:
    assert api.get("/api/runs/" + "0" * 32).status_code == 404
    assert api.get("/api/runs/not-an-id").status_code == 404
    assert api.post("/api/runs/" + "0" * 32 + "/cancel").status_code == 404
    assert api.get("/api/runs/objectives").json()[0]["key"] == "reach/screen"
