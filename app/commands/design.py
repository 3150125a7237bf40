"""``morpho sample`` and ``morpho compile``: the design space and the compiler."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from app._args import add_design_source, positive_int, resolution
from app._errors import CliError
from app._io import load_design, write_json
from backend.compiler import compile_design, part_meshes
from backend.design import SampleStats, sample_designs


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sample", help="sample designs by the paper's procedure (JSON lines)")
    p.add_argument("--n", type=positive_int, required=True, help="number of designs")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same designs)")
    p.add_argument("--valid-only", action="store_true", help="keep only fully valid designs")
    p.add_argument(
        "--resolution",
        type=resolution,
        default=128,
        help="grid used for the --valid-only check (default 128, the validity resolution: "
        "connectivity is judged only at 5 mm voxels or finer)",
    )
    p.add_argument("--out", type=Path, required=True, help="output .jsonl")
    p.set_defaults(func=_sample)

    c = sub.add_parser("compile", help="compile a design to voxels, kinematic graph and meshes")
    add_design_source(c)
    c.add_argument("--resolution", type=resolution, default=128, help="voxels per side (default 128)")
    c.add_argument("--mesh-pitch-mm", type=float, default=4.0, help="lattice pitch of part meshes")
    c.add_argument("--out", type=Path, required=True, help="output directory")
    c.set_defaults(func=_compile)


def _sample(args: argparse.Namespace) -> int:
    stats = SampleStats()
    accept = None
    if args.valid_only:

        def accept(d):
            return compile_design(d, resolution=args.resolution).valid

    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w") as fh, tqdm(total=args.n, desc="sampling", unit="design") as bar:
        for d in sample_designs(args.n, seed=args.seed, accept=accept, stats=stats):
            fh.write(d.to_json() + "\n")
            bar.update(1)
    msg = f"wrote {args.n} designs to {args.out}"
    if args.valid_only:
        msg += f" (acceptance rate {stats.acceptance_rate:.1%}: {stats.accepted}/{stats.drawn})"
    print(msg)
    return 0


def _compile(args: argparse.Namespace) -> int:
    if not 0.5 <= args.mesh_pitch_mm <= 20:
        raise CliError(f"--mesh-pitch-mm must be in [0.5, 20], got {args.mesh_pitch_mm}")
    design = load_design(args.design, args.index)
    cd = compile_design(design, resolution=args.resolution)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out / "voxels.npz", channels=cd.channels, labels=cd.labels)
    write_json(out / "graph.json", cd.graph.to_dict())
    report = cd.report().to_dict()
    write_json(out / "report.json", report)
    parts_dir = out / "parts"
    parts_dir.mkdir(exist_ok=True)
    for name, mesh in part_meshes(cd.parts, pitch_m=args.mesh_pitch_mm / 1000).items():
        mesh.export(parts_dir / f"{name}.stl")
    print(json.dumps({k: report[k] for k in ("valid", "topology", "n_joints", "compile_ms")}))
    for r in cd.reasons:
        print(f"  {r.code}: {r.message}")
    return 0
