"""``morpho kit``: a design's print-ready robot kit (STL per part, URDF, MJCF, BOM)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app._args import add_design_source
from app._errors import EXIT_REJECTED, CliError
from app._io import load_design
from backend.fabrication import PRESETS, build_kit


def register(sub: argparse._SubParsersAction) -> None:
    k = sub.add_parser("kit", help="build a design's robot kit: parts/*.stl, robot.urdf, robot.xml, BOM")
    add_design_source(k)
    dest = k.add_mutually_exclusive_group(required=True)
    dest.add_argument("--out", type=Path, help="write the kit as this .zip")
    dest.add_argument("--dir", type=Path, help="write the kit's files into this directory")
    k.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default="print",
        help="print (1.5 mm, the default) or preview (2.5 mm, faster)",
    )
    k.add_argument("--quiet", action="store_true", help="no progress on stderr")
    k.set_defaults(func=_kit)


def _kit(args: argparse.Namespace) -> int:
    if args.out is not None and args.out.suffix != ".zip":
        raise CliError(f"--out must name a .zip file, got {args.out}")
    if args.out is not None and args.out.is_dir():
        raise CliError(f"--out {args.out} is a directory (use --dir for a directory)")
    if args.dir is not None and args.dir.exists() and not args.dir.is_dir():
        raise CliError(f"--dir {args.dir} exists and is not a directory")
    design = load_design(args.design, args.index)

    last = [""]

    def progress(stage: str, frac: float) -> None:
        if args.quiet:
            return
        if stage != last[0] or frac >= 1.0:
            print(f"  {stage} {frac:.0%}", file=sys.stderr)
            last[0] = stage

    kit = build_kit(design, config=PRESETS[args.preset], progress=progress)
    if kit.rejected:
        first = kit.reasons[0]
        more = f" (and {len(kit.reasons) - 1} more)" if len(kit.reasons) > 1 else ""
        raise CliError(f"design rejected: {first.code}: {first.message}{more}", EXIT_REJECTED)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_bytes(kit.to_zip_bytes())
        where = str(args.out)
    else:
        for name, data in kit.files.items():
            path = args.dir / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        where = str(args.dir)
    assert kit.bom is not None
    n = len(kit.mounts)
    pla = sum(p.pla_g for p in kit.parts.values())
    print(f"wrote {where}: {len(kit.parts)} parts, {n} joints, {pla:.0f} g PLA, ${kit.bom.total_usd:.2f}")
    return 0
