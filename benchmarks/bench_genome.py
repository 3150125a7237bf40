"""Genome model throughput: training samples/s (fp32 vs bf16 autocast), encode and decode latency.

    python benchmarks/bench_genome.py [--profile cpu] [--steps 12] [--warmup 6] [--checkpoint P]

Training is timed on sampled designs (voxelised here, no dataset needed) after
``--warmup`` steps, which absorb oneDNN's per-shape kernel creation (sequence widths are
rounded to multiples of 32, so after warm-up the shapes repeat). Encode/decode latency
uses the shipped model (or ``--checkpoint``), at batch 1 and 32, in ms per design;
decode is greedy with and without geometric masking. The machine is shared, so numbers
carry the load of whatever else runs: compare rows of one run, not across runs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from backend.design import sample_designs
from backend.genome import GenomeModel, get_config
from backend.genome._batch import collate
from backend.genome._data import DesignSet
from backend.genome._net import GenomeNet
from backend.genome._train import token_array


def train_rate(
    profile: str, precision: str, designs: DesignSet, tokens: np.ndarray, steps: int, warmup: int
) -> float:
    cfg = get_config(profile)
    cfg = cfg.replace(train={"precision": precision})
    torch.manual_seed(0)
    net = GenomeNet(cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-4)
    b = cfg.train.batch
    times = []
    for s in range(warmup + steps):
        idx = np.random.default_rng(s).integers(0, len(designs), b)
        gen = torch.Generator().manual_seed(s)
        t0 = time.perf_counter()
        batch = collate(designs, idx, tokens)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
            parts = net.loss(batch, gen)
        opt.zero_grad()
        parts.total.backward()
        opt.step()
        if s >= warmup:
            times.append(time.perf_counter() - t0)
    return b * len(times) / sum(times)


def latency(fn, n_designs: int, repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats / n_designs * 1000.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="cpu")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--warmup", type=int, default=6)
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--skip-train", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(2)
    cfg = get_config(args.profile)
    designs = list(sample_designs(256, seed=123))
    rows = []
    if not args.skip_train:
        ds = DesignSet.from_designs(designs, resolution=cfg.data.resolution, oversample=cfg.data.oversample)
        tokens = token_array(ds)
        rates = {
            p: train_rate(args.profile, p, ds, tokens, args.steps, args.warmup) for p in ("fp32", "bf16")
        }
        rows.append(("train samples/s, fp32", f"{rates['fp32']:.1f}"))
        rows.append(("train samples/s, bf16 autocast", f"{rates['bf16']:.1f}"))
        rows.append(("bf16 / fp32", f"{rates['bf16'] / rates['fp32']:.2f}"))
    model = GenomeModel.load(args.checkpoint)
    z32 = model.encode(designs[:32])
    for n in (1, 32):
        sub = designs[:n]
        rows.append(
            (
                f"encode, batch {n} (ms/design, incl. voxelising)",
                f"{latency(lambda s=sub: model.encode(s), n, 2):.1f}",
            )
        )
        zz = z32[:n]
        for geo in (False, True):
            ms = latency(lambda z=zz, g=geo: model.decode(z, geometric_masking=g), n, 1 if n > 1 else 3)
            rows.append(
                (
                    f"decode greedy, batch {n}, geometric masking {'on' if geo else 'off'} (ms/design)",
                    f"{ms:.1f}",
                )
            )
    w = max(len(r[0]) for r in rows)
    print(f"genome model, profile {args.profile} ({model.source})")
    print(f"{'measure'.ljust(w)} | value")
    print(f"{'-' * w}-|-------")
    for k, v in rows:
        print(f"{k.ljust(w)} | {v}")


if __name__ == "__main__":
    main()
