"""``morpho evolve`` / ``morpho runs``: bad input is one line and exit 2; a run end to end."""

from __future__ import annotations

import csv
import json

import pytest

from app.cli import main
from app.commands.evolve import EXPORT_COLUMNS
from backend.evolution._store import Evaluation


@pytest.fixture(autouse=True)
def _home(tmp_path, monkeypatch):
    monkeypatch.setenv("MORPHO_HOME", str(tmp_path / "home"))


BASE = ["evolve", "--objective", "reach/screen", "--generations", "1"]


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--objective", "jump"], "unknown objective 'jump'"),
        (["--population", "1"], "population must be ≥ 2"),
        (["--generations", "-3"], "must be ≥ 0"),
        (["--genome", "no/such/model"], "unknown genome model"),
        (["--genome", "."], "has no weights"),
        (["--objective", "topology-reach/screen"], "needs parameter"),
        (["--objective", "topology-reach/screen", "--topology", "30,1"], "not a design's"),
        (["--start-design", "missing.json"], "missing.json"),
    ],
)
def test_bad_configs_exit_2_with_one_line(tmp_path, capsys, extra, fragment) -> None:
    with pytest.raises(SystemExit) as exc:
        code = main([*BASE, *extra, "--out", str(tmp_path / "r")])
        raise SystemExit(code)
    err = capsys.readouterr().err.strip()
    assert exc.value.code == 2 and fragment in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["runs", "show", "0" * 32],
        ["runs", "show", "not-a-run"],
        ["runs", "resume", "/no/such/dir"],
        ["runs", "cancel", "0" * 32],
        ["runs", "export", "0" * 32, "--out", "x.txt"],
    ],
)
def test_unknown_runs_exit_2(capsys, argv) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("morpho: error:") and len(err.splitlines()) == 1


def test_evolve_show_export_end_to_end(tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = [
        *BASE,
        "--generations",
        "2",
        "--population",
        "3",
        "--method",
        "random-sampler",
        "--executor",
        "thread",
    ]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    assert "done: 2 generations, 6 evaluations" in capsys.readouterr().out
    assert main(["runs", "show", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["state"] == "done" and len(d["generation_stats"]) == 2 and d["best"]["design"]["hub"]
    assert main(["runs", "export", str(out), "--out", str(tmp_path / "x" / "e.csv")]) == 0
    rows = list(csv.DictReader((tmp_path / "x" / "e.csv").open()))
    # the header is the chosen export columns, in order, each a stored evaluation's field
    assert len(rows) == 6 and tuple(rows[0]) == EXPORT_COLUMNS
    assert set(EXPORT_COLUMNS) <= Evaluation.__dataclass_fields__.keys()
    assert all(r["genome"] == "" and r["fitness"] != "" for r in rows)  # the sampler has no genome
    assert [(r["generation"], r["index"]) for r in rows] == [
        (str(g), str(i)) for g in (0, 1) for i in range(3)
    ]
    best = [json.loads(line) for line in (tmp_path / "x" / "e.best.jsonl").read_text().splitlines()]
    assert best[0]["fitness"] == max(float(r["fitness"]) for r in rows) == d["best"]["fitness"]
    svg = (tmp_path / "x" / "e.curve.svg").read_text()
    assert svg.startswith("<svg") and svg.count("<polyline") == 3
    assert (tmp_path / "x" / "e.curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["runs", "resume", str(out)]) == 2  # already done
    assert main(["runs", "list"]) == 0 and d["id"] in capsys.readouterr().out
