"""The package's layers: each imports only from those below it, never the command line, never
another module's private names, and no module imports itself round a cycle.

Every import statement counts, those inside functions and under ``TYPE_CHECKING`` too.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "pygait"

#: Bottom to top; a module may import from its own layer and those before it.
LAYERS = ("core", "data", "subject", "urdf", "model", "plant", "internal", "control", "sim",
          "analysis", "viz", "studies", "diagnostics", "cli")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """``(module, imported names, line)`` of every pygait import in ``path``."""
    tree = ast.parse(path.read_text())
    name = _module_name(path)
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.split(".")[0] == "pygait":
                out.append((module, [a.name for a in node.names], node.lineno))
        elif isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names
                    if a.name.split(".")[0] == "pygait"]
    return out


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _layer(module: str) -> int:
    """Rank of ``module`` in :data:`LAYERS` (the package root's version module: 0)."""
    parts = module.split(".")
    if len(parts) == 1:
        return 0
    return LAYERS.index(parts[1])


def _resolve(module: str, names: list[str], modules: dict[str, Path]) -> list[str]:
    """The modules an import statement loads: ``from pygait.x import y`` is the submodule
    ``pygait.x.y`` where that exists, else ``pygait.x``."""
    out = [f"{module}.{n}" for n in names if f"{module}.{n}" in modules]
    if len(out) < len(names) or not names:
        out.append(module)
    return out


def test_every_module_is_in_a_layer():
    unknown = sorted(m for m in _modules() if m.count(".") >= 1
                     and m.split(".")[1] not in LAYERS)
    assert not unknown, f"modules outside the layers {LAYERS}: {unknown}"


def test_modules_import_only_from_their_layer_and_below():
    modules = _modules()
    wrong = []
    for name, path in modules.items():
        for module, names, line in _imports(path):
            for target in _resolve(module, names, modules):
                if _layer(target) > _layer(name):
                    wrong.append(f"{name}:{line} imports {target}")
    assert not wrong, "imports from a higher layer:\n" + "\n".join(wrong)


def test_nothing_outside_the_cli_imports_it():
    wrong = [f"{name}:{line} imports {module}"
             for name, path in _modules().items() if not name.startswith("pygait.cli")
             for module, _, line in _imports(path) if module.startswith("pygait.cli")]
    assert not wrong, "\n".join(wrong)


def test_no_module_imports_another_modules_private_names():
    modules = _modules()
    wrong = []
    for name, path in modules.items():
        for module, names, line in _imports(path):
            private = [n for n in names if n.startswith("_") and not n.startswith("__")
                       and f"{module}.{n}" not in modules]
            if module != name and private:
                wrong.append(f"{name}:{line} imports {', '.join(private)} from {module}")
            if any(part.startswith("_") and part != "__init__"
                   for part in module.split(".")[1:]):
                wrong.append(f"{name}:{line} imports the private module {module}")
    assert not wrong, "\n".join(wrong)


def test_there_is_no_import_cycle():
    modules = _modules()
    graph = {name: {t for module, names, _ in _imports(path)
                    for t in _resolve(module, names, modules) if t in modules and t != name}
             for name, path in modules.items()}
    # a package's __init__ re-exporting its modules is part of the package, not a cycle
    for name in graph:
        graph[name] = {t for t in graph[name] if not name.startswith(t + ".")}
    cycles, state, stack = [], {}, []

    def visit(node: str) -> None:
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)
