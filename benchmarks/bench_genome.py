"""Genome model throughput: training samples/s (fp32 vs bf16 autocast), encode and decode latency.

    python benchmarks/bench_genome.py [--profile cpu] [--steps 12] [--warmup 4] [--checkpoint P]

The last rows time batch-1 greedy decoding with geometric masking by the old engine
(torch steps) and the new one (numpy steps) side by side, on the same genomes.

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
from backend.genome import GenomeModel, get_config, random_genome  # noqa: E402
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


def decode_engines(model: GenomeModel, designs: list, n_random: int) -> list[tuple[str, str]]:
    """Batch-1 greedy decode with geometric masking, old (torch steps) and new (numpy steps)
    side by side on the same genomes, interleaved so both see the same load: p50 and p90 of
    wall time and of this process's CPU time (the CPU time is what another user's load
    leaves alone), and whether both engines gave the same tokens."""
    z = np.concatenate([model.encode(designs), random_genome(np.random.default_rng(17), n_random)])
    times: dict[str, list[tuple[float, float]]] = {"torch": [], "numpy": []}
    toks: dict[str, list[np.ndarray]] = {"torch": [], "numpy": []}
    model.decode_tokens(z[:1], engine="numpy")  # weights copied once, before timing
    for row in z:
        for engine in ("torch", "numpy"):
            w0, c0 = time.perf_counter(), time.process_time()
            toks[engine].append(model.decode_tokens(row[None], engine=engine))
            times[engine].append((time.perf_counter() - w0, time.process_time() - c0))
    same = all((a == b).all() for a, b in zip(toks["torch"], toks["numpy"], strict=True))
    out = []
    for engine, label in (("torch", "old: torch steps"), ("numpy", "new: numpy steps")):
        t = np.array(times[engine]) * 1000.0
        out.append(
            (
                f"decode batch 1, geometric masking, {label} ({len(z)} genomes)",
                f"wall p50 {np.median(t[:, 0]):.0f} / p90 {np.percentile(t[:, 0], 90):.0f} ms, "
                f"CPU p50 {np.median(t[:, 1]):.0f} ms",
            )
        )
    ratio = np.median(np.array(times["torch"])[:, 1]) / np.median(np.array(times["numpy"])[:, 1])
    out.append(("decode batch 1: same tokens, CPU speed-up", f"{same}, {ratio:.2f}x"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="cpu")
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--warmup", type=int, default=4)
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--skip-train", action="store_true")
    ap.add_argument("--n-decode", type=int, default=12, help="random genomes for the engine comparison")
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
    rows += decode_engines(model, designs[:8], n_random=args.n_decode)
    w = max(len(r[0]) for r in rows)
    print(f"genome model, profile {args.profile} ({model.source})")
    print(f"{'measure'.ljust(w)} | value")
    print(f"{'-' * w}-|-------")
    for k, v in rows:
        print(f"{k.ljust(w)} | {v}")


if __name__ == "__main__":
    main()
