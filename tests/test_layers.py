"""The package's layers import only downwards: ships -> task -> training -> study -> pipelines.

A module may import its own layer and the layers below it (and `vessel_env.compiling`, beneath them
all); an import of a higher layer, at module level or inside a function, fails naming both modules.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("compiling", "ships", "task", "training", "study", "pipelines")


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] == "pipelines":
        return LAYERS.index("pipelines")
    if parts[0] == "vessel_env" and len(parts) > 1 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return None


def _imports(tree: ast.AST) -> list[tuple[int, str]]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.append((node.lineno, node.module))
            # `from vessel_env import study` names the layer in the imported name
            found += [(node.lineno, f"{node.module}.{alias.name}") for alias in node.names]
    return found


def upward_imports(root: Path = ROOT) -> list[str]:
    """'a.py:12 (task) imports vessel_env.study.x (study)' for every import that climbs a layer."""
    files = sorted((root / "vessel_env").rglob("*.py")) + sorted((root / "pipelines").glob("*.py"))
    found = []
    for path in files:
        rel = path.relative_to(root).with_suffix("")
        here = _layer(".".join(rel.parts))
        if here is None:
            continue
        for line, module in _imports(ast.parse(path.read_text())):
            there = _layer(module)
            if there is not None and there > here:
                found.append(f"{rel}.py:{line} ({LAYERS[here]}) imports {module} ({LAYERS[there]})")
    return found


def test_no_module_imports_a_higher_layer():
    assert upward_imports() == []


def test_the_check_names_both_modules_of_an_upward_import(tmp_path):
    (tmp_path / "vessel_env" / "task").mkdir(parents=True)
    (tmp_path / "pipelines").mkdir()
    (tmp_path / "vessel_env" / "task" / "gym_env.py").write_text(
        "import math\n\ndef draw():\n    from vessel_env.study.recording import hull_outline\n"
    )
    assert upward_imports(tmp_path) == [
        "vessel_env/task/gym_env.py:4 (task) imports vessel_env.study.recording (study)",
        "vessel_env/task/gym_env.py:4 (task) imports vessel_env.study.recording.hull_outline (study)",
    ]


def test_importing_the_trainer_loads_neither_rerun_nor_matplotlib():
    """Nor does the compiling layer load the env's libraries: `vessel_env`'s names import their modules
    when first used."""
    code = (
        "import sys, vessel_env.compiling\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'tensordict', 'torchrl'}))\n"
        "import vessel_env.training.trainer\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'rerun', 'matplotlib'}))\n"
        "from vessel_env import ShipPathEnv, mariner\n"
        "print(ShipPathEnv.__name__, mariner.__module__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.splitlines() == ["[]", "[]", "ShipPathEnv vessel_env.ships.mariner"]
