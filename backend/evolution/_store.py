"""Every evaluation of a run, in one SQLite file in the run directory (``evaluations.sqlite``).

One file per run (not the job store): a run directory is then self-contained (copy it,
export it, resume it elsewhere), runs never contend for one write lock, and the job
store keeps only the job's state and events. Rows are keyed by (generation, index):
an evaluation is written once, as soon as it finishes, and never recomputed on resume.
The same file is the run's cache: a design already evaluated under the run's objective
and tier (same design hash) is served from it.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from backend.evolution._fitness import STAGE_ORDER

STORE_FILE = "evaluations.sqlite"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS evaluations (
    generation INTEGER NOT NULL,
    idx INTEGER NOT NULL,
    genome TEXT,
    vector TEXT,
    design TEXT,
    design_hash TEXT,
    fitness REAL NOT NULL,
    raw_fitness REAL NOT NULL,
    stage TEXT NOT NULL,
    stage_score REAL NOT NULL,
    objective TEXT NOT NULL,
    tier TEXT NOT NULL,
    seconds REAL NOT NULL,
    worker TEXT NOT NULL,
    cached INTEGER NOT NULL,
    error TEXT,
    details TEXT,
    PRIMARY KEY (generation, idx)
);
CREATE INDEX IF NOT EXISTS evaluations_hash ON evaluations (design_hash);
CREATE TABLE IF NOT EXISTS generations (
    generation INTEGER PRIMARY KEY,
    n INTEGER NOT NULL,
    best REAL NOT NULL,
    mean REAL NOT NULL,
    median REAL NOT NULL,
    best_so_far REAL NOT NULL,
    sigma REAL,
    stages TEXT NOT NULL,
    seconds REAL NOT NULL
);
"""

COLUMNS: tuple[str, ...] = (
    "generation",
    "idx",
    "genome",
    "vector",
    "design",
    "design_hash",
    "fitness",
    "raw_fitness",
    "stage",
    "stage_score",
    "objective",
    "tier",
    "seconds",
    "worker",
    "cached",
    "error",
    "details",
)


