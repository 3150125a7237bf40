"""Job kinds by name: ``"kit.build"`` → ``"backend.fabrication._jobs:build_kit_job"``.

A kind is registered as an import path, not a function object, so that a process-pool
child, a Ray worker or a ``morpho worker`` in another process imports the code itself.
The store records the resolved path with each job at submission; a worker runs that path
and needs no registry of its own.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from typing import Any, TypeVar

from backend.jobs._types import UnknownKind

_KINDS: dict[str, str] = {}
_NAME = re.compile(r"[a-z][a-z0-9_]*(\.[a-z][a-z0-9_]*)*")
_TARGET = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*")

F = TypeVar("F", bound=Callable[..., Any])


def register_kind(name: str, target: str) -> None:
    """Register job kind ``name`` (dotted lowercase, e.g. ``"kit.build"``) as ``"module:function"``.

    The function is ``fn(ctx: JobContext, params: dict) -> dict`` at module top level.
    Registering the same pair twice is a no-op; a different target for a taken name is a
    ``ValueError`` (two meanings for one name would depend on import order)."""
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise ValueError(f"job kind name {name!r}: expected dotted lowercase words like 'kit.build'")
    if not isinstance(target, str) or _TARGET.fullmatch(target) is None:
        raise ValueError(f"job kind target {target!r}: expected 'package.module:function'")
    old = _KINDS.get(name)
    if old is not None and old != target:
        raise ValueError(f"job kind {name!r} is already registered as {old!r}")
    _KINDS[name] = target


def job_kind(name: str) -> Callable[[F], F]:
    """Decorator form of :func:`register_kind` for a module-level function."""

    def deco(fn: F) -> F:
        if "<locals>" in fn.__qualname__:
            raise ValueError(f"job kind {name!r}: {fn.__qualname__} is not at module top level")
        register_kind(name, f"{fn.__module__}:{fn.__qualname__}")
        return fn

    return deco


def kind_target(name: str) -> str:
    """The import path of registered kind ``name``, else :class:`UnknownKind`."""
    try:
        return _KINDS[name]
    except (KeyError, TypeError):
        known = ", ".join(sorted(_KINDS)) or "none registered"
        raise UnknownKind(f"unknown job kind {name!r} (known: {known})") from None


def registered_kinds() -> dict[str, str]:
    """A copy of the registry: kind name → import path."""
    return dict(_KINDS)


def resolve_target(target: str) -> Callable[..., Any]:
    """Import ``"module:attr.path"`` and return the callable, else :class:`UnknownKind`."""
    if not isinstance(target, str) or _TARGET.fullmatch(target) is None:
        raise UnknownKind(f"job target {target!r}: expected 'package.module:function'")
    module_name, attr_path = target.split(":", 1)
    try:
        obj: Any = importlib.import_module(module_name)
        for part in attr_path.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise UnknownKind(f"job target {target!r} does not resolve: {exc}") from None
    if not callable(obj):
        raise UnknownKind(f"job target {target!r} is not callable")
    return obj
