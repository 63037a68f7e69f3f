"""The Python package's layers: its import graph (every ``import`` of a phyllo module
anywhere in a file, functions included, read with ``ast``) has no cycle, private
names come only from private modules, and no file is over 600 lines."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "phyllo"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    """Every module: the Python files, and the extension by its type stubs."""
    files = sorted(PACKAGE.rglob("*.py")) + sorted(PACKAGE.rglob("*.pyi"))
    return {_module_name(p): p for p in files}


def _type_checking_only(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    """Whether ``node`` sits under ``if TYPE_CHECKING:`` (never run)."""
    while node in parents:
        node = parents[node]
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return True
    return False


def _imports(path: Path, modules: dict[str, Path]) -> list[tuple[str, str, int]]:
    """``(module, name imported from it or "", line)`` for each phyllo import that
    runs: at module level, in functions and in classes alike."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    parents = {c: p for p in ast.walk(tree) for c in ast.iter_child_nodes(p)}
    out = []
    for node in ast.walk(tree):
        if _type_checking_only(node, parents):
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "phyllo":
                    out.append((alias.name, "", node.lineno))
        elif isinstance(node, ast.ImportFrom) and node.module:
            assert node.level == 0, f"{path}:{node.lineno}: a relative import"
            if node.module.split(".")[0] != "phyllo":
                continue
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                if sub in modules:
                    out.append((sub, "", node.lineno))
                else:
                    out.append((node.module, alias.name, node.lineno))
    return out


def _graph() -> dict[str, set[str]]:
    """Module -> the phyllo modules it imports (the extension ``phyllo._phyllo``
    has no imports of its own; a package's ``__init__`` running before its modules
    is no edge)."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for m, path in modules.items():
        if path.suffix == ".pyi":
            continue
        for target, _, _ in _imports(path, modules):
            if target in modules and target != m:
                graph[m].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_the_package_has_no_import_cycle():
    graph = _graph()
    assert "phyllo.plot" in graph and "phyllo.spectrophotometer" in graph["phyllo.plot"]
    assert _cycles(graph) == []


def test_results_do_not_import_the_plotting_layer():
    graph = _graph()
    for m in (
        "phyllo.spectrophotometer",
        "phyllo.goniophotometer",
        "phyllo.interactions",
    ):
        assert "phyllo.plot" not in graph[m], m


def test_private_names_come_only_from_private_modules():
    modules = _modules()
    bad = []
    for path in modules.values():
        if path.suffix == ".pyi":
            continue
        for target, name, line in _imports(path, modules):
            private_name = name.startswith("_") and name != "__version__"
            private_module = any(p.startswith("_") for p in target.split(".")[1:])
            if private_name and not private_module:
                bad.append(f"{path.name}:{line}: {name} from {target}")
    assert bad == []


def test_no_python_file_is_over_600_lines():
    long = {
        p.name: n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > 600
    }
    assert long == {}


def test_every_compiled_class_is_importable_from_the_module_it_names():
    import importlib

    from phyllo import _phyllo

    for name in dir(_phyllo):
        cls = getattr(_phyllo, name)
        if isinstance(cls, type) and not issubclass(cls, BaseException):
            module = importlib.import_module(cls.__module__)
            assert getattr(module, cls.__qualname__, None) is cls, (
                f"{cls.__module__}.{cls.__qualname__}"
            )
