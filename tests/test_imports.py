"""The package's import structure, read from the source with :mod:`ast` (nothing is imported).

* No import cycles, at two levels:

  - modules: ``loat_graph.a.b`` -> ``loat_graph.c.d`` when ``a/b.py`` imports ``c/d.py`` at module
    level (``import loat_graph.c.d``, ``from loat_graph.c import d``, ``from loat_graph.c.d import
    x``, relative forms too). Importing ``loat_graph.c.d`` also runs ``loat_graph/c/__init__.py``,
    so an edge to a module is an edge to each of its packages as well.
  - components: the same edges collapsed to the first level below ``loat_graph`` (``sim``,
    ``episodes``, ``a3c``, ``policy``...), so that, e.g., ``sim`` may not use ``episodes`` while
    ``episodes`` uses ``sim``, even when no single chain of modules closes the loop.

  Only module-level imports count (including those under a top-level ``if``/``try``, but not
  under ``if TYPE_CHECKING:``): an import inside a function runs when the function is called,
  after every module is loaded, and is the usual way to break a load-time cycle.
* No module imports another module's private (``_name``) names, at any level.
* Every third-party module that ``loat_graph`` imports is a declared dependency in
  pyproject.toml; one from an optional extra only where it is imported inside a function.
"""

from __future__ import annotations

import ast
import re
import sys
from dataclasses import dataclass, field
from importlib.metadata import packages_distributions
from pathlib import Path

import pytest

PACKAGE = "loat_graph"
ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / PACKAGE

# Known cycles owned by the trainer rewrite (issue 9), to be removed: each entry is the sorted
# list of nodes of one strongly connected component, modules or components. Nothing else may be
# added here.
ALLOWED_MODULE_CYCLES: list[list[str]] = []
ALLOWED_COMPONENT_CYCLES: list[list[str]] = []
# Private names imported across modules, owned by the trainer rewrite (issue 9), to be removed:
# (importing module, imported module, name).
ALLOWED_PRIVATE_IMPORTS: set[tuple[str, str, str]] = set()


@dataclass
class ImportRef:
    importer: str
    target: str  # the module imported from (absolute)
    names: tuple[str, ...]  # names taken from it (empty for ``import x``)
    lineno: int
    module_level: bool
    in_function: bool


@dataclass(repr=False)
class Package:
    modules: dict[str, Path] = field(default_factory=dict)
    refs: list[ImportRef] = field(default_factory=list)


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _walk(body: list[ast.stmt], module_level: bool, in_function: bool):
    """Yield (import node, module_level, in_function) for every import statement."""
    for node in body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node, module_level, in_function
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            yield from _walk(node.body, False, True)
        elif isinstance(node, ast.ClassDef):
            yield from _walk(node.body, False, in_function)
        elif isinstance(node, ast.If):
            runtime = module_level and not _is_type_checking(node.test)
            yield from _walk(node.body, runtime, in_function)
            yield from _walk(node.orelse, runtime, in_function)
        else:
            for name in ("body", "orelse", "finalbody", "handlers", "cases"):
                children = getattr(node, name, None) or []
                for child in children:
                    sub = (
                        child.body
                        if isinstance(child, ast.ExceptHandler | ast.match_case)
                        else [child]
                    )
                    yield from _walk(sub, module_level, in_function)


def scan() -> Package:
    pkg = Package()
    for path in sorted(SRC.rglob("*.py")):
        pkg.modules[_module_name(path)] = path
    for name, path in pkg.modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(), filename=str(path))
        for node, module_level, in_function in _walk(tree.body, True, False):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    pkg.refs.append(
                        ImportRef(name, alias.name, (), node.lineno, module_level, in_function)
                    )
                continue
            if node.level:
                base = name if is_pkg else name.rpartition(".")[0]
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            pkg.refs.append(
                ImportRef(
                    name,
                    target,
                    tuple(a.name for a in node.names),
                    node.lineno,
                    module_level,
                    in_function,
                )
            )
    return pkg


def _with_packages(module: str) -> list[str]:
    """``a.b.c`` -> [``a.b``, ``a.b.c``] (the top package ``loat_graph`` itself left out)."""
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(2, len(parts) + 1)]


def module_graph(pkg: Package) -> dict[str, set[str]]:
    """Module-level import edges between ``loat_graph`` modules (see the module docstring)."""
    edges: dict[str, set[str]] = {m: set() for m in pkg.modules}
    for ref in pkg.refs:
        if not ref.module_level or not (
            ref.target == PACKAGE or ref.target.startswith(PACKAGE + ".")
        ):
            continue
        targets = [ref.target] + [
            f"{ref.target}.{n}" for n in ref.names if f"{ref.target}.{n}" in pkg.modules
        ]
        for t in targets:
            if t not in pkg.modules:
                raise AssertionError(f"{ref.importer}:{ref.lineno} imports {t}, no such module")
            edges[ref.importer].update(_with_packages(t))
    for m, out in edges.items():
        out.discard(m)
        out.difference_update(_with_packages(m))  # a module's own packages are already loading
    return edges


def component_graph(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    def comp(m: str) -> str:
        return ".".join(m.split(".")[:2])

    out: dict[str, set[str]] = {comp(m): set() for m in edges}
    for m, targets in edges.items():
        out[comp(m)].update(comp(t) for t in targets if comp(t) != comp(m))
    return out


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(edges) + 100))
    try:
        for v in sorted(edges):
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    return sorted(found)


