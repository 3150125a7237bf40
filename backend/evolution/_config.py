"""Typed configuration of an evolution run, with named presets; saved resolved with the run.

The paper's values (Table "CMA-ES hyperparameters"): population 32, σ0 = 0.25, a random
start on S³¹, flat rejection fitness. The default keeps them and turns graded rejection on
(:mod:`backend.evolution._fitness` says why); ``paper`` is the paper exactly.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

METHODS = ("latent-cma", "raw-cma", "random-genome", "random-sampler")
"""Search methods: the paper's CMA-ES in the latent genome, and the three baselines."""
STARTS = ("random", "design", "mean")
EXECUTORS = ("local", "ray", "thread")
GENOME_MODELS: dict[str, Path] = {
    "shipped": Path(__file__).resolve().parents[2] / "models" / "genome-cpu" / "genome.pt",
    "no_contrastive": Path(__file__).resolve().parents[2]
    / "models"
    / "genome-cpu"
    / "ablation-no_contrastive",
}
"""Named genome models (``--genome NAME``); anything else is read as a path."""


class ConfigError(ValueError):
    """A run configuration that cannot run; the one-line message names the field."""


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides what an evolution run computes (saved as ``config.json``)."""

    objective: str = "reach/screen"
    """Registered objective ``name/tier`` (``morpho evolve --objective``); a bare name takes
    ``tier`` or the objective's first tier."""
    tier: str | None = None
    """Tier of a bare objective name; resolved into ``objective`` and then None."""
    objective_params: dict[str, Any] = field(default_factory=dict)
    """Parameters the objective asks for (``topology-reach``: ``{"topology": [3, 3, 2]}``)."""
    method: Literal["latent-cma", "raw-cma", "random-genome", "random-sampler"] = "latent-cma"
    """``latent-cma`` (the paper) or a baseline: CMA-ES over the 644 normalised raw design
    parameters, uniform random genomes, or the paper's design sampler."""
    genome: str = "shipped"
    """Genome model: ``shipped``, ``no_contrastive`` (the ablation: CMA-ES in the genome
    trained without the contrastive term) or a model file / run directory."""
    generations: int = 20
    """Generations to run (0: only set the run up)."""
    population: int = 32
    """Designs per generation (the paper: 32)."""
    sigma0: float = 0.25
    """Initial CMA-ES step size (the paper: 0.25 on S³¹; raw: on the [0, 1] parameters; the
    ``mean`` start multiplies it by the genes' mean standard deviation)."""
    seed: int = 0
    """Seeds the start point, pycma's draws, random search and every evaluation."""
    start: Literal["random", "design", "mean"] = "random"
    """``random``: a uniform point on S³¹ (the paper; raw: a sampled design); ``design``: the
    genome (or raw vector) of ``start_design``; ``mean``: the mean of the genes of designs
    from the paper's sampler (the paper's start for latents without the sphere)."""
    start_design: dict[str, Any] | None = None
    """Design JSON of the ``design`` start."""
    rejection: Literal["graded", "flat"] = "graded"
    """``graded``: rejected designs scored within their stage's band (beyond the paper);
    ``flat``: the paper's −1000/−950/−900/−850."""
    executor: Literal["local", "ray", "thread"] = "local"
    """Where a generation's evaluations run: the local process pool, Ray, or threads."""
    processes: int = 2
    """Worker processes of the local pool (the machine's cores; the job store's CPU cap
    still bounds what runs at once)."""
    ray_address: str | None = None
    """Ray cluster address for ``executor="ray"`` (None: start or join a local Ray)."""

    def __post_init__(self) -> None:
        check_config(self)

    def replace(self, **changes: Any) -> RunConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: Any) -> RunConfig:
        """A config from JSON; unknown or mistyped fields raise :class:`ConfigError`."""
        if not isinstance(data, dict):
            raise ConfigError(f"run config must be a JSON object, got {type(data).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        extra = sorted(set(data) - names)
        if extra:
            raise ConfigError(f"unknown run config field(s) {extra}")
        try:
            return cls(**data)
        except TypeError as exc:
            raise ConfigError(str(exc)) from None


def _int(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if value < low:
        raise ConfigError(f"{name} must be ≥ {low}, got {value}")


def check_config(cfg: RunConfig) -> None:
    """Field checks that need no registry or model (those come with :func:`resolve`)."""
    if not isinstance(cfg.objective, str) or not cfg.objective:
        raise ConfigError("objective must be a non-empty name such as 'reach/screen'")
    _int("generations", cfg.generations, 0)
    _int("population", cfg.population, 2)
    _int("processes", cfg.processes, 1)
    if isinstance(cfg.seed, bool) or not isinstance(cfg.seed, int) or not 0 <= cfg.seed < 2**31:
        raise ConfigError(f"seed must be an integer in [0, 2^31), got {cfg.seed!r}")
    s = cfg.sigma0
    if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s) or s <= 0:
        raise ConfigError(f"sigma0 must be a positive number, got {s!r}")
    if cfg.method not in METHODS:
        raise ConfigError(f"unknown method {cfg.method!r}; choose from {list(METHODS)}")
    if cfg.start not in STARTS:
        raise ConfigError(f"unknown start {cfg.start!r}; choose from {list(STARTS)}")
    if cfg.start == "design" and not isinstance(cfg.start_design, dict):
        raise ConfigError("start 'design' needs start_design (a design JSON object)")
    if cfg.rejection not in ("graded", "flat"):
        raise ConfigError(f"rejection must be 'graded' or 'flat', got {cfg.rejection!r}")
    if cfg.executor not in EXECUTORS:
        raise ConfigError(f"unknown executor {cfg.executor!r}; choose from {list(EXECUTORS)}")
    if not isinstance(cfg.objective_params, dict):
        raise ConfigError("objective_params must be a JSON object")
    if not isinstance(cfg.genome, str) or not cfg.genome:
        raise ConfigError("genome must be a model name or path")


def genome_path(name: str) -> Path:
    """The file or directory of a named genome model or a path (existence unchecked)."""
    return GENOME_MODELS.get(name, Path(name))


def uses_genome(cfg: RunConfig) -> bool:
    """Whether the run decodes genomes (latent CMA-ES and random genomes do)."""
    return cfg.method in ("latent-cma", "random-genome")


PRESETS: dict[str, RunConfig] = {
    "default": RunConfig(),
    "paper": RunConfig(rejection="flat"),
    "teaching": RunConfig(objective="reach/screen", generations=10, population=16),
}
"""Named presets; ``paper``: the paper's table exactly (flat rejection)."""
