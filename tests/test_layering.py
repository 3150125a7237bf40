"""The package layering, read from the source: every import (top level, inside functions,
under ``TYPE_CHECKING``) points down the pipeline, and no module imports itself round."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS: dict[str, int] = {
    "backend.jobs": 0,
    "backend.design": 1,
    "backend.compiler": 2,
    "backend.genome": 3,
    "backend.fabrication": 4,
    "backend.simulation": 5,
    "backend.evolution": 6,
    "backend.service": 7,
    "backend.api": 8,
    "frontend": 9,
    "app": 10,
}
"""Rank of each package: a package may import only packages of a lower rank (and itself).
``backend.jobs`` knows no domain: it is below everything and imports none of them."""
TOP = ("backend", "frontend", "app")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package(module: str) -> str | None:
    """The layered package a module belongs to (``backend.genome._model`` → ``backend.genome``)."""
    for name in sorted(LAYERS, key=len, reverse=True):
        if module == name or module.startswith(name + "."):
            return name
    return None


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """(imported module, line, at module top level) of every import in ``path``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    me = _module_name(path)
    is_pkg = path.name == "__init__.py"
    top_level = {id(n) for n in tree.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = me.split(".")
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # `from pkg import sub` imports the submodule when it is one
            names = [f"{mod}.{a.name}" if _is_module(f"{mod}.{a.name}") else mod for a in node.names]
        else:
            continue
        out += [(n, node.lineno, id(node) in top_level) for n in names]
    return out


def _is_module(name: str) -> bool:
    p = ROOT.joinpath(*name.split("."))
    return p.with_suffix(".py").is_file() or (p / "__init__.py").is_file()


def _sources() -> list[Path]:
    return sorted(p for top in TOP for p in (ROOT / top).rglob("*.py") if "__pycache__" not in p.parts)


def test_every_package_has_a_layer():
    packages = {".".join(p.relative_to(ROOT).parts[:2]) for p in (ROOT / "backend").glob("*/__init__.py")}
    assert packages <= set(LAYERS), f"place these in LAYERS: {sorted(packages - set(LAYERS))}"


def test_imports_point_down_the_pipeline():
    bad: set[str] = set()
    for path in _sources():
        mine = _package(_module_name(path))
        if mine is None:
            continue
        for name, line, _ in _imports(path):
            theirs = _package(name)
            if theirs is None or theirs == mine:
                continue
            if LAYERS[theirs] >= LAYERS[mine]:
                bad.add(f"{path.relative_to(ROOT)}:{line}: {mine} imports {name} ({theirs} is not below it)")
    assert not bad, "\n".join(sorted(bad))


def test_jobs_imports_no_domain_package():
    for path in (ROOT / "backend" / "jobs").rglob("*.py"):
        for name, line, _ in _imports(path):
            assert not name.startswith(("backend.", "frontend", "app")) or name.startswith("backend.jobs"), (
                f"{path.relative_to(ROOT)}:{line} imports {name}"
            )


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every cycle a depth-first walk of ``graph`` meets (each as the path round it)."""
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d) :] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return cycles


def test_the_cycle_finder_finds_cycles():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_no_import_cycle_between_modules():
    """Top-level imports only: a function-local import runs after every module is loaded."""
    graph: dict[str, set[str]] = {}
    for path in _sources():
        me = _module_name(path)
        deps = graph.setdefault(me, set())
        for name, _, top in _imports(path):
            if top and _package(name) is not None and name != me:
                deps.add(name)
    cycles = _cycles(graph)
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)