def _describe(cycle: list[str], edges: dict[str, set[str]]) -> str:
    members = set(cycle)
    links = [f"{a} -> {b}" for a in cycle for b in sorted(edges[a]) if b in members]
    return "{" + ", ".join(cycle) + "}: " + "; ".join(links)


@pytest.fixture(scope="module")
def pkg() -> Package:
    return scan()


def test_the_scan_sees_the_package(pkg):
    """Guards the scanner itself: known modules and known edges are found."""
    edges = module_graph(pkg)
    assert len(pkg.modules) > 50
    assert "loat_graph.sim.world" in edges["loat_graph.episodes"]
    assert "loat_graph.sim" in edges["loat_graph.episodes"]  # the package of sim.world
    assert "loat_graph.affinity.text" in edges["loat_graph.affinity"]  # from its __init__
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_module_import_cycles(pkg):
    edges = module_graph(pkg)
    found = [c for c in cycles(edges) if c not in ALLOWED_MODULE_CYCLES]
    assert not found, "import cycles between modules:\n" + "\n".join(
        _describe(c, edges) for c in found
    )


def test_no_component_import_cycles(pkg):
    edges = component_graph(module_graph(pkg))
    found = [c for c in cycles(edges) if c not in ALLOWED_COMPONENT_CYCLES]
    assert not found, "import cycles between parts of loat_graph:\n" + "\n".join(
        _describe(c, edges) for c in found
    )


def test_allow_lists_hold_only_live_entries(pkg):
    """An allow-list entry that no longer occurs must be deleted, so the lists only shrink."""
    edges = module_graph(pkg)
    assert [c for c in ALLOWED_MODULE_CYCLES if c not in cycles(edges)] == []
    assert [c for c in ALLOWED_COMPONENT_CYCLES if c not in cycles(component_graph(edges))] == []
    assert ALLOWED_PRIVATE_IMPORTS <= set(_private_imports(pkg))


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_imports(pkg: Package) -> list[tuple[str, str, str]]:
    found = []
    for ref in pkg.refs:
        if not ref.target.startswith(PACKAGE):
            continue
        if any(_is_private(part) for part in ref.target.split(".")):
            found.append((ref.importer, ref.target, ref.target))
        found.extend(
            (ref.importer, ref.target, n)
            for n in ref.names
            if _is_private(n) and ref.target != ref.importer
        )
    # ``import loat_graph.x as m`` / ``from loat_graph import x`` then ``m._name``
    for name, path in pkg.modules.items():
        tree = ast.parse(path.read_text())
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                aliases.update(
                    {
                        a.asname: a.name
                        for a in node.names
                        if a.asname and a.name.startswith(PACKAGE)
                    }
                )
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                aliases.update(
                    {
                        a.asname or a.name: f"{node.module}.{a.name}"
                        for a in node.names
                        if f"{node.module}.{a.name}" in pkg.modules
                    }
                )
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and _is_private(node.attr)
            ):
                found.append((name, aliases[node.value.id], node.attr))
    return found


def test_no_private_names_across_modules(pkg):
    found = [f for f in _private_imports(pkg) if f not in ALLOWED_PRIVATE_IMPORTS]
    assert not found, "private names used across modules (importer, module, name):\n" + "\n".join(
        map(str, found)
    )


def _normalize(dist: str) -> str:
    return re.sub(r"[-_.]+", "-", dist).lower()


def _requirement_name(req: str) -> str:
    return _normalize(re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", req).group(1))


def declared_dependencies() -> tuple[set[str], set[str]]:
    """(required, optional-extra) distribution names from pyproject.toml, normalized."""
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    required = {_requirement_name(r) for r in project["dependencies"]}
    optional = {
        _requirement_name(r)
        for reqs in project.get("optional-dependencies", {}).values()
        for r in reqs
    }
    return required, optional - required


def third_party_imports(pkg: Package) -> dict[str, list[ImportRef]]:
    out: dict[str, list[ImportRef]] = {}
    for ref in pkg.refs:
        if not ref.target or ref.target.startswith("."):
            continue
        top = ref.target.split(".")[0]
        if top == PACKAGE or top in sys.stdlib_module_names or top == "__future__":
            continue
        out.setdefault(top, []).append(ref)
    return out


def test_every_third_party_import_is_declared(pkg):
    required, optional = declared_dependencies()
    dists = packages_distributions()
    problems = []
    for top, refs in sorted(third_party_imports(pkg).items()):
        names = {_normalize(d) for d in dists.get(top, ())}
        where = ", ".join(sorted({f"{r.importer}:{r.lineno}" for r in refs})[:3])
        if not names:
            problems.append(f"{top} ({where}): no installed distribution provides it")
        elif names & required:
            continue
        elif names & optional:
            eager = [r for r in refs if not r.in_function]
            if eager:
                problems.append(
                    f"{top} ({', '.join(f'{r.importer}:{r.lineno}' for r in eager)}): from an "
                    f"optional extra ({sorted(names & optional)}) but imported outside a function"
                )
        else:
            problems.append(
                f"{top} ({where}): distribution {sorted(names)} is not declared in "
                "pyproject.toml's dependencies"
            )
    assert not problems, "undeclared imports:\n" + "\n".join(problems)
