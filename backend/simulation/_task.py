"""Tasks: a base class, their shared config fields, and the registry (``load("rotate")``).

A task is a module with a typed config (a frozen dataclass, a docstring per field) and a
:class:`Task` subclass whose functions are vectorised over a batch of environments: each
takes a :class:`~backend.simulation._model.SimState` (arrays (N, ...)) and the per-env task
state (a dict of (N, ...) arrays: goals, start positions, contact flags, pulling forces)
and returns (N, ...) arrays. The reward is the paper's named terms times the config's
weights, every weighted term returned so it can be logged. Tuned learning
hyperparameters live elsewhere (LEARN's presets), not in the task.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from backend.fabrication._hardware import CONTROL_HZ
from backend.simulation._model import Layout, Mount, SimState

TaskState = dict[str, np.ndarray]
"""Per-env task state: name -> (N, ...) array."""


@dataclass(frozen=True)
class TaskConfig:
    """Fields every task has."""

    objects: str = "training"
    """Object group or one object's name (:func:`~backend.simulation._objects.object_names`):
    ``training`` = the 16 analogs with equal environments per object, ``leap`` = the 7.5 cm cube."""
    control_hz: float = CONTROL_HZ
    """Rate of the joint position targets (the paper's 30 Hz)."""
    action_scale_rad: float = 1.0
    """An action of ±1 moves a joint's target this far from the neutral pose (then clipped to
    the joint's limits): wide enough to reach most of a typical 2-3 rad range."""
    episode_s: float = 20.0
    """Training episode length (time-out)."""
    fitness_window_s: float = 30.0
    """Length of the fitness replay, in which nothing ends early."""
    screen_window_s: float = 8.0
    """Length of the ``screen`` tier's window (the same fitness, shortened)."""
    weights: Mapping[str, float] = field(default_factory=dict)
    """Reward term -> weight (the paper's reward table)."""


class Task(ABC):
    """One task; subclasses set :attr:`name` and :attr:`config_cls` and register themselves."""

    name: ClassVar[str]
    config_cls: ClassVar[type[TaskConfig]]
    uses_sensors: ClassVar[bool] = True
    """Whether its functions read ``sensordata``. If not, :func:`prepare` returns models with
    sensors disabled (``mjDSBL_SENSOR``), which saves their cost at every physics step."""

    def __init__(self, config: TaskConfig) -> None:
        self.config = config

    # --- scene -------------------------------------------------------------------------
    @abstractmethod
    def mounts(self, *, root_extent_z_m: float, object_height_m: float) -> list[Mount]:
        """Mount candidates the neutral-pose search tries (the first is the nominal one);
        ``root_extent_z_m``: the root's highest point above its origin (design frame)."""

    def table_top_z_m(self) -> float | None:
        """Height of the table top in the world, or ``None`` for no table."""
        return None

    # --- per-env task state ------------------------------------------------------------
    @abstractmethod
    def init_state(self, lay: Layout, state: SimState, q0: np.ndarray, rng: np.random.Generator) -> TaskState:
        """Task state at the start of an episode from the (settled) start ``state`` and the
        neutral pose ``q0`` (nu,); always holds ``q0`` (N, nu)."""

    def advance(self, lay: Layout, state: SimState, ts: TaskState, time_s: np.ndarray) -> TaskState:
        """Task state after a control step (goal advance, contact flags, force schedule);
        ``time_s`` (N,) seconds since the episode started."""
        return ts

    def applied_force(self, lay: Layout, ts: TaskState, *, fitness: bool) -> np.ndarray | None:
        """(N, 6) world force and torque on the object (``xfrc_applied``), or ``None``."""
        return None

    # --- observations, reward, ends ----------------------------------------------------
    @abstractmethod
    def observe(self, lay: Layout, state: SimState, ts: TaskState, prev_ctrl: np.ndarray) -> np.ndarray:
        """(N, obs_dim) policy observation (privileged: includes the object's state)."""

    @abstractmethod
    def reward_terms(
        self, lay: Layout, state: SimState, ts: TaskState, action: np.ndarray, ctrl: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Unweighted reward terms, each (N,), named as the config's weights."""

    def reward(
        self,
        lay: Layout,
        state: SimState,
        ts: TaskState,
        action: np.ndarray,
        ctrl: np.ndarray,
        terminated: np.ndarray | None = None,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(total (N,), weighted terms name -> (N,)); ``terminated`` (N,) adds the ``drop`` term."""
        raw = self.reward_terms(lay, state, ts, action, ctrl)
        raw["drop"] = np.zeros(state.n) if terminated is None else terminated.astype(np.float64)
        terms = {k: self.config.weights[k] * v for k, v in raw.items()}
        return np.sum(list(terms.values()), axis=0), terms

    @abstractmethod
    def terminated(self, lay: Layout, state: SimState, ts: TaskState) -> np.ndarray:
        """(N,) bool: the episode ends early (object dropped, tipped, escaped)."""

    # --- fitness -----------------------------------------------------------------------
    @abstractmethod
    def fitness_rate(self, lay: Layout, state: SimState, ts: TaskState) -> np.ndarray:
        """(N,) the fitness integrand: fitness = its time integral / window length."""

    def fitness_from_integral(self, integral: np.ndarray, window_s: float) -> np.ndarray:
        """Fitness from the integral of :meth:`fitness_rate` over the window (default: its mean)."""
        return integral / window_s

    # --- actions -----------------------------------------------------------------------
    def action_to_ctrl(self, lay: Layout, q0: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Joint position targets (N, nu) from actions in [-1, 1] (N, nu)."""
        a = np.clip(action, -1.0, 1.0)
        return np.clip(q0 + self.config.action_scale_rad * a, lay.ctrl_low, lay.ctrl_high)

    @property
    def control_dt_s(self) -> float:
        return 1.0 / self.config.control_hz


_REGISTRY: dict[str, type[Task]] = {}


def register(cls: type[Task]) -> type[Task]:
    """Class decorator: make a task loadable by its :attr:`~Task.name`."""
    _REGISTRY[cls.name] = cls
    return cls


def task_names() -> tuple[str, ...]:
    """Names of the registered tasks."""
    _import_tasks()
    return tuple(sorted(_REGISTRY))


def _import_tasks() -> None:
    from backend.simulation import _pick, _rotate  # noqa: F401  (registers them)


def resolve_config(cls: type[TaskConfig], overrides: Mapping[str, Any] | None) -> TaskConfig:
    """``cls()`` with ``overrides`` (field -> value; ``weights`` merges into the defaults).
    Unknown fields or weight names raise ``ValueError``."""
    base = cls()
    if not overrides:
        return base
    names = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise ValueError(f"unknown {cls.__name__} field(s) {bad}; fields: {sorted(names)}")
    values = dict(overrides)
    if "weights" in values:
        unknown = sorted(set(values["weights"]) - set(base.weights))
        if unknown:
            raise ValueError(f"unknown reward term(s) {unknown}; terms: {sorted(base.weights)}")
        values["weights"] = {**base.weights, **values["weights"]}
    return dataclasses.replace(base, **values)


def load(name: str, overrides: Mapping[str, Any] | None = None) -> Task:
    """The registered task ``name`` with its config and ``overrides``; unknown -> ``KeyError``."""
    _import_tasks()
    if name not in _REGISTRY:
        raise KeyError(f"unknown task {name!r}; tasks: {', '.join(sorted(_REGISTRY))}")
    cls = _REGISTRY[name]
    return cls(resolve_config(cls.config_cls, overrides))
