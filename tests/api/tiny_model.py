"""A genome model with random weights from the ``tiny`` profile, for tests of code that
uses a model (the studio, the API) without waiting for a trained checkpoint."""

from __future__ import annotations

import torch

from backend.genome import GenomeModel, get_config


def tiny_genome_model(seed: int = 0) -> GenomeModel:
    """Untrained ``tiny`` model; same seed, same weights (decodes are deterministic)."""
    # GenomeNet is the genome stage's private network class; a test may reach it.
    from backend.genome._net import GenomeNet

    torch.manual_seed(seed)
    return GenomeModel(GenomeNet(get_config("tiny")), source=f"tiny profile, random weights (seed {seed})")
