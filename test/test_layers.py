"""The package's layers import only downward (nash_cl_ros/__init__.py names them).

The import graph is read with ``ast`` from the source, so nothing is imported or run: every
``import``/``from`` statement (at module level or inside a function) and every module name
given as a string to ``importlib.import_module`` or ``find_spec`` counts.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "nash_cl_ros" / "nash_cl_ros"

# Rank of each layer: a module may import its own layer (same folder) or a lower rank.
# Layers of equal rank are independent of each other.
LAYERS = {
    "core": 0,
    "graph": 1,
    "robot": 2,
    "recording": 2,
    "sweep": 2,
    "bench": 3,
    "launch": 3,
    "cli": 4,
    "__main__": 5,
    "__init__": 5,
}
# Inside core, the same rule between its sub-packages (core/__init__.py names them); errors.py
# is the foundation every one of them may import.
CORE_LAYERS = {
    "errors": 0,
    "games": 1,
    "learning": 2,
    "analysis": 2,
    "config": 3,
    "runs": 4,
    "results": 4,
    "__init__": 5,
}
# Third-party packages the pure layer may use; anything else there is a ROS leak.
CORE_ALLOWED = {"numpy", "scipy", "yaml", "numba"}  # numba: the compiled laws (core.learning.kernels)


def layer_of(module: str) -> str:
    """'nash_cl_ros.graph.topics' -> 'graph'; 'nash_cl_ros' -> '__init__'."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def core_layer_of(module: str) -> str:
    """'nash_cl_ros.core.runs.agents' -> 'runs'; 'nash_cl_ros.core.errors' -> 'errors'."""
    parts = module.split(".")
    return parts[2] if len(parts) > 2 else "__init__"


def module_name(path: Path, package_dir: Path) -> str:
    rel = path.relative_to(package_dir.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def imported_modules(path: Path, package_dir: Path):
    """(line, imported module) for every import in one file, relative imports resolved."""
    name = module_name(path, package_dir)
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not node.module:
                # "from . import x": each name may be a submodule
                for alias in node.names:
                    yield node.lineno, f"{target}.{alias.name}"
            else:
                yield node.lineno, target
        elif isinstance(node, ast.Call):
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if called in {"import_module", "find_spec"} and node.args:
                arg = node.args[0]
                if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                    yield node.lineno, arg.value
        elif isinstance(node, ast.Dict):
            # dispatch tables: {"cmd": ("nash_cl_ros.cli.x", ...)} name modules as strings
            for value in ast.walk(node):
                if isinstance(value, ast.Constant) and isinstance(value.value, str) \
                        and value.value.startswith(package_dir.name + ".") and " " not in value.value:
                    yield value.lineno, value.value


def violations(package_dir: Path = PACKAGE) -> list[str]:
    found = []
    root = package_dir.name
    for path in sorted(package_dir.rglob("*.py")):
        source = module_name(path, package_dir)
        src_layer = layer_of(source)
        if src_layer not in LAYERS:
            found.append(f"{path.relative_to(package_dir)}: module outside every layer ({src_layer})")
            continue
        for line, target in imported_modules(path, package_dir):
            where = f"{path.relative_to(package_dir)}:{line}"
            top = target.split(".")[0]
            if top != root:
                if src_layer == "core" and top not in CORE_ALLOWED and not _is_stdlib(top):
                    found.append(f"{where}: core imports {target}")
                continue
            dst_layer = layer_of(target)
            if dst_layer == src_layer == "core":
                src_sub, dst_sub = core_layer_of(source), core_layer_of(target)
                if src_sub not in CORE_LAYERS:
                    found.append(f"{path.relative_to(package_dir)}: core module outside every sub-package ({src_sub})")
                    break
                if dst_sub == src_sub:
                    continue
                if dst_sub not in CORE_LAYERS:
                    found.append(f"{where}: {source} imports {target}, which is in no sub-package of core")
                elif CORE_LAYERS[dst_sub] >= CORE_LAYERS[src_sub]:
                    found.append(f"{where}: {source} (core.{src_sub}) imports {target} (core.{dst_sub}), "
                                 "not a lower sub-package")
                continue
            if dst_layer == src_layer or target == root + ".__version__" or target == root:
                continue
            if dst_layer not in LAYERS:
                found.append(f"{where}: {source} imports {target}, which is in no layer")
            elif LAYERS[dst_layer] >= LAYERS[src_layer]:
                found.append(f"{where}: {source} ({src_layer}) imports {target} ({dst_layer}), not a lower layer")
    return found


def _is_stdlib(name: str) -> bool:
    import sys

    return name in sys.stdlib_module_names or name == "__future__"


def test_every_import_points_downward():
    assert violations() == []


def test_every_core_module_is_in_a_sub_package():
    core = PACKAGE / "core"
    assert sorted(p.name for p in core.glob("*.py")) == ["__init__.py", "errors.py"]
    for folder in (p for p in core.iterdir() if p.is_dir() and p.name != "__pycache__"):
        assert folder.name in CORE_LAYERS, folder
        docstring = ast.get_docstring(ast.parse((folder / "__init__.py").read_text()))
        assert docstring and "import" in docstring, f"core/{folder.name}/__init__.py must say what it may import"


def test_every_module_is_in_a_layer_folder():
    top_level = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert top_level == ["__init__.py", "__main__.py"]
    for folder in (p for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"):
        assert folder.name in LAYERS, folder
        docstring = ast.get_docstring(ast.parse((folder / "__init__.py").read_text()))
        assert docstring and "import" in docstring, f"{folder.name}/__init__.py must say what it may import"


@pytest.mark.parametrize(
    "relative, statement, expected",
    [
        ("core/games/game.py", "from ...graph import topics", "core/games/game.py:1: nash_cl_ros.core.games.game (core) imports nash_cl_ros.graph (graph)"),
        ("graph/plant_node.py", "from ..recording.bag import BagReader", "(graph) imports nash_cl_ros.recording.bag (recording)"),
        ("recording/report.py", "from ..robot import bridge", "(recording) imports nash_cl_ros.robot (robot)"),
        ("core/learning/learner.py", "import rclpy", "core imports rclpy"),
        ("core/games/game.py", "from ..runs import simulator", "(core.games) imports nash_cl_ros.core.runs (core.runs)"),
        ("core/runs/step_limit.py", "from ..results.summary import x", "(core.runs) imports nash_cl_ros.core.results.summary (core.results)"),
        ("bench/core.py", "def f():\n    import importlib\n    importlib.import_module('nash_cl_ros.cli.simulate')", "(bench) imports nash_cl_ros.cli.simulate (cli)"),
    ],
)
def test_an_upward_import_is_caught(tmp_path, relative, statement, expected):
    """The checker itself fails on an upward import, in a copy of the package's layout."""
    package = tmp_path / "nash_cl_ros"
    for folder in ("core", "core/games", "core/runs", "core/results", "core/learning", "graph", "recording", "robot",
                   "bench", "cli"):
        (package / folder).mkdir(parents=True)
        (package / folder / "__init__.py").write_text("")
    (package / "__init__.py").write_text("")
    (package / relative).write_text(statement + "\n")
    found = violations(package)
    assert len(found) == 1 and expected in found[0], found
