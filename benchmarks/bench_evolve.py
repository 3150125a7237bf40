"""Evolution benchmark (``make bench-evolve``): latent CMA-ES against every baseline, like the
paper's Fig. 4B, plus throughput and store overhead.

1. Best-so-far fitness per generation, mean ± spread (min-max) over seeds, every method on
   the same budget (generations × population) and the same seeds, on one geometric
   objective (``reach/screen``); a physics task at ``screen`` tier when the simulation
   stage provides one and ``--physics`` is given. Writes docs/bench_evolve.{svg,png}.
2. Evaluations per second of ``reach/screen`` on 1 and 2 local processes (and local Ray
   when installed).
3. Overhead of the evaluation store per evaluation (an insert, committed).

Prints markdown tables. The budget is small by default (the machine has two cores shared
with everything else); ``--generations/--population/--seeds`` scale it up.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from backend.design import sample_designs
from backend.evolution import EvolutionRun, RunConfig
from backend.evolution._config import genome_path
from backend.evolution._plot import Series, curve_png, curve_svg
from backend.evolution._store import Evaluation, EvaluationStore
from backend.evolution._worker import evaluate_item
from backend.jobs import Executor, ProcessExecutor

DOCS = Path(__file__).resolve().parents[1] / "docs"

METHODS: dict[str, dict] = {
    "latent CMA-ES (ours)": {"method": "latent-cma"},
    "latent CMA-ES, flat rejection": {"method": "latent-cma", "rejection": "flat"},
    "latent CMA-ES, no-contrastive genome": {"method": "latent-cma", "genome": "no_contrastive"},
    "raw-parameter CMA-ES": {"method": "raw-cma"},
    "random genomes": {"method": "random-genome"},
    "random designs (paper's sampler)": {"method": "random-sampler"},
}


def curves(
    objective: str,
    generations: int,
    population: int,
    seeds: list[int],
    processes: int,
    work: Path,
    methods: list[str],
):
    """{method: (seeds, generations) best-so-far}, {method: ok share}, skipped {method: why}."""
    out, ok_share, skipped = {}, {}, {}
    for label, kw in METHODS.items():
        if methods and label not in methods:
            continue
        if "genome" in kw and not (genome_path(kw["genome"]) / "genome.pt").exists():
            skipped[label] = (
                f"{genome_path(kw['genome'])} has no weights (genome.pt); only its metrics are shipped"
            )
            continue
        rows, oks = [], []
        for seed in seeds:
            cfg = RunConfig(
                objective=objective, generations=generations, population=population, seed=seed, **kw
            )
            d = work / f"{label}-{seed}".replace(" ", "_").replace(",", "").replace("'", "")
            t0 = time.perf_counter()
            run = EvolutionRun.create(d, cfg)
            with ProcessExecutor(processes) as ex:
                run.run(ex)
            gens = run.store.generations()
            rows.append([g.best_so_far for g in gens])
            oks.append(float(np.mean([g.stages["ok"] for g in gens])))
            run.close()
            print(
                f"  {label} seed {seed}: best {rows[-1][-1]:.4g} ({time.perf_counter() - t0:.0f} s)",
                flush=True,
            )
        out[label] = np.array(rows)
        ok_share[label] = float(np.mean(oks))
    return out, ok_share, skipped


def throughput(n: int) -> list[tuple[str, float]]:
    designs = list(sample_designs(n, seed=123))
    items = [{"objective": "reach/screen", "params": {}, "design": d.to_json(), "seed": 0} for d in designs]
    rows = []
    execs: list[tuple[str, Callable[[], Executor]]] = [
        ("1 process", lambda: ProcessExecutor(1)),
        ("2 processes", lambda: ProcessExecutor(2)),
    ]
    try:
        import ray  # noqa: F401

        from backend.jobs import RayExecutor

        execs.append(("local Ray (2 CPUs)", lambda: RayExecutor(num_cpus=2)))
    except ImportError:
        rows.append(("local Ray", float("nan")))
    for name, make in execs:
        with make() as ex:
            ex.map(evaluate_item, items[:2])  # warm the workers (imports)
            t0 = time.perf_counter()
            ex.map(evaluate_item, items)
            rows.append((name, n / (time.perf_counter() - t0)))
    return rows


def store_overhead(n: int, work: Path) -> float:
    """Seconds per stored evaluation (insert + commit, WAL, synchronous=NORMAL)."""
    e = Evaluation(
        0,
        0,
        [0.1] * 32,
        [0.1] * 32,
        {"x": list(range(200))},
        "h" * 64,
        -950.0,
        -950.0,
        "motor_fit",
        0.5,
        "reach/screen",
        "screen",
        0.1,
        "host:1",
        False,
        None,
        {"joints": 7},
    )
    with EvaluationStore(work / "overhead.sqlite") as s:
        t0 = time.perf_counter()
        for i in range(n):
            s.add(Evaluation(**{**e.__dict__, "generation": i // 32, "index": i % 32}))
        return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objective", default="reach/screen")
    ap.add_argument("--generations", type=int, default=8)
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--throughput-designs", type=int, default=32)
    ap.add_argument("--methods", nargs="*", default=[], help="only these methods (labels as in the table)")
    ap.add_argument("--plot", default="bench_evolve", help="docs/<plot>.svg and .png")
    ap.add_argument("--no-throughput", action="store_true", help="skip the throughput and store tables")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_evolve_"))
    try:
        seeds = list(range(args.seeds))
        print(
            f"## {args.objective}: {args.generations} generations × {args.population}, seeds {seeds}, "
            f"{args.processes} processes",
            flush=True,
        )
        t0 = time.perf_counter()
        res, ok, skipped = curves(
            args.objective, args.generations, args.population, seeds, args.processes, work, args.methods
        )
        wall = time.perf_counter() - t0
        print("\n| method | final best so far, mean | min | max | share of evaluations ok |")
        print("|---|---|---|---|---|")
        for label, a in res.items():
            f = a[:, -1]
            print(f"| {label} | {f.mean():.4g} | {f.min():.4g} | {f.max():.4g} | {ok[label]:.0%} |")
        for label, why in skipped.items():
            print(f"| {label} | not run: {why} | | | |")
        print(f"\n({wall:.0f} s for the comparison)")
        x = np.arange(1, args.generations + 1, dtype=float)
        series = [Series(k, x, a.mean(0), a.min(0), a.max(0)) for k, a in res.items()]
        kw = {
            "title": f"{args.objective}: best so far, mean and min-max over {args.seeds} seeds",
            "xlabel": "generation",
            "ylabel": "best fitness so far",
        }
        DOCS.mkdir(exist_ok=True)
        (DOCS / f"{args.plot}.svg").write_text(curve_svg(series, **kw))
        curve_png(series, DOCS / f"{args.plot}.png", **kw)
        print(f"wrote docs/{args.plot}.svg, docs/{args.plot}.png")
        if args.no_throughput:
            return

        print("\n| executor | reach/screen evaluations / s |\n|---|---|")
        for name, rate in throughput(args.throughput_designs):
            print(f"| {name} | {'not installed' if np.isnan(rate) else f'{rate:.2f}'} |")
        per = store_overhead(2000, work)
        print(f"\nstore overhead: {per * 1e3:.2f} ms per evaluation (insert + commit)")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
