"""The layers import downwards only: robots, solvers and formulations never import sims or
the workbench (bar its leaf modules), sims never imports the workbench's commands."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robots", "solvers", "formulations", "sims", "workbench")
LEAVES = {"workbench.errors", "workbench.machine"}  # import nothing of ours at module level
ALLOWED = {
    "robots": {"robots"},
    "solvers": {"solvers"},
    "formulations": {"formulations", "solvers", "robots"},
    "sims": {"sims", "formulations", "solvers", "robots"},
    "workbench": set(PACKAGES),
}


def imports(path: Path) -> set[str]:
    """Our modules that ``path`` imports at module level (function-level imports are lazy)."""
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return {m for m in found if m.split(".")[0] in PACKAGES}


def modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("package", PACKAGES)
def test_each_layer_imports_only_the_layers_below_it(package: str) -> None:
    for path in modules(package):
        for mod in imports(path):
            top = mod.split(".")[0]
            assert top in ALLOWED[package] or mod in LEAVES, (
                f"{path.relative_to(ROOT)} imports {mod}: {package} may import "
                f"{', '.join(sorted(ALLOWED[package]))} and the leaves {', '.join(sorted(LEAVES))}"
            )


@pytest.mark.parametrize("leaf", sorted(LEAVES))
def test_the_leaf_modules_import_nothing_of_ours(leaf: str) -> None:
    path = ROOT / Path(*leaf.split(".")).with_suffix(".py")
    assert imports(path) == set(), f"{leaf} imports {imports(path)}"
    init = imports(ROOT / leaf.split(".")[0] / "__init__.py")
    assert init <= LEAVES, f"importing {leaf} runs workbench/__init__.py, which imports {init}"
