"""The import rules of ``docs/architecture.md`` ("Layers and imports"), checked on the source.

Every module of the package is parsed with :mod:`ast`; its imports (top level, inside
functions and classes, and under ``if TYPE_CHECKING``) are resolved to frictionlab
modules.  The stages ``models -> identification -> design -> runtime`` and the base
layer :mod:`frictionlab.io` may import only what their row of the table allows; no
module imports a private name (``_x``) of another module; the import graph has no
cycle.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

PACKAGE_DIRS = {
    "frictionlab": ROOT / "frictionlab",
    "frictionlab.models": ROOT / "models",
    "frictionlab.identification": ROOT / "identification",
    "frictionlab.design": ROOT / "design",
    "frictionlab.runtime": ROOT / "runtime",
    "frictionlab.configs": ROOT / "configs",
}
"""Import name -> folder, as ``[tool.setuptools.package-dir]`` of ``pyproject.toml``."""

BASE = ("frictionlab.errors", "frictionlab.io")
"""The base layer every stage may import: the exception hierarchy and the I/O modules."""

ALLOWED = {
    "frictionlab.models": ("frictionlab.models", *BASE),
    "frictionlab.identification": ("frictionlab.models", "frictionlab.identification", *BASE),
    "frictionlab.design": ("frictionlab.models", "frictionlab.identification",
                           "frictionlab.design", *BASE),
    "frictionlab.runtime": ("frictionlab.models", "frictionlab.runtime", *BASE),
    # the log schema (column names, units, plausible ranges) is pure data without imports
    "frictionlab.io": ("frictionlab.io", "frictionlab.errors", "frictionlab.models.signals"),
    "frictionlab.errors": (),
}
"""Layer (package prefix) -> the package prefixes its modules may import."""

LEAVES = {
    "frictionlab.errors": (),
    "frictionlab.io.version": (),
    "frictionlab.models.signals": ("frictionlab.errors",),
    "frictionlab.models.parameters": ("frictionlab.errors",),
}
"""Pure-data modules every layer may use -> the only frictionlab modules they may import."""

TOP_ONLY = ("frictionlab.cli", "frictionlab.commands")
"""The CLI: no other module imports it (the pipeline and the stages are called by it)."""

TEMPORARY_EXCEPTIONS: set[tuple[str, str]] = set()
"""``(layer, module)`` imports tolerated while a move is under way (none)."""


@dataclass(frozen=True)
class Import:
    """One imported frictionlab module (and the name taken from it, if any)."""

    source: str  # importing module
    target: str  # imported module
    name: str | None  # ``from target import name`` (None for a module import)
    line: int


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for package, folder in PACKAGE_DIRS.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            if package == "frictionlab" and parts and parts[0] in ("models", "identification",
                                                                   "design", "runtime",
                                                                   "configs"):
                continue  # not part of the tree (mapped packages live elsewhere)
            if any(p.startswith(".") or p == "__pycache__" for p in parts):
                continue
            mods[".".join([package, *parts])] = path
    return mods


MODULES = _modules()


def _is_package(module: str) -> bool:
    return MODULES[module].name == "__init__.py"


def _absolute(module: str, level: int, name: str | None) -> str:
    """The absolute name of ``from <level dots><name> import ...`` inside `module`."""
    if level == 0:
        return name or ""
    base = module.split(".")
    if not _is_package(module):
        base = base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join([*base, name] if name else base)


def _imports(module: str) -> list[Import]:
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"), str(MODULES[module]))
    found: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "frictionlab":
                    found.append(Import(module, _known(alias.name), None, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(module, node.level, node.module)
            if target.split(".")[0] != "frictionlab":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in MODULES:  # ``from frictionlab import mdf``: a module
                    found.append(Import(module, sub, None, node.lineno))
                else:
                    found.append(Import(module, _known(target), alias.name, node.lineno))
    return found


def _known(name: str) -> str:
    """`name`, or its longest prefix that is a module of the package."""
    parts = name.split(".")
    while parts and ".".join(parts) not in MODULES:
        parts.pop()
    assert parts, f"import of {name!r}: no such frictionlab module"
    return ".".join(parts)


IMPORTS = {module: _imports(module) for module in MODULES}


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def _layer(module: str) -> str | None:
    for layer in sorted(ALLOWED, key=len, reverse=True):
        if _within(module, layer):
            return layer
    return None


def test_the_modules_are_found():
    for name in ("frictionlab.cli", "frictionlab.io.record", "frictionlab.models.brush",
                 "frictionlab.runtime.api", "frictionlab.design.observer",
                 "frictionlab.identification.api"):
        assert name in MODULES
    assert sum(1 for m in MODULES if _layer(m) == "frictionlab.io") >= 8


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_a_layer_imports_only_what_it_may(layer):
    bad = []
    for module, imports in IMPORTS.items():
        if _layer(module) != layer:
            continue
        for imp in imports:
            if (layer, imp.target) in TEMPORARY_EXCEPTIONS:
                continue
            if not any(_within(imp.target, ok) for ok in ALLOWED[layer]):
                bad.append(f"{MODULES[module].relative_to(ROOT)}:{imp.line}: "
                           f"{module} imports {imp.target}")
    bad = list(dict.fromkeys(bad))
    assert not bad, f"{layer} may import only {ALLOWED[layer]}:\n" + "\n".join(bad)


@pytest.mark.parametrize("module", sorted(LEAVES))
def test_a_leaf_imports_almost_nothing_of_frictionlab(module):
    assert {i.target for i in IMPORTS[module]} <= set(LEAVES[module])


def test_only_the_cli_imports_the_cli():
    bad = sorted({f"{MODULES[imp.source].relative_to(ROOT)}:{imp.line}: {imp.target}"
                  for imports in IMPORTS.values() for imp in imports
                  if any(_within(imp.target, c) for c in TOP_ONLY)
                  and not any(_within(imp.source, c) for c in TOP_ONLY)})
    assert not bad, "modules outside the CLI import a command module:\n" + "\n".join(bad)


def test_no_module_imports_a_private_name_of_another():
    bad = [f"{MODULES[imp.source].relative_to(ROOT)}:{imp.line}: {imp.name} from {imp.target}"
           for imports in IMPORTS.values() for imp in imports
           if imp.name and imp.name.startswith("_") and not imp.name.startswith("__")
           and imp.target != imp.source]
    assert not bad, "private names imported from another module:\n" + "\n".join(bad)


def _cycles(imports: dict[str, list[Import]]) -> list[list[str]]:
    """The import cycles (strongly connected components of more than one module)."""
    graph = {m: sorted({i.target for i in imports[m] if i.target != m}) for m in imports}
    # Tarjan's strongly connected components (iterative)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    sccs: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    scc = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        scc.append(w)
                        if w == node:
                            break
                    if len(scc) > 1:
                        sccs.append(sorted(scc))
                continue
            if child not in index:
                index[child] = low[child] = counter
                counter += 1
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(graph[child])))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return sccs


def test_no_import_cycles():
    cycles = _cycles(IMPORTS)
    assert not cycles, "import cycles (top-level or function-local imports):\n" + "\n".join(
        " <-> ".join(c) for c in cycles)


def test_the_cycle_check_sees_a_cycle():
    imports = {m: list(v) for m, v in IMPORTS.items()}
    imports["frictionlab.models.brush"].append(
        Import("frictionlab.models.brush", "frictionlab.runtime.api", None, 0))
    assert any("frictionlab.models.brush" in c for c in _cycles(imports))
