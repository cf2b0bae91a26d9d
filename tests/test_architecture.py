"""The package's shape: imports run down the layers (docs/architecture.md), no module imports itself back through
others, and no library module grows past what one reads in a sitting."""

from __future__ import annotations

import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "torchrl_fusion"

LAYERS = [
    {"torchrl_fusion", "_checks", "_io"},  # the root package: the version and how OpenMP threads wait, nothing else
    {"modules", "objectives", "feedback", "envs", "data", "backends"},
    {"transforms", "interop", "testing", "evaluation"},
    {"calibration"},
    {"pipeline"},
    {"labelling", "reproduction"},
    {"personalise", "__main__"},
]
"""Bottom to top: a folder (or top-level module) imports only from layers below its own, never from a folder beside it
in the same layer."""

MAX_LINES = 400


def _modules() -> dict[str, pathlib.Path]:
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ("torchrl_fusion", *path.relative_to(PACKAGE).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _imports(path: pathlib.Path, modules: dict) -> set[str]:
    """The package modules ``path`` imports, at the top or inside a function (a lazy import is still an arrow)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("torchrl_fusion"):
            found |= {f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in modules}
            if node.module in modules:
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name in modules}
    return found


def _folder(module: str) -> str:
    return module.split(".")[1] if module.count(".") else module


def _layer(folder: str) -> int:
    for index, layer in enumerate(LAYERS):
        if folder in layer:
            return index
    raise AssertionError(f"{folder!r} is in no layer of tests/test_architecture.py: place it in LAYERS.")


def test_imports_run_down_the_layers():
    modules = _modules()
    wrong = []
    for module, path in modules.items():
        source = _folder(module)
        for target in _imports(path, modules):
            destination = _folder(target)
            if destination != source and _layer(destination) >= _layer(source):
                wrong.append(f"{module} -> {target}")
    assert not wrong, "imports that run up or sideways between folders:\n" + "\n".join(sorted(wrong))


def test_no_import_cycle_between_modules():
    """Tarjan's strongly connected components over module imports (a package's ``__init__`` re-exports its own
    modules, so arrows into a package stand for the module it re-exports from and are left out)."""
    modules = _modules()
    packages = {m for m, p in modules.items() if p.name == "__init__.py"}
    graph = {m: {t for t in _imports(p, modules) if t not in packages} for m, p in modules.items() if m not in packages}
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in graph.get(node, ()):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    assert not cycles, f"modules that import each other: {cycles}"


def test_no_library_module_is_longer_than_one_reads_in_a_sitting():
    long = {
        str(path.relative_to(PACKAGE.parent)): n
        for path in sorted(PACKAGE.rglob("*.py"))
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines (split them by concern): {long}"
