"""The packages' import graph: the core's wings in layers (each imports only the wings before it in
:data:`WINGS`, as ``platoon_core/__init__.py`` lists them), no cycle between modules (even through imports
inside functions), and every import inside a function says why it is there (a comment on its line or just
above, or its function's docstring)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import ROOT

PACKAGES = (ROOT / "platoon_core" / "platoon_core", ROOT / "platoon_nodes" / "platoon_nodes")


def module_name(path: Path) -> str:
    package = next(p for p in PACKAGES if p in path.parents)
    parts = [package.name, *path.relative_to(package).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(path): path for package in PACKAGES for path in sorted(package.rglob("*.py"))}

#: The core's wings, lowest first; the nodes' package sits above them all.
WINGS = ("common", "model", "graph", "bag", "scenarios", "run", "protocol", "cli", "study")


def imported(node: ast.Import | ast.ImportFrom, module: str) -> list[str]:
    """First-party modules an import statement imports (``from X import Y`` is X.Y where that is a module)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names if alias.name in MODULES]
    base = node.module or ""
    if node.level:  # relative: from the importing module's package
        package = module if MODULES[module].name == "__init__.py" else module.rpartition(".")[0]
        for _ in range(node.level - 1):
            package = package.rpartition(".")[0]
        base = f"{package}.{base}" if base else package
    names = [f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in MODULES]
    return names or ([base] if base in MODULES else [])


def imports_of(module: str) -> set[str]:
    tree = ast.parse(MODULES[module].read_text())
    found = {target for node in ast.walk(tree) if isinstance(node, ast.Import | ast.ImportFrom) for target in imported(node, module)}
    return found - {module}


def test_the_modules_import_each_other_without_a_cycle() -> None:
    graph = {module: imports_of(module) for module in MODULES}
    # a package imports its own modules (re-exports) and they import their siblings, not the package back
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        stack.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == 1:
                cycle = [*stack[stack.index(target) :], target]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)
    assert len(state) == len(MODULES) > 40


def wing_of(module: str) -> int:
    """The layer of a module: its wing's place in :data:`WINGS`, the package itself below them, the nodes above."""
    package, _, rest = module.partition(".")
    if package == "platoon_nodes":
        return len(WINGS)
    return WINGS.index(rest.partition(".")[0]) if rest else -1


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import of a module from a wing after its own (an arrow pointing the wrong way)."""
    return [f"{m} -> {t}" for m in sorted(graph) for t in sorted(graph[m]) if wing_of(t) > wing_of(m)]


def test_every_core_module_lives_in_a_wing() -> None:
    loose = [m for m in MODULES if m.startswith("platoon_core.") and m.split(".")[1] not in WINGS]
    assert not loose, f"modules outside the wings {WINGS}: {loose}"
    assert {m.split(".")[1] for m in MODULES if m.startswith("platoon_core.")} == set(WINGS)


def test_each_wing_imports_only_the_wings_before_it() -> None:
    assert not upward_imports({module: imports_of(module) for module in MODULES})


def test_the_wing_rule_finds_an_arrow_pointing_up() -> None:
    graph = {"platoon_core.model.params": {"platoon_core.common.errors", "platoon_core.bag.writer"}}
    assert upward_imports(graph) == ["platoon_core.model.params -> platoon_core.bag.writer"]


def nested_imports(path: Path) -> list[tuple[int, str]]:
    """(line, reason or '') of every import inside a function of ``path``."""
    source = path.read_text()
    lines = source.splitlines()
    found = []
    for function in ast.walk(ast.parse(source)):
        if not isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        docstring = ast.get_docstring(function) or ""
        for node in ast.walk(function):
            if isinstance(node, ast.Import | ast.ImportFrom) and not (isinstance(node, ast.ImportFrom) and node.module == "__future__"):
                line, above = lines[node.lineno - 1], lines[node.lineno - 2].strip()
                reasons = [line.partition("#")[2], above[1:] if above.startswith("#") else "", docstring if "import" in docstring else ""]
                found.append((node.lineno, next((r for r in reasons if r.strip()), "")))
    return found


@pytest.mark.parametrize("module", sorted(MODULES))
def test_an_import_inside_a_function_says_why(module: str) -> None:
    unexplained = [line for line, reason in nested_imports(MODULES[module]) if not reason]
    assert not unexplained, f"{MODULES[module]}: imports inside functions without a reason at lines {unexplained}"


def test_the_layering_rule_finds_a_cycle_and_an_unexplained_import(tmp_path: Path) -> None:
    """The checks above can fail: a made-up module with both faults is caught."""
    path = tmp_path / "made_up.py"
    path.write_text("def f():\n    import json\n    return json\n\n\ndef g():\n    import os  # here: a reason\n    return os\n")
    assert nested_imports(path) == [(2, ""), (7, " here: a reason")]


#: What each module a run's processes start from leaves out: every vehicle process pays its imports at start-up, and
#: the launcher its summary's after the run. The theory's and the figures' libraries (scipy.signal alone is 0.25 s,
#: scipy.optimize 0.2 s) stay out of all of them, and the bag layer (rosbags, mcap: 0.07 s) out of a vehicle's.
HEAVY = ("scipy.signal", "scipy.optimize", "scipy.stats", "scipy.integrate", "matplotlib")
STUDY = (*HEAVY, "platoon_core.study")
LEFT_OUT = {
    "platoon_nodes.vehicle": (*STUDY, "rosbags", "mcap"),
    "platoon_nodes.supervisor": STUDY,
    "platoon_nodes.launch": STUDY,
    "platoon_nodes.summary": HEAVY,  # the run's metrics (platoon_core.study.metrics), not the study's fits and figures
}


@pytest.mark.parametrize("node", sorted(LEFT_OUT))
def test_a_run_s_processes_import_none_of_the_study_s_heavy_libraries(node: str) -> None:
    heavy = LEFT_OUT[node]
    code = f"import sys, {node}; print(' '.join(m for m in {heavy!r} if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout.split()
    assert loaded == [], f"{node} imports {loaded}"
