"""The floor plan holds: imports run down the layers (fapplayer.layers), no cycles, no module
reads another's private names, and docs/architecture.md shows the same table.

Every import is read from source (fapplayer.modules), lazy ones inside functions included.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from fapplayer import layers, modules

PROJECT = Path(__file__).resolve().parents[1]
#: Private names of the standard library and of namedtuples that are meant to be used.
PUBLIC_UNDERSCORE = {"_exit", "_getframe", "_replace", "_asdict", "_fields", "_current_frames", "_make"}
#: Another library's internals a benchmark builds on, on purpose: (file, name, why).
THIRD_PARTY = {("bench_antialias.py", "_configure_main_framebuffer"):
               "the multisampled baseline is pyrender's own framebuffer set-up, restored in our subclass"}


def layer_breaks(imports: dict[str, list[tuple[str, int]]]) -> list[str]:
    """Every import that runs against the layers: 'importer:line -> imported (why)'."""
    allowed = {(a, b) for a, b, _ in layers.COMPAT}
    out = []
    for importer, targets in sorted(imports.items()):
        here = layers.unit_of(importer)
        if here is None:
            out.append(f"{importer}: in no unit of fapplayer.layers.UNITS")
            continue
        for target, line in targets:
            there = layers.unit_of(target)
            if there is None or there[0] == here[0] or (importer, target) in allowed:
                continue
            if there[1] >= here[1]:
                out.append(f"{importer}:{line} -> {target} ({here[0]} is on layer {here[1]}, {there[0]} on {there[1]})")
    return out


def cycles(imports: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """The import cycles between modules (strongly connected sets of more than one module)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w, _ in imports.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(imports):
        if v not in index:
            visit(v)
    return found


def package_imports() -> dict[str, list[tuple[str, int]]]:
    """module -> [(imported package module, line)], every import of the package's source."""
    return {m: [(t, line) for t, line, _ in modules.imports_of(m)] for m in modules.package_modules()}


def test_every_import_runs_down_the_layers():
    assert layer_breaks(package_imports()) == []


def test_no_import_cycles():
    assert cycles(package_imports()) == []


def test_the_check_fails_on_a_wrong_way_import_and_a_cycle():
    imports = package_imports()
    imports["fapplayer.files"] = imports["fapplayer.files"] + [("fapplayer.play.player", 1)]
    assert layer_breaks(imports) == ["fapplayer.files:1 -> fapplayer.play.player (files is on layer 1, play on 10)"]
    imports["fapplayer.errors"] = [("fapplayer.stopping", 1)]
    imports["fapplayer.stopping"] = [("fapplayer.errors", 2)]
    assert ["fapplayer.errors", "fapplayer.stopping"] in cycles(imports)


def test_a_lazy_import_inside_a_function_counts(tmp_path, monkeypatch):
    source = "def f():\n    from .play import player\n"
    monkeypatch.setitem(modules.package_modules(), "fapplayer.zz_lazy", tmp_path / "zz_lazy.py")
    (tmp_path / "zz_lazy.py").write_text(source)
    modules.imports_of.cache_clear()
    try:
        assert ("fapplayer.play.player", 2, ()) in modules.imports_of("fapplayer.zz_lazy")
    finally:
        modules.imports_of.cache_clear()


def _private_reads(path: Path, module: str | None) -> list[str]:
    """Reads of another module's private names in one file: `from x import _y`, `x._y` on an
    imported fapplayer module, and in tests and benchmarks `obj._y` on anything but self/cls."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    own_code = module is not None
    imported_modules: set[str] = set()
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            source = node.module or ""
            if node.level == 0 and not source.startswith("fapplayer"):
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    out.append(f"{path.name}:{node.lineno} imports {alias.name} from {source or '.'}")
                imported_modules.add(alias.asname or alias.name)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("fapplayer"):
                    imported_modules.add((alias.asname or alias.name).split(".")[0])
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute):
            continue
        name = node.attr
        if not name.startswith("_") or name.startswith("__") or name in PUBLIC_UNDERSCORE:
            continue
        owner = node.value
        base = owner
        while isinstance(base, ast.Attribute):
            base = base.value
        base_name = base.id if isinstance(base, ast.Name) else None
        if base_name in ("self", "cls"):
            continue
        if (path.name, name) in THIRD_PARTY:
            continue
        if base_name in imported_modules or not own_code:
            out.append(f"{path.name}:{node.lineno} reads .{name} of {ast.unparse(owner)}")
    return out


def test_no_module_reads_another_modules_private_names():
    found = []
    for module, path in modules.package_modules().items():
        found += _private_reads(path, module)
    for folder in ("tests", "benchmarks", "tools"):
        for path in sorted((PROJECT / folder).glob("*.py")):
            found += _private_reads(path, None)
    assert found == []


def test_the_architecture_document_shows_the_layers_table():
    doc = (PROJECT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert layers.BEGIN in doc and layers.END in doc, "docs/architecture.md lacks the generated layers table"
    assert layers.with_table(doc) == doc, "regenerate it: python -m fapplayer.layers --write docs/architecture.md"


@pytest.mark.parametrize("unit,layer,_", layers.UNITS)
def test_every_unit_named_exists_or_is_announced(unit, layer, _):
    """A unit of the table is a module or package of the source (web and export arrive with their issues)."""
    root = Path(modules.ROOT)
    folder = root / unit.replace(".", "/")
    assert folder.is_dir() or folder.with_suffix(".py").is_file() or unit in ("web", "export", "fit", "meshgraph")


@pytest.mark.parametrize("path", ["fapplayer.face.model:FaceModel", "fapplayer.face.model:FacePart",
                                  "fapplayer.face.model:FeaturePoint", "fapplayer.mpeg4.fapu:Fapu",
                                  "fapplayer.stream:FapStream", "fapplayer.errors:FapFormatError",
                                  "fapplayer.errors:FaceFormatError", "fapplayer.batch.worker:Job",
                                  "fapplayer.batch.items:BatchItem", "fapplayer.batch.report:ItemStatus",
                                  "fapplayer.face:builtin_head", "fapplayer.face.ict:ict_number"])
def test_the_paths_pickles_and_earlier_scripts_use_still_resolve(path):
    """A pickle names its classes by module and name (batch jobs cross processes, the ICT head is
    cached); ICT's fidelity tool imports 0.1's names. Each must still be found where it was."""
    import importlib
    import pickle

    module, name = path.split(":")
    found = getattr(importlib.import_module(module), name)
    if isinstance(found, type) and not issubclass(found, BaseException):
        assert pickle.whichmodule(found, name) in (module, found.__module__)


#: Functions allowed past MAX_FUNCTION_LINES, with why (their docstrings say so too).
LONG_FUNCTIONS = {"fapplayer.dffd.sibson_kernel:sibson_kernel": "a numba kernel compiled to one loop"}
MAX_FILE_LINES, MAX_FUNCTION_LINES = 500, 120


def test_no_source_file_over_500_lines_and_no_function_over_120():
    """The house stays easy to live in: small modules, functions that fit on a screen."""
    long_files, long_functions = [], []
    for module, path in modules.package_modules().items():
        text = path.read_text(encoding="utf-8")
        if len(text.splitlines()) > MAX_FILE_LINES:
            long_files.append(f"{module}: {len(text.splitlines())} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                size = node.end_lineno - node.lineno + 1
                if size > MAX_FUNCTION_LINES and f"{module}:{node.name}" not in LONG_FUNCTIONS:
                    long_functions.append(f"{module}:{node.name}: {size} lines")
    assert long_files == [] and long_functions == []
