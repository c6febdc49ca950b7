"""The architecture, checked from the source: imports run one way inside each package, and no package imports another.

The import graph is read with ``ast`` (nothing is imported), so an import inside a function counts as much as one at
the top of a module; only imports under ``if TYPE_CHECKING:`` are left out, since they never run. A module that
imports a name from a package (``from trajgen import x``) depends on that package's ``__init__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("trajgen", "slgcm", "gridstats", "gridnav")


def module_files(src: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of ``src/<package>``."""
    out = {}
    for path in sorted((src / package).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` except those under ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and ast.unparse(child.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
                stack.extend(child.orelse)
                continue
            stack.append(child)


def imported_modules(path: Path, module: str, is_package: bool, known: set[str]) -> set[str]:
    """Absolute dotted names of what the module at ``path`` imports.

    ``from a import b`` gives ``a.b`` when that is one of the ``known`` modules and ``a`` otherwise (a name taken
    from ``a`` runs ``a``); ``import a.b`` gives ``a.b``.
    """
    tree = ast.parse(path.read_text(), filename=str(path))
    here = module.split(".") if is_package else module.split(".")[:-1]
    names = set()
    for node in _runtime_nodes(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + 1]
                origin = ".".join(base + ([node.module] if node.module else []))
            else:
                origin = node.module or ""
            for alias in node.names:
                sub = f"{origin}.{alias.name}"
                names.add(sub if sub in known else origin)
    return names


def import_graph(src: Path, package: str) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """Edges between the package's own modules, and the other top-level packages each module imports."""
    files = module_files(src, package)
    graph, foreign = {}, {}
    for module, path in files.items():
        names = imported_modules(path, module, path.name == "__init__.py", set(files))
        graph[module] = {n for n in names if n in files and n != module}
        foreign[module] = {n.split(".")[0] for n in names} & (set(PACKAGES) - {package})
    return graph, foreign


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle_inside_a_package(package):
    graph, _ = import_graph(ROOT / "packages" / package / "src", package)
    assert len(graph) > 5  # the walk found the package's modules
    assert cycles(graph) == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_package_imports_another(package):
    _, foreign = import_graph(ROOT / "packages" / package / "src", package)
    assert {m: sorted(f) for m, f in foreign.items() if f} == {}


def _plant(src: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        (src / rel).write_text(text)
    return src


def test_the_checker_finds_planted_cycles_and_cross_imports(tmp_path):
    src = _plant(tmp_path, {
        "slgcm/__init__.py": "from slgcm.model import Net\n",
        "slgcm/model.py": "import numpy\n\ndef f():\n    from .data import loader  # late, to dodge the circle\n",
        "slgcm/data/__init__.py": "",
        "slgcm/data/load.py": "from ..model import f\nfrom trajgen.config import EnvConfig\n",
        "slgcm/plain.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from slgcm.cli import x\n",
        "slgcm/cli.py": "from slgcm import plain\n",
        "slgcm/self_ok.py": "from . import self_ok\n",
    })
    graph, foreign = import_graph(src, "slgcm")
    assert graph["slgcm.model"] == {"slgcm.data"}
    assert graph["slgcm.data.load"] == {"slgcm.model"}
    assert graph["slgcm.plain"] == set()  # the TYPE_CHECKING import never runs
    assert graph["slgcm.cli"] == {"slgcm.plain"}  # a submodule, not the package's __init__
    # model -> data (the package __init__), but data/__init__ does not import load: no cycle through it yet
    assert cycles(graph) == []
    (src / "slgcm/data/__init__.py").write_text("from .load import f\n")
    graph, _ = import_graph(src, "slgcm")
    assert cycles(graph) == [["slgcm.data", "slgcm.data.load", "slgcm.model"]]
    assert foreign["slgcm.data.load"] == {"trajgen"} and not foreign["slgcm.model"]


def test_the_package_init_counts_as_a_module(tmp_path):
    src = _plant(tmp_path, {
        "gridstats/__init__.py": "from gridstats.table import score\n",
        "gridstats/table.py": "from gridstats import ratemaps\n",
        "gridstats/peaks.py": "from gridstats import score\n",
        "gridstats/ratemaps.py": "import gridstats\n",
    })
    graph, _ = import_graph(src, "gridstats")
    assert graph["gridstats.table"] == {"gridstats.ratemaps"} and graph["gridstats.peaks"] == {"gridstats"}
    assert cycles(graph) == [["gridstats", "gridstats.ratemaps", "gridstats.table"]]
