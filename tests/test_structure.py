"""The house keeps its shape: no import circle between the package's modules (imports inside
functions and under TYPE_CHECKING count: grimp, import-linter's graph, reads them all), no
module over 600 lines. The layers themselves are import-linter's contract in pyproject.toml."""
from __future__ import annotations

from pathlib import Path

import grimp

import modular_pkm

PACKAGE = Path(modular_pkm.__file__).parent
MAX_LINES = 600


def _circle(graph: grimp.ImportGraph) -> list[str]:
    """One import circle among the package's modules (a list of module names), or []."""
    state: dict[str, int] = {}        # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m: str) -> list[str]:
        state[m] = 1
        path.append(m)
        for n in sorted(graph.find_modules_directly_imported_by(m)):
            if state.get(n) == 1:
                return path[path.index(n):] + [n]
            if n not in state and (found := visit(n)):
                return found
        path.pop()
        state[m] = 2
        return []

    for m in sorted(graph.modules):
        # a package's __init__ re-exporting its own modules is no circle of code
        if m not in state and (found := visit(m)):
            return found
    return []


def _code_graph() -> grimp.ImportGraph:
    """The package's imports, less a package face's imports of its own modules (a package's
    ``__init__`` re-exporting ``kinematics.ik`` is no circle of code)."""
    graph = grimp.build_graph("modular_pkm", include_external_packages=False)
    for m in list(graph.modules):
        if (PACKAGE.parent / Path(*m.split(".")) / "__init__.py").exists():
            for child in graph.find_children(m):
                if graph.direct_import_exists(importer=m, imported=child):
                    graph.remove_import(importer=m, imported=child)
    return graph


def test_no_import_circle():
    assert _circle(_code_graph()) == []


def test_the_circle_finder_finds_a_circle():
    graph = _code_graph()
    graph.add_import(importer="modular_pkm.support.errors", imported="modular_pkm.model.robot")   # robot uses errors
    circle = _circle(graph)
    assert circle and circle[0] == circle[-1] and "modular_pkm.support.errors" in circle


def test_no_module_over_600_lines():
    sizes = {p.relative_to(PACKAGE).as_posix(): len(p.read_text().splitlines()) for p in PACKAGE.rglob("*.py")}
    assert len(sizes) > 50
    assert {p: n for p, n in sizes.items() if n > MAX_LINES} == {}
