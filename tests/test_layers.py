"""The import rules: layers import downwards only, ``collar_gym`` without PyTorch, no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("collar_gym", "classifiers", "agents")
#: What each package may not import, at any level of a module (lazy imports included).
FORBIDDEN = {
    "collar_gym": ("classifiers", "agents", "torch"),
    "classifiers": ("agents",),
    "agents": (),
}


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            found[name] = path
    return found


MODULES = _modules()


def _imported(node: ast.Import | ast.ImportFrom, module: str) -> list[str]:
    """The modules an import statement names (a name of a package that is a module, too)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    if node.level:  # relative: from the module's package
        package = module.split(".")
        if not MODULES[module].name == "__init__.py":
            package = package[:-1]
        package = package[: len(package) - node.level + 1]
        base = ".".join([*package, base] if base else package)
    return [base] + [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]


def _imports(module: str, top_level_only: bool) -> set[str]:
    tree = ast.parse(MODULES[module].read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import | ast.ImportFrom):
            found.update(_imported(node, module))
    return found


@pytest.mark.parametrize("package", PACKAGES)
def test_layers_import_downwards_only(package):
    wrong = []
    for module in (m for m in MODULES if m.split(".")[0] == package):
        for target in _imports(module, top_level_only=False):
            if target.split(".")[0] in FORBIDDEN[package]:
                wrong.append(f"{module} imports {target}")
    assert not wrong, wrong


def test_no_import_cycle_at_module_level():
    graph = {
        m: {t for t in _imports(m, top_level_only=True) if t in MODULES and t != m} for m in MODULES
    }
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        path.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                cycle = path[path.index(target) :] + [target]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        path.pop()
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)


def test_the_data_layer_imports_itself_at_module_level_only():
    """An import below module level (in a function) inside the data layer is how a cycle hides."""
    lazy = []
    for module in (m for m in MODULES if m.startswith("collar_gym.data")):
        inner = _imports(module, top_level_only=False) - _imports(module, top_level_only=True)
        lazy += [
            f"{module} imports {t} below module level" for t in inner if t.startswith("collar_gym")
        ]
    assert not lazy, lazy
