"""The package's architecture, as its folders show it: layers import only downwards, and nothing circles.

Layers, bottom to top (``LAYERS``): util < sim, sim3d < envs, runs < eval < figures < learners < experiments
< worlds < cli. A module may import its own layer and those below it; the package's root ``deepcov/__init__``
(version, gymnasium registration, ``load_policy``) stands outside the order. No ``importlib`` by name
or file path, and nothing in the package imports ``benchmarks`` or ``tests``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "deepcov"
LAYERS = [
    ["util"],
    ["sim", "sim3d"],
    ["envs", "runs"],
    ["eval"],
    ["figures"],
    ["learners"],
    ["experiments"],
    ["worlds"],
    ["cli"],
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The deepcov modules ``name`` imports (anywhere in the file, functions included)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + [base]).strip(".")
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_subpackage_has_a_layer_and_no_module_sits_at_the_root():
    subpackages = {_layer(m) for m in MODULES if _layer(m)}
    assert subpackages - set(RANK) <= {"checkpoints", "cases", "configs"}, subpackages - set(RANK)
    assert [m for m, p in MODULES.items() if p.parent == PACKAGE and p.name != "__init__.py"] == []


@pytest.mark.parametrize("name", sorted(m for m in MODULES if _layer(m)))
def test_imports_go_down_the_layers(name):
    upward = [t for t in GRAPH[name] if _layer(t) and RANK[_layer(t)] > RANK[_layer(name)]]
    assert not upward, f"{name} imports {upward} from a higher layer"
    assert "deepcov" not in GRAPH[name] or _layer(name) == "cli", f"{name} imports the package root"


def test_no_import_circle():
    done, active = set(), []

    def visit(node):
        if node in active:
            raise AssertionError("import circle: " + " -> ".join(active[active.index(node) :] + [node]))
        if node in done:
            return
        active.append(node)
        for target in sorted(GRAPH[node]):
            visit(target)
        active.pop()
        done.add(node)

    for name in sorted(GRAPH):
        visit(name)


def test_no_import_by_name_and_nothing_from_benchmarks_or_tests():
    for name, path in MODULES.items():
        text = path.read_text()
        assert "importlib.import_module" not in text and "spec_from_file_location" not in text, name
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                assert not any(n.split(".")[0] in ("benchmarks", "tests") for n in names), name
