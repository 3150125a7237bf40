"""The objective registry: every objective a run can maximise, looked up by ``name/tier``.

Two families:

- geometric (:mod:`backend.evolution._geometric`): ``reach`` and ``topology-reach`` at
  ``screen`` and ``full``; registered here, no physics;
- physics: every task of the simulation stage at each of its tiers (``rotate/screen``,
  ``pick/quick``, …), resolved lazily from :mod:`backend.simulation` when first asked
  for, so the registry (and every geometric run) works without it.

An objective maps a design to an :class:`~backend.evolution._fitness.Outcome`; it is a
plain module-level function so that process pools and Ray can ship it by name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from backend.design import MAX_APPENDAGES, MAX_SEGMENTS, Design
from backend.evolution import _geometric
from backend.evolution._fitness import Outcome

Evaluate = Callable[[Design, str, int, Mapping[str, Any]], Outcome]
"""(design, tier, seed, params) → outcome."""


class ObjectiveError(ValueError):
    """Unknown objective or tier, or bad objective parameters (one line, names the choices)."""


@dataclass(frozen=True)
class Objective:
    """One registered objective at one tier."""

    name: str
    """Task name, e.g. ``reach`` or ``rotate``."""
    tier: str
    """Fidelity level, e.g. ``screen``."""
    description: str
    """One sentence for the studio's objective picker."""
    seconds_per_eval: float | None
    """Measured (for physics: the simulation stage's stated) seconds of one evaluation on one
    core, None where nobody measured it; see :meth:`time_per_generation_s`."""
    evaluate: Evaluate = field(repr=False, compare=False)
    params: tuple[str, ...] = ()
    """Names of the parameters the run's config must give (``objective_params``)."""
    physics: bool = False

    @property
    def key(self) -> str:
        return f"{self.name}/{self.tier}"

    def check_params(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """The parameters, checked; raises :class:`ObjectiveError` on a missing or bad one."""
        missing = [p for p in self.params if p not in params]
        if missing:
            raise ObjectiveError(f"objective {self.key} needs parameter(s) {missing}")
        extra = sorted(set(params) - set(self.params))
        if extra:
            raise ObjectiveError(f"objective {self.key} takes no parameter(s) {extra}")
        out = dict(params)
        if "topology" in out:
            out["topology"] = _check_topology(out["topology"])
        return out

    def time_per_generation_s(self, population: int, processes: int) -> float | None:
        """Estimated wall time of one generation, s: evaluations only (no decoding, no cache
        hits), ``population`` of them on ``processes`` workers; None when unmeasured."""
        if self.seconds_per_eval is None:
            return None
        return self.seconds_per_eval * -(-population // max(processes, 1))

    def to_dict(self, *, population: int = 32, processes: int = 2) -> dict[str, Any]:
        """The studio's picker entry (with the time estimate for ``population``/``processes``)."""
        return {
            "key": self.key,
            "name": self.name,
            "tier": self.tier,
            "description": self.description,
            "params": list(self.params),
            "physics": self.physics,
            "seconds_per_eval": self.seconds_per_eval,
            "time_per_generation_s": self.time_per_generation_s(population, processes),
        }


def _check_topology(value: Any) -> list[int]:
    if isinstance(value, str):
        value = [v for v in value.replace(",", " ").split() if v]
    try:
        counts = sorted((int(v) for v in value), reverse=True)
    except (TypeError, ValueError):
        raise ObjectiveError(f"topology must be a list of segment counts, got {value!r}") from None
    if not 1 <= len(counts) <= MAX_APPENDAGES or min(counts) < 1 or sum(counts) > MAX_SEGMENTS:
        raise ObjectiveError(
            f"topology {counts} is not a design's: 1-{MAX_APPENDAGES} appendages of ≥ 1 segment, "
            f"≤ {MAX_SEGMENTS} segments in all"
        )
    return counts


def _reach(design: Design, tier: str, seed: int, params: Mapping[str, Any]) -> Outcome:
    return _geometric.reach(design, tier=tier)


def _topology_reach(design: Design, tier: str, seed: int, params: Mapping[str, Any]) -> Outcome:
    return _geometric.topology_reach(design, target=params["topology"], tier=tier)


# Seconds per evaluation: fit check on valid two-appendage sampled designs, one core of the
# shared, loaded 2-core machine (0.26 s stopping at the first failing joint, 0.89 s for all).
_GEOMETRIC: tuple[Objective, ...] = (
    Objective(
        "reach",
        "screen",
        "total appendage length (m) of a body whose motors all fit; the fit check stops at the first misfit",
        0.3,
        _reach,
    ),
    Objective(
        "reach",
        "full",
        "total appendage length (m) of a body whose motors all fit; every joint's fit scored",
        0.9,
        _reach,
    ),
    Objective(
        "topology-reach",
        "screen",
        "mean tip reach (m) of a buildable body, less 5 cm per segment off the target topology",
        0.3,
        _topology_reach,
        ("topology",),
    ),
    Objective(
        "topology-reach",
        "full",
        "mean tip reach (m) of a buildable body, less 5 cm per segment off the target topology (all joints)",
        0.9,
        _topology_reach,
        ("topology",),
    ),
)
_REGISTRY: dict[str, Objective] = {o.key: o for o in _GEOMETRIC}
_physics_loaded = False


def _load_physics() -> None:
    """Register every simulation task at every tier (once; silently none without SIM)."""
    global _physics_loaded
    if _physics_loaded:
        return
    _physics_loaded = True
    from backend.evolution import _physics

    try:
        found = _physics.physics_objectives()
    except ImportError:  # the simulation stage (or its API) is not there: geometric only
        return
    for obj in found:
        _REGISTRY.setdefault(obj.key, obj)


def objective_keys() -> list[str]:
    """Every registered ``name/tier``, geometric first."""
    _load_physics()
    return list(_REGISTRY)


def list_objectives() -> list[Objective]:
    """Every registered objective (geometric first, then physics)."""
    _load_physics()
    return list(_REGISTRY.values())


def get_objective(name: str, tier: str | None = None) -> Objective:
    """The objective ``name/tier`` (or ``name`` and ``tier``; no tier: its first tier).

    Raises :class:`ObjectiveError` naming the registered choices.
    """
    if tier is None and "/" in name:
        name, tier = name.split("/", 1)
    key = f"{name}/{tier}" if tier else None
    if key is None or key not in _REGISTRY:
        _load_physics()
    if key is None:
        for obj in _REGISTRY.values():
            if obj.name == name:
                return obj
        raise ObjectiveError(f"unknown objective {name!r}; choose from {sorted(_REGISTRY)}")
    if key not in _REGISTRY:
        raise ObjectiveError(f"unknown objective {key!r}; choose from {sorted(_REGISTRY)}")
    return _REGISTRY[key]


def register_objective(obj: Objective) -> None:
    """Add an objective (a plugin's task); its key must be new."""
    if obj.key in _REGISTRY:
        raise ObjectiveError(f"objective {obj.key} is already registered")
    _REGISTRY[obj.key] = obj
