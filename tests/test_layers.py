"""The package's layers import only downwards when they load: robot < control < systems <
hierarchy (the policy tree's constructors, checkpoints) < envs, rl. A lazy import inside a
function is not a load-time dependency (build_compound_controller resolves a task's policy
sources through hpc_drake.hierarchy only when it is given sources instead of a tree)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "hpc_drake"
ABOVE = {
    "rotations": {"robot", "control", "tasks", "systems", "envs", "rl", "checkpoints", "hierarchy"},
    "composition": {"robot", "control", "tasks", "systems", "envs", "rl", "checkpoints", "hierarchy"},
    "robot": {"control", "tasks", "systems", "envs", "rl", "checkpoints", "hierarchy"},
    "control": {"systems", "envs", "rl", "checkpoints", "hierarchy"},
    "tasks": {"control", "systems", "envs", "rl", "checkpoints", "hierarchy"},
    "systems": {"envs", "rl", "checkpoints", "hierarchy"},
}
ALLOWED = {("systems", "rl.inference")}  # numpy inference: the one adapter from torch actors


def _module_level_imports(path: Path):
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)


@pytest.mark.parametrize("layer", sorted(ABOVE))
def test_a_layer_imports_nothing_above_it_at_load_time(layer):
    files = sorted((PACKAGE / layer).rglob("*.py")) if (PACKAGE / layer).is_dir() else [PACKAGE / f"{layer}.py"]
    upward = []
    for path in files:
        for module in _module_level_imports(path):
            if not module.startswith("hpc_drake."):
                continue
            inner = module[len("hpc_drake."):]
            if inner.split(".")[0] in ABOVE[layer] and (layer, inner) not in ALLOWED:
                upward.append(f"{path.relative_to(PACKAGE.parent)} imports {module}")
    assert not upward, upward
