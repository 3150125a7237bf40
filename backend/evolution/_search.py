"""Search methods: latent CMA-ES (the paper) and the baselines, behind one ask/tell face.

Every searcher proposes a generation as an (P, D) array of vectors in its own search
space and is told the fitness of each (higher is better). A searcher holds no model and
no file handle, so the whole object pickles into the run's checkpoint.

- :class:`CMASearcher`: pycma's CMA-ES in R^D (latent: D = 32, raw: D = 644 in [0, 1]).
  pycma draws its samples from numpy's *global* RNG, so the run saves
  ``np.random.get_state()`` with the searcher and restores it before every ask and tell;
  that makes a resumed run bit-identical to an uninterrupted one.
- :class:`RandomGenomeSearcher`: uniform genomes on S³¹, from its own seeded generator.
- :class:`SamplerSearcher`: the paper's design sampler (Appx. B.1); its "vectors" are
  the draw indices, the designs come from its own seeded generator.
"""

from __future__ import annotations

import warnings
from typing import Protocol

import numpy as np

from backend.design import Design, sample_design
from backend.genome import random_genome


def _cma():
    # pycma warns on import when matplotlib is missing; its plots are not used here.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import cma
    return cma


class Searcher(Protocol):
    """One search method (see the module docstring)."""

    def ask(self) -> np.ndarray:
        """The next generation's vectors (P, D)."""
        ...

    def tell(self, vectors: np.ndarray, fitness: np.ndarray) -> None:
        """Fitness (P,) of the vectors ``ask`` returned (higher is better)."""
        ...


class CMASearcher:
    """CMA-ES (pycma) maximising fitness from ``x0`` with step size ``sigma0``."""

    def __init__(
        self,
        x0: np.ndarray,
        sigma0: float,
        *,
        popsize: int,
        seed: int,
        bounds: tuple[float, float] | None = None,
    ) -> None:
        opts: dict = {"popsize": int(popsize), "seed": int(seed) + 1, "verbose": -9, "maxiter": np.inf}
        if bounds is not None:
            opts["bounds"] = [bounds[0], bounds[1]]
        if len(x0) > 100:
            # Full covariance in 644 dimensions costs an eigendecomposition of a 644² matrix
            # every few generations and cannot be learned from a few hundred samples anyway;
            # pycma's default for large D is the same separable start (CMA_diagonal) for a while.
            opts["CMA_diagonal"] = True
        self.es = _cma().CMAEvolutionStrategy(np.asarray(x0, dtype=np.float64), float(sigma0), opts)

    def ask(self) -> np.ndarray:
        return np.asarray(self.es.ask(), dtype=np.float64)

    def tell(self, vectors: np.ndarray, fitness: np.ndarray) -> None:
        # pycma minimises.
        self.es.tell(
            list(np.asarray(vectors, dtype=np.float64)), list(-np.asarray(fitness, dtype=np.float64))
        )

    @property
    def sigma(self) -> float:
        return float(self.es.sigma)

    @property
    def mean(self) -> np.ndarray:
        return np.asarray(self.es.mean, dtype=np.float64)


class RandomGenomeSearcher:
    """Random search: ``popsize`` uniform genomes on S³¹ per generation."""

    def __init__(self, *, popsize: int, seed: int) -> None:
        self.popsize = int(popsize)
        self.rng = np.random.default_rng([seed, 1])

    def ask(self) -> np.ndarray:
        return random_genome(self.rng, self.popsize)

    def tell(self, vectors: np.ndarray, fitness: np.ndarray) -> None:
        return None


class SamplerSearcher:
    """Random search with the paper's design sampler; ``designs(vectors)`` draws them."""

    def __init__(self, *, popsize: int, seed: int) -> None:
        self.popsize = int(popsize)
        self.rng = np.random.default_rng([seed, 2])
        self._pending: list[Design] = []

    def ask(self) -> np.ndarray:
        self._pending = [sample_design(self.rng) for _ in range(self.popsize)]
        return np.arange(self.popsize, dtype=np.float64)[:, None]

    def designs(self, vectors: np.ndarray) -> list[Design]:
        """The designs drawn by the last ``ask`` (kept in the pickled state)."""
        return [self._pending[int(v[0])] for v in vectors]

    def tell(self, vectors: np.ndarray, fitness: np.ndarray) -> None:
        return None
