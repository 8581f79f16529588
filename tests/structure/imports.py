"""The import graph of the project's own packages, read from the source (every ``import``
statement, at any depth: module level, ``TYPE_CHECKING`` blocks and functions alike)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Module:
    name: str
    path: Path
    tree: ast.Module

    @property
    def is_package(self) -> bool:
        return self.path.name == "__init__.py"


def modules(*packages: str) -> dict[str, Module]:
    """Every module of ``packages`` (top-level package names under the repository root)."""
    out = {}
    for pkg in packages:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            name = ".".join(parts)
            out[name] = Module(name, path, ast.parse(path.read_text(encoding="utf-8")))
    return out


def _base(mod: Module, node: ast.ImportFrom) -> str:
    """The absolute module an ImportFrom reads from."""
    if not node.level:
        return node.module or ""
    pkg = mod.name.split(".") if mod.is_package else mod.name.split(".")[:-1]
    pkg = pkg[:len(pkg) - (node.level - 1)]
    return ".".join(pkg + ([node.module] if node.module else []))


@dataclass(frozen=True)
class Imported:
    """One imported name: the module it comes from, the name (None: the module itself),
    the local name it is bound to, and the line."""

    source: str
    name: str | None
    alias: str
    line: int


def imports(mod: Module, known: dict[str, Module]) -> Iterator[Imported]:
    """Every import in ``mod``; a ``from P import x`` of a submodule x is the module P.x."""
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield Imported(a.name, None, a.asname or a.name, node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = _base(mod, node)
            for a in node.names:
                full = f"{base}.{a.name}"
                if full in known:
                    yield Imported(full, None, a.asname or a.name, node.lineno)
                else:
                    yield Imported(base, a.name, a.asname or a.name, node.lineno)


def graph(known: dict[str, Module]) -> dict[str, set[str]]:
    """Module → the project modules it imports."""
    out: dict[str, set[str]] = {}
    for name, mod in known.items():
        deps = set()
        for imp in imports(mod, known):
            src = imp.source
            while src and src not in known:  # import a.b.c of a package's attribute
                src = src.rpartition(".")[0]
            if src and src != name:
                deps.add(src)
        out[name] = deps
    return out


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each as a list."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_uses(mod: Module, known: dict[str, Module]) -> Iterator[str]:
    """``from M import _x`` and ``m._x`` (m a project module imported here) in ``mod``."""
    aliases: dict[str, str] = {}
    for imp in imports(mod, known):
        if imp.name is not None and private(imp.name) and imp.source.split(".")[0] in ROOTS:
            yield f"{mod.name}:{imp.line}: from {imp.source} import {imp.name}"
        if imp.name is None and imp.source in known:
            aliases[imp.alias] = imp.source
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Attribute) and private(node.attr):
            target = _dotted(node.value)
            src = aliases.get(target) if target else None
            if src is None and target in known:  # import a.b.c; a.b.c._x
                src = target
            if src is not None and src != mod.name:
                yield f"{mod.name}:{node.lineno}: {target}.{node.attr} (module {src})"


ROOTS = ("rig", "twin")


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    return None
