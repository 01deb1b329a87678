"""The layers import downwards only: robots, solvers and formulations never import sims or
the workbench (bar its leaf modules), sims never imports the workbench's commands."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robots", "solvers", "formulations", "sims", "workbench")
# import nothing of ours at module level
LEAVES = {"workbench.compiled", "workbench.errors", "workbench.machine"}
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


def _dotted(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    """Module -> the modules of ours it imports at module level (a package's ``__init__``
    counts: importing ``a.b.c`` runs ``a`` and ``a.b``)."""
    known = {_dotted(p) for pkg in PACKAGES for p in modules(pkg)}
    graph: dict[str, set[str]] = {}
    for pkg in PACKAGES:
        for path in modules(pkg):
            edges: set[str] = set()
            for node in ast.parse(path.read_text()).body:
                names: list[str] = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
                for name in names:
                    parts = name.split(".")
                    edges |= {".".join(parts[:i]) for i in range(1, len(parts) + 1)} & known
            me = _dotted(path)
            graph[me] = edges - {me}
    return graph


def test_no_import_cycles() -> None:
    graph = _graph()
    state: dict[str, int] = {}  # 1 on the stack, 2 done

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            # a package importing its own submodule (its __init__ re-exports) is not a cycle
            if nxt.startswith(node + "."):
                continue
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt):] + [nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])


FAMILIES = ("quadruped", "lwr", "walking", "skidsteer")


@pytest.mark.parametrize("family", FAMILIES)
def test_a_robot_family_imports_no_other_and_the_framework_none(family: str) -> None:
    for path in modules(f"sims/{family}"):
        for mod in imports(path):
            parts = mod.split(".")
            assert not (parts[0] == "sims" and len(parts) > 1 and parts[1] in FAMILIES
                        and parts[1] != family), f"{path.relative_to(ROOT)} imports {mod}"
    for path in sorted((ROOT / "sims").glob("*.py")):
        for mod in imports(path):
            parts = mod.split(".")
            assert not (len(parts) > 1 and parts[1] == family), (
                f"the framework's {path.relative_to(ROOT)} imports the {family} family ({mod})"
            )


def test_controllers_obtain_backends_from_their_factory_only() -> None:
    """Nothing in sims/ calls ``solvers.get_backend``: a controller's backends come from
    ``Setup.backends``, so a recording or a user's instrumentation wraps the factory and
    nothing replaces a module's function (``workbench/recorded.py::RecordingFactory``)."""
    for path in modules("sims"):
        for node in ast.walk(ast.parse(path.read_text())):
            name = (node.attr if isinstance(node, ast.Attribute)
                    else node.id if isinstance(node, ast.Name) else None)
            assert name != "get_backend", (
                f"{path.relative_to(ROOT)}:{node.lineno} uses get_backend; take backends from "
                "Setup.backends (a solvers.BackendFactory)"
            )
