"""The package's own modules and the imports between them, read from their source.

The one answer to "which modules of fapplayer does this code depend on": the cache keys hash
the source of every module a cached result was computed by (cache.code_hash), and the layer
test checks every import, lazy ones inside functions included, against docs/architecture.md.
Reading the source (ast) instead of importing means nothing is loaded or run to answer.
"""
from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

PACKAGE = __package__ or "fapplayer"
ROOT = Path(__file__).resolve().parent


@cache
def package_modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> source file (a package is its __init__.py)."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join((PACKAGE, *parts))] = path
    return out


def _absolute(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute name of a relative import `level` dots up from `module`."""
    base = module.split(".") if is_package else module.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


@cache
def imports_of(module: str) -> tuple[tuple[str, int, tuple[str, ...]], ...]:
    """The package modules `module` imports: (module, line, names taken from it), lazy imports included.

    `from .x import y` counts as an import of `x.y` when `y` is a module, else of `x` (with `y`
    among the names); `import fapplayer.x` of `x`.
    """
    modules = package_modules()
    path = modules[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    is_package = path.name == "__init__.py"
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = (_absolute(module, is_package, node.level, node.module) if node.level
                      else node.module or "")
            if target != PACKAGE and not target.startswith(PACKAGE + "."):
                continue
            names = []
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in modules:
                    found.append((sub, node.lineno, ()))
                else:
                    names.append(alias.name)
            if names or not node.names:
                found.append((target, node.lineno, tuple(names)))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == PACKAGE or alias.name.startswith(PACKAGE + "."):
                    found.append((alias.name, node.lineno, ()))
    return tuple(f for f in found if f[0] in modules)


def dependencies(*roots: str) -> list[str]:
    """`roots` and every package module they import, transitively (the packages that hold them too)."""
    modules = package_modules()
    seen: set[str] = set()
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in seen or name not in modules:
            continue
        seen.add(name)
        todo.extend(target for target, _, _ in imports_of(name))
        parent = name.rpartition(".")[0]
        if parent:  # importing a.b.c runs a/__init__.py and a/b/__init__.py first
            todo.append(parent)
    return sorted(seen)


def source_bytes(module: str) -> bytes:
    """The source of one package module."""
    return package_modules()[module].read_bytes()
