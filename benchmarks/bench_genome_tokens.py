"""Grammar and geometric-mask benchmark: validity of grammar-uniform designs and cost per design.

Validity is ``compile_design(design, resolution=128).geometric_valid`` (inside the grid, no
two appendages sharing a voxel) of designs decoded by choosing uniformly among the tokens
the grammar allows, without and with geometric masking. Cost is wall time per decoded
design of the automaton alone (no model), at several batch sizes.

    .venv/bin/python benchmarks/bench_genome_tokens.py [--n 300] [--seed 0]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from backend.compiler import compile_design
from backend.design import sample_designs
from backend.genome import (
    GeometryMaskConfig,
    design_to_tokens,
    sample_sequences,
    tokens_to_design,
)


def _validity(seqs: np.ndarray) -> tuple[float, Counter, float, float]:
    reasons: Counter = Counter()
    valid = 0
    designs = [tokens_to_design(r) for r in seqs]
    for d in designs:
        c = compile_design(d, resolution=128)
        valid += c.geometric_valid
        reasons.update({r.code for r in c.reasons})
    joints = float(np.mean([d.n_joints for d in designs]))
    apps = float(np.mean([d.n_appendages for d in designs]))
    return valid / len(seqs), reasons, joints, apps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="sequences per validity row")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    print(f"Validity of grammar-uniform designs (n = {args.n}, seed {args.seed}, resolution 128)")
    print(f"{'mask':<22} {'valid':>7} {'joints':>7} {'apps':>6}  invalid reasons")
    rows = [("grammar only", False, None)]
    rows += [
        (f"geometric, margin {m * 1000:g} mm", True, GeometryMaskConfig(margin_m=m)) for m in (0.0, 0.005)
    ]
    for name, geo, cfg in rows:
        seqs = sample_sequences(args.n, seed=args.seed, geometric=geo, geometry=cfg)
        v, reasons, joints, apps = _validity(seqs)
        print(f"{name:<22} {v:>7.4f} {joints:>7.2f} {apps:>6.2f}  {dict(reasons)}")

    print("\nDecoding cost of the automaton, ms per design (uniform choice, no model)")
    print(f"{'batch':>6} {'grammar':>9} {'geometric':>10}")
    for bs in (1, 32, 256):
        n = 32 if bs == 1 else 256
        cost = []
        for geo in (False, True):
            t0 = time.perf_counter()
            sample_sequences(n, seed=args.seed + 1, geometric=geo, batch_size=bs)
            cost.append((time.perf_counter() - t0) / n * 1e3)
        print(f"{bs:>6} {cost[0]:>9.2f} {cost[1]:>10.2f}")

    designs = list(sample_designs(500, seed=args.seed))
    t0 = time.perf_counter()
    toks = [design_to_tokens(d) for d in designs]
    t1 = time.perf_counter()
    for t in toks:
        tokens_to_design(t)
    t2 = time.perf_counter()
    print(
        f"\ndesign_to_tokens {1e3 * (t1 - t0) / 500:.3f} ms, tokens_to_design {1e3 * (t2 - t1) / 500:.3f} ms"
    )


if __name__ == "__main__":
    main()
