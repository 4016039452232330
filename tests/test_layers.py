"""No module imports a module above it in the layers the README's Layout section lists.

Every import counts, those inside functions too (they are how a layer reaches upwards unseen).
"""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "pushgrasp"

LAYERS = [
    {"config"},
    {"geometry", "outputs", "overrides", "eval", "eval.metrics"},
    {"sim", "scenes", "rewards", "models", "weights"},
    {"perception"},
    {"views"},
    {"env"},
    {"agents", "eval.viz", "eval.benchmark"},
    {"episode", "robot", "wrappers", "client", "server"},
    {"executors"},
    {"eval.evaluate"},
    {"train", "baselines"},
    {"eval.explain", "eval.table"},
    {"cli", "__init__", "__main__"},
]
"""Bottom to top: the README's Layout section lists the same order. The modules of the packages
in SPLIT are units of their own (eval's metrics sit low, its table high); their __init__ is the
unit named by the package alone."""
SPLIT = {"eval"}
LEVEL = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _unit(path: Path) -> str:
    """The layer unit of a source file: its top-level module or package under pushgrasp/."""
    rel = path.relative_to(SRC)
    if len(rel.parts) == 1:
        return rel.stem
    if rel.parts[0] in SPLIT and rel.stem != "__init__":
        return f"{rel.parts[0]}.{rel.parts[1].removesuffix('.py')}"
    return rel.parts[0]


def _units_of(parts: list[str], names=()) -> set[str]:
    """The units that `import pushgrasp.<parts>` (or `from pushgrasp.<parts> import names`)
    reaches: parts[0], or parts[0].parts[1] inside a SPLIT package."""
    if parts[0] not in SPLIT:
        return {parts[0]}
    if len(parts) > 1:
        return {f"{parts[0]}.{parts[1]}"}
    return {f"{parts[0]}.{n}" for n in names} or {parts[0]}


def _imported_units(tree: ast.AST) -> set[str]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            parts = node.module.split(".")
            if parts[0] != "pushgrasp":
                continue
            if len(parts) > 1:
                out |= _units_of(parts[1:], [a.name for a in node.names])
            else:  # from pushgrasp import scenes, ...
                for a in node.names:
                    out |= _units_of([a.name])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "pushgrasp" and len(parts) > 1:
                    out |= _units_of(parts[1:])
    return out


def test_every_module_has_a_layer():
    units = {_unit(p) for p in SRC.rglob("*.py")}
    assert units <= set(LEVEL), f"modules without a layer: {sorted(units - set(LEVEL))}"


def test_no_module_imports_a_layer_above_it():
    upward = []
    for path in sorted(SRC.rglob("*.py")):
        unit = _unit(path)
        for dep in _imported_units(ast.parse(path.read_text())):
            if dep in LEVEL and LEVEL[dep] > LEVEL[unit]:
                upward.append(f"{path.relative_to(SRC)} imports {dep}")
    assert not upward, "\n".join(upward)


def test_the_eval_package_imports_none_of_its_modules():
    """eval/__init__ is the bottom of its package: importing eval.metrics must not pull in
    the table (which sits near the top)."""
    assert _imported_units(ast.parse((SRC / "eval" / "__init__.py").read_text())) == set()


def test_the_walk_sees_imports_inside_functions():
    task = ast.parse((SRC / "executors" / "task.py").read_text())
    assert {"episode", "agents", "env"} <= _imported_units(task)


def test_ruff_passes_with_the_rules_pyproject_names():
    import shutil
    import subprocess
    import sys

    import pytest

    if shutil.which("ruff") is None and subprocess.run(
            [sys.executable, "-m", "ruff", "--version"], capture_output=True).returncode != 0:
        pytest.skip("ruff is not installed (it is in the test extra)")
    root = SRC.parents[1]
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "src", "tests", "scripts",
                        "benchmarks"], cwd=root, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:]
