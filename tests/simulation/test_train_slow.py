"""End to end on a real design (slow): ``morpho train`` stops, ``--resume`` continues, ``morpho replay``."""

from __future__ import annotations

import csv
import json

import pytest

from app.cli import main

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def buildable_design(tmp_path_factory):
    """The first gallery design that passes ``prepare`` on rotate (skips when none does)."""
    from backend.design import Design
    from backend.service._gallery import GALLERY_PATH
    from backend.simulation import Setup, load, prepare

    gallery = json.loads(GALLERY_PATH.read_text())
    task = load("rotate")
    for item in gallery:
        d = Design.from_json(json.dumps(item["design"]))
        if isinstance(prepare(d, task), Setup):
            path = tmp_path_factory.mktemp("design") / f"{item['id']}.json"
            path.write_text(d.to_json())
            return path
    pytest.skip("no gallery design passes prepare() on rotate with the current kit checks")


def test_train_resume_and_replay_on_a_real_design(buildable_design, tmp_path):
    out = tmp_path / "run"
    base = ["train", str(buildable_design), "--task", "rotate", "--out", str(out), "--quiet"]
    assert main([*base, "--iterations", "1"]) == 0
    assert main([*base, "--iterations", "2", "--resume"]) == 0
    with (out / "metrics.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["iteration"]) for r in rows] == [0, 1]
    fit = json.loads((out / "fitness.json").read_text())
    assert fit["resumed_from"] == 0 and fit["iterations"] == 2
    assert fit["replay"]["window_s"] == pytest.approx(30.0, abs=0.01)
    assert main(["replay", str(out), "--out", str(tmp_path / "replay.html")]) == 0
    assert (tmp_path / "replay.html").stat().st_size > 100_000
