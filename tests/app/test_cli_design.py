"""``morpho sample`` and ``morpho compile``: files written, and bad input handled."""

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.cli import main
from backend.design import Design
from tests.factories import design, segment


def test_sample_writes_reproducible_jsonl(tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    assert main(["sample", "--n", "12", "--seed", "3", "--out", str(a)]) == 0
    assert main(["sample", "--n", "12", "--seed", "3", "--out", str(b)]) == 0
    lines = a.read_text().splitlines()
    assert len(lines) == 12 and a.read_text() == b.read_text()
    assert all(isinstance(Design.from_json(line), Design) for line in lines)


def test_sample_valid_only_reports_acceptance(tmp_path, capsys):
    out = tmp_path / "v.jsonl"
    assert (
        main(["sample", "--n", "5", "--seed", "1", "--valid-only", "--resolution", "32", "--out", str(out)])
        == 0
    )
    assert "acceptance rate" in capsys.readouterr().out
    from backend.compiler import compile_design

    for line in out.read_text().splitlines():
        assert compile_design(Design.from_json(line), resolution=32).valid


def test_compile_writes_the_documented_files(tmp_path):
    src = tmp_path / "d.json"
    src.write_text(design([[segment()] * 2, [segment()]]).to_json())
    out = tmp_path / "out"
    assert main(["compile", str(src), "--resolution", "32", "--out", str(out)]) == 0
    vox = np.load(out / "voxels.npz")
    assert vox["channels"].dtype == np.float32 and vox["channels"].shape == (2, 32, 32, 32)
    assert vox["labels"].dtype == np.int16 and vox["labels"].shape == (32, 32, 32)
    graph = json.loads((out / "graph.json").read_text())
    assert [n["kind"] for n in graph["nodes"]] == ["root", "joint", "joint", "joint"]
    assert graph["edges"] == [[0, 1], [1, 2], [0, 3]]
    assert set(graph["nodes"][1]) == {"kind", "position_m", "axis", "appendage", "segment"}
    report = json.loads((out / "report.json").read_text())
    for key in (
        "valid",
        "reasons",
        "n_appendages",
        "n_joints",
        "topology",
        "volume_m3",
        "appendage_length_m",
        "resolution",
        "compile_ms",
    ):
        assert key in report
    assert report["topology"] == [2, 1] and report["resolution"] == 32
    assert sorted(p.name for p in (out / "parts").iterdir()) == [
        "a0_s0.stl",
        "a0_s1.stl",
        "a1_s0.stl",
        "root.stl",
    ]


def test_compile_reads_a_jsonl_line(tmp_path):
    src = tmp_path / "d.jsonl"
    main(["sample", "--n", "3", "--seed", "0", "--out", str(src)])
    out = tmp_path / "o"
    assert main(["compile", str(src), "--index", "2", "--resolution", "32", "--out", str(out)]) == 0
    want = Design.from_json(src.read_text().splitlines()[2])
    assert json.loads((out / "report.json").read_text())["n_joints"] == want.n_joints


def _doc_with(mutate):
    doc = json.loads(design([[segment()]]).to_json())
    mutate(doc)
    return json.dumps(doc)


@pytest.mark.parametrize(
    ("content", "args", "message"),
    [
        (None, [], "no such file"),
        ("{not json", [], "does not parse"),
        (_doc_with(lambda d: d["hub"].update(radius_m=0.5)), [], "hub.radius_m = 0.5 is out of range"),
        (
            _doc_with(lambda d: d["spokes"][0].update(elevation=float("nan"))).replace("NaN", "NaN"),
            [],
            "spokes[0].elevation: must be finite",
        ),
        (
            _doc_with(lambda d: d["appendages"][0]["segments"].extend(d["appendages"][0]["segments"] * 25)),
            [],
            "26 segments in all, at most 25",
        ),
        ("{}\n", ["--index", "4"], "has no line 4"),
        ("{}", ["--resolution", "3"], "resolution must be in [8, 256]"),
    ],
)
def test_compile_bad_input_is_one_line_exit_2(tmp_path, capsys, content, args, message):
    src = tmp_path / ("d.jsonl" if "--index" in args else "d.json")
    if content is not None:
        src.write_text(content)
    with pytest.raises(SystemExit) if "--resolution" in args else _NoRaise():
        code = main(["compile", str(src), *args, "--out", str(tmp_path / "o")])
        assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


class _NoRaise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=400))
def test_compile_arbitrary_bytes_never_crash(tmp_path, blob):
    src = tmp_path / "fuzz.json"
    src.write_bytes(blob)
    try:
        code = main(["compile", str(src), "--resolution", "16", "--out", str(tmp_path / "o")])
    except SystemExit as exc:  # argparse
        code = exc.code
    assert code in (0, 2)


def test_console_script_exit_code_and_no_traceback(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "app.cli",
            "compile",
            str(tmp_path / "missing.json"),
            "--out",
            str(tmp_path / "o"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith("missing.json: no such file")
    assert "Traceback" not in proc.stderr
