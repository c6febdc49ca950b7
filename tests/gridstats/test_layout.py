"""The module layout of gridstats (docs/gridstats.md, "Module layout"), checked from the source with ``ast``.

- no import cycle between its modules, imports inside functions included;
- no module imports an underscore name from another module unless that module is internal (``_name.py``);
- every function is annotated, and the package says so (``py.typed``);
- each module stays within about 400 lines.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).parents[2] / "packages" / "gridstats" / "src" / "gridstats"
MODULES = {p.stem: p for p in sorted(SRC.glob("*.py"))}


def _imports(name: str) -> list[tuple[str, list[str], int]]:
    """(gridstats module imported, the names taken from it, line) for every import in module ``name``."""
    tree = ast.parse(MODULES[name].read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            names = [a.name for a in node.names]
            if node.level == 1 and node.module:
                out.append((node.module.split(".")[0], names, node.lineno))
            elif node.level == 1:  # from . import x: a module each, or names of the package
                for n in names:
                    out.append((n, [], node.lineno) if n in MODULES else ("__init__", [n], node.lineno))
            elif node.module and node.module.split(".")[0] == "gridstats":
                parts = node.module.split(".")
                out.append((parts[1] if len(parts) > 1 else "__init__", names, node.lineno))
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "gridstats":
                    out.append((parts[1] if len(parts) > 1 else "__init__", [], node.lineno))
    return out


def test_there_is_no_import_cycle():
    graph = {m: {target for target, _, _ in _imports(m) if target != m} for m in MODULES}
    assert all(t in MODULES for targets in graph.values() for t in targets), graph
    state: dict[str, int] = {}  # 1 on the current path, 2 done

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                pytest.fail("import cycle: " + " -> ".join(path[path.index(t) :] + [m, t]))
            if t not in state:
                visit(t, path + [m])
        state[m] = 2

    for m in MODULES:
        if m not in state:
            visit(m, [])


def test_no_module_imports_a_private_name_of_a_public_module():
    bad = [f"{m}.py:{line} imports {n} from {target}.py"
           for m in MODULES for target, names, line in _imports(m)
           for n in names if n.startswith("_") and not target.startswith("_") and target != m]  # fmt: skip
    assert not bad, bad


def test_every_function_is_annotated_and_the_package_is_marked_typed():
    missing = []
    for m, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                args = [*a.posonlyargs, *a.args, *a.kwonlyargs, *filter(None, (a.vararg, a.kwarg))]
                if node.returns is None or any(x.annotation is None for x in args if x.arg not in ("self", "cls")):
                    missing.append(f"{m}.py:{node.lineno} {node.name}")
    assert not missing, missing
    assert (SRC / "py.typed").is_file()


@pytest.mark.parametrize("name", sorted(MODULES))
def test_modules_stay_small(name):
    assert len(MODULES[name].read_text().splitlines()) <= 420, f"{name}.py has grown past ~400 lines: split it by job"
