"""The package's layout: one-way layers, no import cycles, modules of one subject."""

from __future__ import annotations

import tomllib
from pathlib import Path

import grimp

import edgecut

PACKAGE = Path(edgecut.__file__).parent
ROOT = PACKAGE.parents[1]
MAX_LINES = 500


def _graph() -> grimp.ImportGraph:
    return grimp.build_graph("edgecut", exclude_type_checking_imports=True, cache_dir=None)


def _strongly_connected(graph: grimp.ImportGraph) -> list[set[str]]:
    """Tarjan's strongly connected components of the module graph (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[set[str]] = []
    counter = 0
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append(
                        (child, iter(sorted(graph.find_modules_directly_imported_by(child))))
                    )
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.add(member)
                    if member == node:
                        break
                components.append(component)
    return components


def test_no_import_cycle_between_modules_function_level_imports_included() -> None:
    cycles = [sorted(c) for c in _strongly_connected(_graph()) if len(c) > 1]
    assert cycles == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    graph = grimp.ImportGraph()
    for name in ("a", "a.b", "a.c", "a.d"):
        graph.add_module(name)
    graph.add_import(importer="a.b", imported="a.c")
    graph.add_import(importer="a.c", imported="a.b")
    graph.add_import(importer="a.c", imported="a.d")
    assert [sorted(c) for c in _strongly_connected(graph) if len(c) > 1] == [["a.b", "a.c"]]


def test_the_layers_contract_names_every_top_level_module() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (contract,) = [c for c in config["contracts"] if c["type"] == "layers"]
    assert contract["containers"] == ["edgecut"]
    named = {name.strip() for layer in contract["layers"] for name in layer.split("|")}
    children = {
        p.stem if p.is_file() else p.name
        for p in PACKAGE.iterdir()
        if (p.suffix == ".py" and p.name != "__init__.py") or (p / "__init__.py").is_file()
    }
    assert named == children


def test_no_module_is_over_500_lines() -> None:
    long = {
        str(p.relative_to(PACKAGE)): n
        for p in sorted(PACKAGE.rglob("*.py"))
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert long == {}


def test_the_flat_api_resolves_every_name_it_lists() -> None:
    for name in edgecut.__all__:
        assert getattr(edgecut, name) is not None, name
    assert set(edgecut.__all__) <= set(dir(edgecut))
    assert edgecut.reproduce.__module__ == "edgecut.protocol.paper"


def test_an_unknown_flat_name_is_an_attribute_error() -> None:
    import pytest

    with pytest.raises(AttributeError, match="no attribute 'reproduse'"):
        _ = edgecut.reproduse  # type: ignore[attr-defined]


def test_importing_the_package_or_its_cli_loads_no_heavy_dependency() -> None:
    import subprocess
    import sys

    code = (
        "import sys, edgecut, edgecut.cli; "
        "print(sorted(m for m in ('sklearn', 'mujoco', 'numba', 'scipy', 'matplotlib') "
        "if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
