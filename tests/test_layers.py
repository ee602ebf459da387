"""The layers of the code, read from its imports: arrows only point down, no module imports itself back
through others, the library never imports the dashboard, and imports sit at the top of their modules
(except the optional extras)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: Each package of mocdqn and the packages (of mocdqn) it may import. The order is the layering:
#: a package may import only packages listed before it.
LAYERS = {
    "mocdqn.version": set(),
    "mocdqn.core": set(),
    "mocdqn.utilities": set(),
    "mocdqn.envs": set(),
    "mocdqn.algorithms": {"mocdqn.utilities"},
    "mocdqn.learn": {"mocdqn.core", "mocdqn.utilities", "mocdqn.envs", "mocdqn.algorithms"},
    "mocdqn.exact": {"mocdqn.core", "mocdqn.utilities", "mocdqn.envs"},
    "mocdqn.evaluation": {"mocdqn.core", "mocdqn.utilities", "mocdqn.envs", "mocdqn.learn", "mocdqn.exact"},
    "mocdqn.baselines": {"mocdqn.core", "mocdqn.utilities", "mocdqn.envs", "mocdqn.algorithms", "mocdqn.learn",
                         "mocdqn.exact", "mocdqn.evaluation"},
    "mocdqn.io": {"mocdqn.version", "mocdqn.core", "mocdqn.utilities", "mocdqn.envs", "mocdqn.learn", "mocdqn.evaluation"},
    "mocdqn.training": {"mocdqn.core", "mocdqn.utilities", "mocdqn.envs", "mocdqn.algorithms", "mocdqn.learn",
                        "mocdqn.evaluation", "mocdqn.baselines", "mocdqn.io"},
    "mocdqn.experiments": {"mocdqn.version", "mocdqn.core", "mocdqn.utilities", "mocdqn.envs", "mocdqn.algorithms",
                           "mocdqn.learn", "mocdqn.exact", "mocdqn.evaluation", "mocdqn.io", "mocdqn.training"},
    "mocdqn.cli": {"mocdqn.core", "mocdqn.utilities", "mocdqn.envs", "mocdqn.algorithms", "mocdqn.learn",
                   "mocdqn.exact", "mocdqn.evaluation", "mocdqn.baselines", "mocdqn.io", "mocdqn.training",
                   "mocdqn.experiments"},
}
#: Imports allowed inside functions: optional extras, imported only when asked for.
OPTIONAL = {"ray", "torch.utils.tensorboard"}


def _modules(package: str) -> dict[str, Path]:
    root = REPO / package
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(REPO).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(name: str, path: Path, known: set[str] | frozenset = frozenset()) -> list[tuple[str, bool]]:
    """``(imported module, at top level)`` for every import of a module (relative ones resolved;
    ``from package import module`` is an import of that module)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    top = set(map(id, tree.body))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module
            subs = [f"{module}.{a.name}" for a in node.names if f"{module}.{a.name}" in known]
            found += [(m, id(node) in top) for m in (subs or [module])]
    return found


def _layer(module: str) -> str | None:
    return max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len, default=None)


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    mods = {**_modules("mocdqn"), **_modules("app")}
    return {name: {m for m, _ in _imports(name, path, set(mods)) if m in mods} for name, path in mods.items()}


def test_the_library_never_imports_the_dashboard():
    for name, path in _modules("mocdqn").items():
        bad = sorted({m for m, _ in _imports(name, path) if m == "app" or m.startswith("app.")})
        assert not bad, f"{name} imports {bad}"


def test_packages_import_only_the_layers_below_them():
    mods = _modules("mocdqn")
    for name, path in mods.items():
        own = _layer(name)
        if own is None:
            continue            # mocdqn/__init__.py: the public API, which re-exports every layer
        for module, _ in _imports(name, path, set(mods)):
            if module == "mocdqn" or not module.startswith("mocdqn."):
                assert module != "mocdqn", f"{name} imports the package root (the public API) from inside it"
                continue
            theirs = _layer(module)
            assert theirs == own or theirs in LAYERS[own], f"{name} ({own}) imports {module} ({theirs})"


def test_no_import_cycles(graph):
    # Tarjan's strongly connected components over module -> imported module
    index, low, on_stack, stack, cycles = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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
            # a package importing its own modules is not a cycle unless they import the package back
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_imports_are_at_the_top_except_the_optional_extras():
    for name, path in {**_modules("mocdqn"), **_modules("app")}.items():
        local = sorted({m for m, top in _imports(name, path) if not top and m.split(".")[0] != "__future__"
                        and not any(m == o or m.startswith(o + ".") for o in OPTIONAL)})
        assert not local, f"{name} imports {local} inside a function"
