"""Genome model throughput: training samples/s (fp32 vs bf16 autocast), encode and decode latency.

    python benchmarks/bench_genome.py [--profile cpu] [--steps 12] [--warmup 4] [--checkpoint P]

Training is timed on 256 sampled designs (voxelised here, no dataset needed) after
``--warmup`` steps, for three autocast variants (all fp32; bf16 decoder with fp32
encoder, the cpu default; bf16 everywhere). Encode/decode latency
uses the shipped model (or ``--checkpoint``), at batch 1 and 32, in ms per design;
decode is greedy with and without geometric masking. The machine is shared, so numbers
carry the load of whatever else runs: compare rows of one run, not across runs.
"""

from __future__ import annotations

import argparse
import os
import time

# Passive OpenMP waiting, as the genome CLI sets it (spinning threads starve on shared cores).
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from backend.design import sample_designs  # noqa: E402
from backend.genome import GenomeModel, get_config  # noqa: E402
from backend.genome._batch import collate  # noqa: E402
from backend.genome._data import DesignSet  # noqa: E402
from backend.genome._net import GenomeNet  # noqa: E402
from backend.genome._train import token_array  # noqa: E402

VARIANTS = (
    ("fp32", {"precision": "fp32", "encoder_precision": "fp32"}),
    ("bf16 decoder, fp32 encoder (cpu default)", {"precision": "bf16", "encoder_precision": "fp32"}),
    ("bf16 decoder and encoder", {"precision": "bf16", "encoder_precision": "bf16"}),
)
"""Autocast variants timed for training."""


def train_rate(
    profile: str, changes: dict, designs: DesignSet, tokens: np.ndarray, steps: int, warmup: int
) -> float:
    """Training samples/s of ``profile`` with ``changes`` to its train config."""
    cfg = get_config(profile).replace(train=changes)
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
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=cfg.train.precision == "bf16"):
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
    ap.add_argument("--warmup", type=int, default=4)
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
        base = None
        for name, changes in VARIANTS:
            rate = train_rate(args.profile, changes, ds, tokens, args.steps, args.warmup)
            base = base or rate
            rows.append((f"train samples/s, {name}", f"{rate:.1f} ({rate / base:.2f}x fp32)"))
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