def design_hash(design_json: str) -> str:
    """sha256 of a design's canonical JSON (keys sorted, no ``meta``): the cache key."""
    d = json.loads(design_json)
    d.pop("meta", None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class Evaluation:
    """One stored evaluation (a row of ``evaluations``)."""

    generation: int
    index: int
    genome: list[float] | None
    """(32,) the decoded genome (projected onto S³¹ for the sphere latent); None for
    the raw and sampler baselines."""
    vector: list[float] | None
    """The search vector itself (CMA-ES's sample before projection; raw: the 644 genes)."""
    design: dict[str, Any] | None
    """Design JSON; None when decoding failed."""
    design_hash: str | None
    fitness: float
    """What search was told: graded (or flat) rejection, or the task fitness."""
    raw_fitness: float
    """The objective's own number (flat stage value for a rejection)."""
    stage: str
    stage_score: float
    objective: str
    tier: str
    seconds: float
    """Wall time of the evaluation in its worker (0 for a cache hit)."""
    worker: str
    """``host:pid`` of the process that evaluated it, or ``cache``."""
    cached: bool
    error: str | None
    """The exception's one-line message when the objective raised (stage ``error``)."""
    details: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {
            "generation": self.generation,
            "index": self.index,
            "genome": self.genome,
            "vector": self.vector,
            "design": self.design,
            "fitness": self.fitness,
            "raw_fitness": self.raw_fitness,
            "stage": self.stage,
            "stage_score": self.stage_score,
            "objective": self.objective,
            "tier": self.tier,
            "seconds": self.seconds,
            "worker": self.worker,
            "cached": self.cached,
            "error": self.error,
            "details": self.details,
        }

    def result_key(self) -> tuple:
        """Everything a replay must reproduce (not the wall time, worker or cache flag)."""
        return (
            self.generation,
            self.index,
            None if self.genome is None else tuple(self.genome),
            self.design_hash,
            self.fitness,
            self.raw_fitness,
            self.stage,
            self.stage_score,
            self.error,
        )


def _row_to_eval(r: sqlite3.Row) -> Evaluation:
    def load(s):
        return None if s is None else json.loads(s)

    return Evaluation(
        generation=r["generation"],
        index=r["idx"],
        genome=load(r["genome"]),
        vector=load(r["vector"]),
        design=load(r["design"]),
        design_hash=r["design_hash"],
        fitness=r["fitness"],
        raw_fitness=r["raw_fitness"],
        stage=r["stage"],
        stage_score=r["stage_score"],
        objective=r["objective"],
        tier=r["tier"],
        seconds=r["seconds"],
        worker=r["worker"],
        cached=bool(r["cached"]),
        error=r["error"],
        details=load(r["details"]) or {},
    )


@dataclass(frozen=True)
class GenerationStats:
    """Fitness summary of one finished generation."""

    generation: int
    n: int
    best: float
    mean: float
    median: float
    best_so_far: float
    sigma: float | None
    """CMA-ES step size after this generation's update (None for random search)."""
    stages: dict[str, float]
    """Share of the generation's evaluations ending in each stage (worst first)."""
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class EvaluationStore:
    """The run's evaluations and per-generation stats (one connection per process)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        # Each evaluation is committed on its own: a killed worker loses at most the
        # evaluations in flight. NORMAL sync in WAL mode keeps committed rows across a
        # process kill (not across power loss), at a fraction of FULL's cost.
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(_SCHEMA)

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> EvaluationStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----- writes ----------------------------------------------------------------------
    def add(self, e: Evaluation) -> None:
        """Store one evaluation; a second write of the same (generation, index) is ignored
        (the first one counted)."""
        marks = ", ".join("?" * len(COLUMNS))
        self._db.execute(
            f"INSERT OR IGNORE INTO evaluations ({', '.join(COLUMNS)}) VALUES ({marks})",
            (
                e.generation,
                e.index,
                None if e.genome is None else json.dumps(e.genome),
                None if e.vector is None else json.dumps(e.vector),
                None if e.design is None else json.dumps(e.design, sort_keys=True),
                e.design_hash,
                e.fitness,
                e.raw_fitness,
                e.stage,
                e.stage_score,
                e.objective,
                e.tier,
                e.seconds,
                e.worker,
                int(e.cached),
                e.error,
                json.dumps(e.details, sort_keys=True),
            ),
        )

    def add_generation(self, s: GenerationStats) -> None:
        self._db.execute(
            "INSERT OR REPLACE INTO generations VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                s.generation,
                s.n,
                s.best,
                s.mean,
                s.median,
                s.best_so_far,
                s.sigma,
                json.dumps(s.stages),
                s.seconds,
            ),
        )

    # ----- reads -----------------------------------------------------------------------
    def generation(self, g: int) -> dict[int, Evaluation]:
        """The stored evaluations of generation ``g``, by index."""
        rows = self._db.execute("SELECT * FROM evaluations WHERE generation = ? ORDER BY idx", (g,))
        return {r["idx"]: _row_to_eval(r) for r in rows}

    def cached(self, key: str, objective: str) -> Evaluation | None:
        """An earlier evaluation of the design with hash ``key`` under ``objective``
        (not a failed one: an error may be transient)."""
        r = self._db.execute(
            "SELECT * FROM evaluations WHERE design_hash = ? AND objective = ? AND stage != 'error' "
            "ORDER BY generation, idx LIMIT 1",
            (key, objective),
        ).fetchone()
        return None if r is None else _row_to_eval(r)

    def evaluations(
        self,
        *,
        generation: int | None = None,
        offset: int = 0,
        limit: int = 100,
        order: str = "index",
    ) -> list[Evaluation]:
        """A page of evaluations; ``order``: ``index`` (generation, index) or ``fitness``
        (best first)."""
        if order not in ("index", "fitness"):
            raise ValueError(f"order must be 'index' or 'fitness', got {order!r}")
        by = "generation, idx" if order == "index" else "fitness DESC, generation, idx"
        where, args = ("WHERE generation = ?", [generation]) if generation is not None else ("", [])
        rows = self._db.execute(
            f"SELECT * FROM evaluations {where} ORDER BY {by} LIMIT ? OFFSET ?",
            (*args, int(limit), int(offset)),
        )
        return [_row_to_eval(r) for r in rows]

    def iter_all(self) -> Iterable[Evaluation]:
        for r in self._db.execute("SELECT * FROM evaluations ORDER BY generation, idx"):
            yield _row_to_eval(r)

    def count(self, *, generation: int | None = None) -> int:
        if generation is None:
            return int(self._db.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0])
        return int(
            self._db.execute(
                "SELECT COUNT(*) FROM evaluations WHERE generation = ?", (generation,)
            ).fetchone()[0]
        )

    def generations(self) -> list[GenerationStats]:
        rows = self._db.execute("SELECT * FROM generations ORDER BY generation")
        return [
            GenerationStats(
                r["generation"],
                r["n"],
                r["best"],
                r["mean"],
                r["median"],
                r["best_so_far"],
                r["sigma"],
                json.loads(r["stages"]),
                r["seconds"],
            )
            for r in rows
        ]

    def best(self, n: int = 1) -> list[Evaluation]:
        """The ``n`` best evaluations so far (highest fitness first)."""
        return self.evaluations(order="fitness", limit=n)


def summarise(
    generation: int, evals: list[Evaluation], previous_best: float | None, sigma: float | None, seconds: float
) -> GenerationStats:
    """Stats of one generation from its evaluations."""
    f = np.array([e.fitness for e in evals], dtype=np.float64)
    stages = {s: 0.0 for s in STAGE_ORDER}
    for e in evals:
        stages[e.stage] += 1.0 / len(evals)
    best = float(f.max())
    return GenerationStats(
        generation=generation,
        n=len(evals),
        best=best,
        mean=float(f.mean()),
        median=float(np.median(f)),
        best_so_far=best if previous_best is None else max(best, previous_best),
        sigma=sigma,
        stages=stages,
        seconds=seconds,
    )
