"""The Python package's import graph: layers that only import downwards, and no cycles.

Read from the source (every ``import``, lazy ones inside functions included), so a violation is
caught without running it. The layers, bottom up: the neutral helpers (configuration files,
frames, atomic writes, checkpoints, reproducibility, the word splits), the models, the backbones, backbone
features, the data, training, evaluation, the experiments, and the command line on top."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "py" / "python" / "nlgoals"

#: Layer of each top-level module or subpackage; a module may import its own layer and below.
LAYERS = {
    "config": 0,
    "frames": 0,
    "atomic": 0,
    "reproducibility": 0,
    "checkpoint": 0,
    "rewording": 0,
    "models": 1,
    "backbones": 2,
    "features": 3,
    "augment": 3,
    "data": 4,
    "train": 5,
    "eval": 6,
    "experiments": 7,
    "gen": 8,
    "demo": 8,
    "cli": 9,
    "__main__": 9,
}
#: Modules at the very bottom import nothing from nlgoals but each other's atomic writes.
NEUTRAL = {
    "config": set(),
    "frames": set(),
    "atomic": set(),
    "reproducibility": set(),
    "checkpoint": {"atomic"},
    "rewording": set(),
}


def unit(path: Path) -> str:
    """The top-level module or subpackage a source file belongs to."""
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def imported_units(path: Path) -> set[str]:
    """The nlgoals units a source file imports, anywhere in it."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "nlgoals" and len(parts) > 1:
                out.add(parts[1])
    return out


SOURCES = sorted(p for p in PACKAGE.rglob("*.py") if unit(p) != "__init__")


def test_every_unit_has_a_layer():
    assert {unit(p) for p in SOURCES} <= set(LAYERS)


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_downwards_only(path):
    mine = unit(path)
    upward = {u for u in imported_units(path) - {mine} if LAYERS.get(u, 99) > LAYERS[mine]}
    assert not upward, f"{path.relative_to(PACKAGE)} ({mine}) imports from higher layers: {sorted(upward)}"
    if mine in NEUTRAL:
        assert imported_units(path) - {mine} <= NEUTRAL[mine]


def test_models_know_nothing_of_training_evaluation_or_experiments():
    for path in (PACKAGE / "models").glob("*.py"):
        assert not imported_units(path) & {"train", "eval", "experiments", "data", "backbones"}, path.name


def test_no_import_cycles_between_units():
    graph: dict[str, set[str]] = {}
    for path in SOURCES:
        graph.setdefault(unit(path), set()).update(imported_units(path) - {unit(path)})
    state: dict[str, int] = {}

    def visit(node: str, trail: list[str]) -> None:
        if state.get(node) == 2:
            return
        assert state.get(node) != 1, f"import cycle: {' -> '.join([*trail, node])}"
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, [*trail, node])
        state[node] = 2

    for node in sorted(graph):
        visit(node, [])
