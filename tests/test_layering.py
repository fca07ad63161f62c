"""The package's shape: subpackages in layers, no import circle, no private name across modules.

Each test reads the package's source (every ``import`` anywhere in a module, also inside functions;
imports under ``if TYPE_CHECKING:`` count too, since they state a dependency) and checks one rule
of the layering described in docs/development.md:

* the units (``errors``, ``options``, ``robot/``, ``sim/``, ...) stand in the order of ``LAYERS``; a unit
  imports only units below it;
* no module imports a ``_private`` name from another module;
* the module graph has no circle;
* a name is imported from the module that defines it (no re-exports, except the package face
  ``balance_opt/__init__.py``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "balance_opt"

# lowest first; a unit may import the units of a lower rank only (and itself)
LAYERS = [
    ("version", "errors"),
    ("_util", "reasons"),
    ("options",),
    ("robot",),
    ("dynamics",),
    ("urdf",),  # robots from URDF files, checked against the symbolic model
    ("sim",),
    ("bounds",),
    ("poses",),
    ("viability",),  # optimal-control bounds, certified by the simulator's plant and criteria
    ("analysis",),
    ("batch",),
    ("report",),
    ("study",),
    ("cli",),
    ("", "__main__"),  # the package face and `python -m balance_opt`
]
RANK = {unit: rank for rank, units in enumerate(LAYERS) for unit in units}


def modules() -> dict[str, Path]:
    """Every module of the package by dotted name ('' is balance_opt/__init__.py)."""
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


MODULES = modules()


def unit(module: str) -> str:
    return module.split(".")[0]


def imports(module: str) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) of every package import in ``module``."""
    path = MODULES[module]
    here = module.split(".") if module else []
    parent = here if path.name == "__init__.py" else here[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            named = [m for m in (node.module or "").split(".") if m]
            if node.level:
                target = [*parent[: len(parent) - node.level + 1], *named]
            elif named and named[0] == "balance_opt":
                target = named[1:]
            else:
                continue
            base = ".".join(target)
            for alias in node.names:
                full = f"{base}.{alias.name}" if base else alias.name
                if full in MODULES:  # `from balance_opt.sim import strategies`: a module
                    found.append((full, None, node.lineno))
                else:
                    found.append((base, alias.name, node.lineno))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "balance_opt":
                    found.append((".".join(parts[1:]), None, node.lineno))
    return found


def defined_names(module: str) -> set[str]:
    """The names a module defines at its top level (functions, classes, assignments), not those it imports."""
    tree = ast.parse(MODULES[module].read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and node in tree.body:
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)) and node in tree.body:
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                names |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
    for node in tree.body:  # definitions under a top-level if/try (optional dependencies)
        if isinstance(node, (ast.If, ast.Try)):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.FunctionDef, ast.ClassDef)):
                    names.add(sub.name)
                elif isinstance(sub, ast.Assign):
                    names |= {n.id for t in sub.targets for n in ast.walk(t) if isinstance(n, ast.Name)}
    return names


def test_every_unit_has_a_layer():
    assert {unit(m) for m in MODULES} <= set(RANK), sorted({unit(m) for m in MODULES} - set(RANK))


def test_no_unit_imports_a_unit_above_it():
    upward = [f"{m}:{line} imports {target}" for m in MODULES for target, _, line in imports(m)
              if unit(target) != unit(m) and RANK[unit(target)] >= RANK[unit(m)]]
    assert upward == []


def test_no_private_name_is_imported_across_modules():
    private = [f"{m}:{line} imports {name} from {target}" for m in MODULES for target, name, line in imports(m)
               if name and name.startswith("_") and not name.startswith("__") and target != m]
    assert private == []


def test_the_module_graph_has_no_circle():
    graph = {m: {t if t in MODULES else t.rpartition(".")[0] for t, _, _ in imports(m)} - {m} for m in MODULES}
    # a module's package (its __init__) is imported with it, but holds no imports of its children here
    state: dict[str, int] = {}
    circles = []

    def visit(m, path):
        state[m] = 1
        for t in sorted(graph.get(m, ())):
            if state.get(t) == 1:
                circles.append(" -> ".join([*path[path.index(t):], t]))
            elif t not in state:
                visit(t, [*path, t])
        state[m] = 2

    for m in sorted(MODULES):
        if m not in state:
            visit(m, [m])
    assert circles == []


def test_names_are_imported_from_the_module_that_defines_them():
    """No re-export: a module serves only its own names (the package face excepted)."""
    defined = {m: defined_names(m) for m in MODULES}
    reexported = [f"{m}:{line} imports {name} from {target}, which does not define it"
                  for m in MODULES for target, name, line in imports(m)
                  if name and target in MODULES and target != "" and name not in defined[target]]
    assert reexported == []


@pytest.mark.parametrize("package", sorted({m for m in MODULES if MODULES[m].name == "__init__.py" and m}))
def test_a_subpackage_face_holds_no_imports(package):
    """A subpackage's __init__ documents its modules; it re-exports nothing."""
    tree = ast.parse(MODULES[package].read_text())
    assert [n.lineno for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))] == []
