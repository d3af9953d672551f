"""The import arrows of the package docstring (``modarb/__init__.py``) hold in every file:
no module imports a layer above its own, and layers of one rank do not import each other.
Inside analysis the arrows run statistics <- tables <- plots <- report sections
(:data:`ANALYSIS`), and no layer's modules import each other in a circle (lazy imports
included)."""

import ast
from pathlib import Path

import pytest

import modarb

SRC = Path(modarb.__file__).parent
RANK = {
    "_atomic": 0, "_fielddocs": 0, "_jitcache": 0, "_named": 0, "_version": 0,
    "domain": 1, "reference": 1, "schema": 1,
    "env": 2, "exact": 2, "modules": 2,
    "arbitration": 3, "demos": 3,
    "engine": 4, "replay": 4,
    "experiments": 5, "play": 5,
    "baselines": 6,
    "analysis": 7, "irl": 7,
    "studies": 8,
    "cli": 9,
}  # fmt: skip
FACADE = {"__init__", "__main__"}  # the package's own entry points import from anywhere
ANALYSIS = {
    "_memo": 0, "metrics": 0, "run": 0, "stats": 0,
    "claims": 1, "compare": 1, "frames": 1, "joint": 1, "published": 1,
    "refinement": 1, "seeds": 1, "summary": 1, "text": 1,
    "plotstyle": 2, "aggregate": 2, "curves": 2, "figures": 2, "published_figures": 2,
    "qvalues": 2,
    "document": 3, "optimal_gap": 3, "overview": 3, "published_report": 3, "report": 3,
}  # fmt: skip
"""Analysis's modules by layer: 0 statistics (reading a run, intervals and tests), 1 tables,
2 plots (every figure draws in :mod:`modarb.analysis.plotstyle`'s look), 3 report sections.
A module that makes a table and draws it stands with the plots."""
KNOWN_CIRCLES: dict[frozenset[str], str] = {}
"""Circles that are known and owned by an open item, each with the item: the test fails
when one is gone as well, so that it leaves this list."""


def layer_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def imports(path: Path) -> list[tuple[str, int]]:
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module == "modarb":
            # "from modarb import _jitcache" imports the submodule, not the package facade
            found += [(f"modarb.{a.name}", node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("modarb"):
            found.append((node.module, node.lineno))
        elif isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names if a.name.startswith("modarb")]
    return found


FILES = sorted(p for p in SRC.rglob("*.py") if p.relative_to(SRC).parts[0] != "__pycache__")


def module_of(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(("modarb", *(parts[:-1] if parts[-1] == "__init__" else parts)))


MODULES = {module_of(p): p for p in FILES}


def depends(path: Path) -> set[str]:
    """The modarb modules ``path`` imports, lazy ones included: ``from pkg import name``
    counts as ``pkg.name`` when that is a module, else as ``pkg``."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("modarb"):
            subs = {f"{node.module}.{a.name}" for a in node.names} & set(MODULES)
            found |= subs or {node.module}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {m for m in found if m in MODULES and m != module_of(path)}


def test_every_layer_is_ranked():
    layers = {p.relative_to(SRC).with_suffix("").parts[0] for p in FILES}
    assert layers - FACADE <= set(RANK), sorted(layers - FACADE - set(RANK))


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_imports_point_down(path):
    me = path.relative_to(SRC).with_suffix("").parts[0]
    if me in FACADE:
        return
    wrong = []
    for module, line in imports(path):
        other = layer_of(module)
        if other == me:
            continue
        if RANK.get(other, 99) >= RANK[me]:
            wrong.append(f"line {line}: {module} (rank {RANK.get(other)} >= {RANK[me]})")
    assert not wrong, wrong


def test_every_analysis_module_has_a_layer():
    names = {p.stem for p in (SRC / "analysis").glob("*.py")} - {"__init__"}
    assert names == set(ANALYSIS), sorted(names ^ set(ANALYSIS))


@pytest.mark.parametrize(
    "path", sorted((SRC / "analysis").glob("*.py")), ids=lambda p: f"analysis/{p.name}"
)
def test_analysis_imports_point_down_its_layers(path):
    if path.stem == "__init__":
        return
    mine = ANALYSIS[path.stem]
    above = sorted(
        m for m in depends(path) if m.startswith("modarb.analysis.") and ANALYSIS[m[16:]] > mine
    )
    assert not above, f"analysis/{path.name} (layer {mine}) imports {above}"


def circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while not part or part[-1] != v:
                part.append(stack.pop())
            if len(part) > 1:
                found.append(frozenset(part))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_circles_finds_a_circle_and_nothing_else():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert circles(graph) == [frozenset("abc")]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_no_layer_imports_itself_in_a_circle():
    """Inside each layer (folder) no modules import each other in a circle; a package's
    ``__init__`` re-exports its modules and is left out."""
    layer = {m: m.split(".")[1] if m.count(".") else "" for m in MODULES}
    inner = [m for m, p in MODULES.items() if p.name != "__init__.py"]
    graph = {
        m: {d for d in depends(MODULES[m]) if d in inner and layer[d] == layer[m]} for m in inner
    }
    found = set(circles(graph))
    assert found - set(KNOWN_CIRCLES) == set(), sorted(map(sorted, found - set(KNOWN_CIRCLES)))
    assert set(KNOWN_CIRCLES) <= found, "a known circle is gone: take it off KNOWN_CIRCLES"


@pytest.mark.parametrize(
    "path", sorted((SRC / "analysis").glob("*.py")), ids=lambda p: f"analysis/{p.name}"
)
def test_analysis_never_trains(path):
    """Analysis reads stored results: it imports no trainer and no cost replay (a run's
    training cost is measured by the caller, modarb.studies.cost)."""
    trainers = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("modarb.modules"):
            names = [a.name for a in node.names]
            if node.module == "modarb.modules.cost" or any(n.startswith("train") for n in names):
                trainers.append(f"line {node.lineno}: {node.module} {names}")
    assert not trainers, trainers
