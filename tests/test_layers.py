"""The import arrows of the package docstring (``modarb/__init__.py``) hold in every file:
no module imports a layer above its own, and layers of one rank do not import each other."""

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
