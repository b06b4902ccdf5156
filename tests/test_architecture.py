"""The rooms and their arrows (docs/architecture.md), read off every module's imports.

Arrows point down only: app -> behaviors -> skills -> hardware -> face, and every room may read files through the
bottom room, config (bounded reads, YAML with source maps, the one-line error), which imports nothing of the
project's and of the outside world only the standard library and its parsers. The lab (datasets, training, evaluation,
benchmarks) may import every runtime room; no runtime room imports it, and the CLI root reaches it through one
module name (`nicol.app.commands.LAB_COMMANDS`). Imports inside functions count as much as those at the top, and so
does a module name handed to `importlib.import_module`.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNTIME_ROOMS = ("app", "behaviors", "skills", "hardware", "face", "config")
# What each room may import of the others.
MAY_IMPORT: dict[str, frozenset[str]] = {
    "config": frozenset(),
    "face": frozenset({"config"}),
    "hardware": frozenset({"face", "config"}),
    "skills": frozenset({"hardware", "face", "config"}),
    "behaviors": frozenset({"skills", "hardware", "face", "config"}),
    "app": frozenset({"behaviors", "skills", "hardware", "face", "config"}),
    "lab": frozenset(RUNTIME_ROOMS),
}
# The one runtime module that names the lab, and how: a module name the CLI loads when it is built.
LAB_DOOR = ("app/commands.py", "nicol.lab.commands")
# Backends a skill never sees: what it is given is the robot's interfaces and model, whatever runs them.
BACKENDS = ("nicol.hardware.sim", "nicol.hardware.real", "nicol.hardware.emulated")
FACE_THIRD_PARTY = frozenset({"numpy"})
# The bottom room's parsers and checks: YAML with source maps, and the typed models its errors are mapped from.
CONFIG_THIRD_PARTY = frozenset({"ruamel", "pydantic"})


def _imported(tree: ast.AST) -> Iterator[tuple[int, str]]:
    """(line, module) for every absolute import, wherever it stands, and every `import_module("...")`."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from ((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute | ast.Name)
            and (node.func.attr if isinstance(node.func, ast.Attribute) else node.func.id) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            yield node.lineno, node.args[0].value


def _lab_names(tree: ast.AST) -> Iterator[tuple[int, str]]:
    """Every text constant naming a lab module (a name that could be imported later)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith("nicol.lab"):
            yield node.lineno, node.value


def room_violations(root: Path) -> list[str]:
    """Every import that breaks the room rules in the tree at `root`, as `path:line: what`."""
    found: list[str] = []
    for room, allowed in MAY_IMPORT.items():
        for path in sorted((root / room).rglob("*.py")):
            where = path.relative_to(root).as_posix()
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=where)
            for line, module in _imported(tree):
                parts = module.split(".")
                if parts[0] == "nicol" and len(parts) > 1 and parts[1] != room and parts[1] not in allowed:
                    found.append(f"{where}:{line}: {room} imports {module}")
                if room == "skills" and module.startswith(BACKENDS):
                    found.append(f"{where}:{line}: skills imports the backend {module}")
                top = parts[0]
                outside = top != "nicol" and top not in sys.stdlib_module_names and top not in FACE_THIRD_PARTY
                if room == "face" and outside:
                    found.append(f"{where}:{line}: face imports {module} (numpy and the standard library only)")
                config_outside = top != "nicol" and top not in sys.stdlib_module_names and top not in CONFIG_THIRD_PARTY
                if room == "config" and config_outside:
                    found.append(f"{where}:{line}: config imports {module} (the standard library and its parsers)")
            if room != "lab":
                for line, name in _lab_names(tree):
                    if (where, name) != LAB_DOOR:
                        found.append(f"{where}:{line}: {room} names the lab ({name}); only {LAB_DOOR[0]} may")
    return found


def test_every_room_imports_only_what_it_may() -> None:
    assert room_violations(ROOT) == []


def test_the_lab_door_is_where_the_rule_says() -> None:
    """The CLI root names the lab module the rule allows, so the rule tracks the code."""
    from nicol.app import commands

    assert (ROOT / LAB_DOOR[0]).is_file()
    assert LAB_DOOR[1] == commands.LAB_COMMANDS


def _tree(root: Path, files: dict[str, str]) -> Path:
    for room in MAY_IMPORT:
        (root / room).mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text, encoding="utf-8")
    return root


def test_a_planted_violation_of_each_rule_is_found(tmp_path: Path) -> None:
    clean = {
        "config/loader.py": "import pydantic\nfrom ruamel.yaml import YAML\n",
        "face/bitmaps.py": "import numpy\nimport zlib\nfrom nicol.config.errors import ConfigError\n",
        "hardware/robot.py": "from nicol.face import preset\n",
        "skills/gaze.py": "from nicol.hardware.interfaces import Robot\n",
        "behaviors/leaf.py": "from nicol.skills.action import SkillAction\n",
        "app/cli.py": "from nicol.behaviors import scenario\n",
        "app/commands.py": "import importlib\nLAB = 'nicol.lab.commands'\n",
        "lab/bench.py": "from nicol.app.runner import ScenarioRun\nfrom nicol.skills import motion\n",
    }
    assert room_violations(_tree(tmp_path / "clean", clean)) == []
    planted = {
        "hardware/robot.py": "def f():\n    from nicol.skills.motion import MotionSkills\n",  # up, inside a function
        "skills/look.py": "import nicol.behaviors.leaf\n",
        "skills/eyes.py": "from nicol.hardware.sim.robot import SimRobot\n",
        "face/draw.py": "import cv2\n",
        "behaviors/run.py": "from nicol.lab.vision import dataset\n",
        "app/runner.py": "import importlib\nimportlib.import_module('nicol.lab.ik.benchmark')\n",
        "config/files.py": "from nicol.hardware.model import table\nimport numpy\n",
    }
    found = room_violations(_tree(tmp_path / "planted", {**clean, **planted}))
    assert len(found) == 9, found
    expected = [
        "hardware/robot.py:2: hardware imports nicol.skills.motion",
        "skills/look.py:1: skills imports nicol.behaviors.leaf",
        "skills/eyes.py:1: skills imports the backend nicol.hardware.sim.robot",
        "face/draw.py:1: face imports cv2",
        "behaviors/run.py:1: behaviors imports nicol.lab.vision",
        "app/runner.py:2: app imports nicol.lab.ik.benchmark",
        "app/runner.py:2: app names the lab (nicol.lab.ik.benchmark)",
        "config/files.py:1: config imports nicol.hardware.model",
        "config/files.py:2: config imports numpy",
    ]
    for start in expected:
        assert any(line.startswith(start) for line in found), (start, found)
