"""The add-on's modules as a reader meets them: no import circles, no private names taken from
another module, nothing defined that nothing uses, and nothing shipped that only the tests and
benchmarks use (static: the source files are read, not imported)."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "gi_addon"


def _modules() -> dict[str, ast.Module]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = ast.parse(path.read_text(encoding="utf-8"), str(path))
    return out


MODULES = _modules()


def _package_of(name: str) -> str:
    path = ROOT / Path(*name.split("."))
    return name if (path / "__init__.py").exists() else name.rsplit(".", 1)[0]


def _absolute(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = _package_of(module).split(".")
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str, tree: ast.Module) -> list[tuple[str, str | None, int]]:
    """(imported module, name taken from it or None, line) of every import in a module, those
    inside functions included (a circle through a lazy import is still a circle)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(module, node)
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.append((sub, None, node.lineno) if sub in MODULES else (target, a.name, node.lineno))
    return [(m, n, line) for m, n, line in out if m in MODULES]


def import_graph() -> dict[str, set[str]]:
    return {m: {target for target, _, _ in imports(m, tree) if target != m} for m, tree in MODULES.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _is_package_init(module: str) -> bool:
    return (ROOT / Path(*module.split(".")) / "__init__.py").exists()


def test_no_module_imports_itself_back_through_others():
    # A package's __init__ is left out: importing a submodule imports its package first anyway.
    graph = {m: {t for t in targets if not (_is_package_init(t) and m.startswith(t + "."))}
             for m, targets in import_graph().items()}
    assert circles(graph) == []


def test_the_circle_finder_finds_a_circle():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def private_uses() -> list[str]:
    """`from x import _name` and `x._name` for a module x imported from elsewhere."""
    found = []
    for module, tree in MODULES.items():
        aliases = {}
        for target, name, line in imports(module, tree):
            if name is not None and name.startswith("_") and not name.startswith("__"):
                found.append(f"{module}:{line} imports {target}.{name}")
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for a in node.names:
                    full = (a.name if isinstance(node, ast.Import)
                            else f"{_absolute(module, node)}.{a.name}")
                    if full in MODULES and full != module:
                        aliases[a.asname or a.name.split(".")[-1]] = full
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                found.append(f"{module}:{node.lineno} uses {aliases[node.value.id]}.{node.attr}")
    return found


def test_no_module_takes_a_private_name_of_another():
    assert private_uses() == []


def _defined(tree: ast.Module) -> dict[str, int]:
    out = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            out[node.name] = node.lineno
    return out


def _used_names() -> set[str]:
    """Every name and attribute the add-on, its tests and benchmarks mention, besides the
    definitions themselves."""
    used = set()
    for path in [*PACKAGE.rglob("*.py"), *(ROOT / "tests").rglob("*.py"), *(ROOT / "bench").glob("*.py"),
                 *(ROOT / "sample_scenes").glob("*.py"), *(ROOT / "docs").glob("*.py"), ROOT / "dev.py"]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Name):
                used.add(node.id)
            elif isinstance(node, ast.Attribute):
                used.add(node.attr)
            elif isinstance(node, ast.alias):
                used.add(node.name.split(".")[-1])
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.isidentifier():
                used.add(node.value)       # getattr(module, "name"), Blender's class names
    return used


def test_every_function_and_class_is_used_somewhere():
    used = _used_names()
    # Called by Blender or Python by name, not by our code.
    called_by_name = {"register", "unregister", "main"}
    unused = [f"{m}.{name}" for m, tree in MODULES.items() for name in _defined(tree)
              if name not in used and name not in called_by_name and not name.startswith("GI_")]
    assert unused == []


def _is_twin(module: str) -> bool:
    """A numpy twin of shaders (gi_addon/core: the reference the GLSL is held to, which the
    frame itself need not call)."""
    doc = ast.get_docstring(MODULES[module]) or ""
    return module.startswith("gi_addon.core.") and "twin of" in " ".join(doc.split())


def _shipped_only_for_tests() -> list[str]:
    """Modules of the add-on that no other module of it imports (nor the entry points), but for
    the numpy twins."""
    graph = import_graph()
    imported = {t for targets in graph.values() for t in targets}
    roots = {"gi_addon", "gi_addon.__main__"}
    return sorted(m for m in MODULES if m not in imported and m not in roots
                  and not _is_package_init(m) and not _is_twin(m))


def test_the_zip_ships_nothing_only_the_tests_use():
    assert _shipped_only_for_tests() == []
