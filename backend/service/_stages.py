"""The optional stages behind the engine (the genome model, the kit builder): what the
engine needs of each, how the shipped ones are loaded, and the errors when one is missing."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

import numpy as np

from backend.design import Design

if TYPE_CHECKING:
    from backend.fabrication import Kit

Progress = Callable[[str, float], None]
"""``progress(stage name, fraction done 0-1)``, as :func:`backend.fabrication.build_kit` takes."""


class GenomeModelLike(Protocol):
    """What the engine needs of :class:`backend.genome.GenomeModel`."""

    def encode(self, designs: list[Design]) -> np.ndarray: ...

    def decode(
        self, z: np.ndarray, *, geometric_masking: bool = True, greedy: bool = True, seed: int | None = None
    ) -> list[Design]: ...


class KitBuilder(Protocol):
    """What the engine needs of :func:`backend.fabrication.build_kit`."""

    def __call__(self, design: Design, *, progress: Progress | None = None) -> Kit: ...


class GenomeUnavailableError(RuntimeError):
    """Raised by genome operations when no model is loaded; the message says why."""


class FabricationUnavailableError(RuntimeError):
    """Raised by kit operations when the fabrication stage is missing."""


def load_genome_model(path: str | None = None) -> tuple[GenomeModelLike | None, str]:
    """The genome model at ``path`` (None: the shipped one in ``models/``) and a plain
    sentence saying what was loaded or why nothing was."""
    try:
        from backend.genome import GenomeModel
    except ImportError as exc:
        return None, f"The genome stage is not available in this install ({exc})."
    where = path or "models/ (the shipped checkpoint)"
    try:
        model = GenomeModel.load(path)
    except FileNotFoundError:
        return None, f"No trained genome model was found in {where}; genome tools are off."
    except (OSError, ValueError, RuntimeError, KeyError) as exc:
        return None, f"The genome model in {where} could not be loaded: {exc}"
    profile = getattr(getattr(model, "config", None), "profile", None)
    source = getattr(model, "source", None) or where
    what = f"the `{profile}` profile" if profile else type(model).__name__
    return model, f"Genome model loaded: {what}, from {source}."


def load_build_kit() -> tuple[KitBuilder | None, str]:
    """:func:`backend.fabrication.build_kit` and a sentence, or None and why not."""
    try:
        from backend.fabrication import build_kit
    except ImportError as exc:
        return None, f"The fabrication stage is not available in this install ({exc})."
    return build_kit, "Kits are built by backend.fabrication.build_kit (same bytes as `morpho kit`)."
