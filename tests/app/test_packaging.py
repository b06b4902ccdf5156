"""A built wheel installs everything under `nicol/`, ships the package data, and imports without the source tree.

The editable install maps `nicol.*` onto the top-level folders, so a module or data file left out of the wheel
would only show for a user who installs it. This builds a wheel from a copy of the project (the source tree stays
clean and parallel runs do not share a build folder) and installs it into a folder of its own.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from nicol.hardware.model.table import load_table

PROJECT_ROOT = Path(__file__).resolve().parents[2]
# What a fresh clone would not have: copying them would only slow the build down.
NOT_SOURCE = (".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".*_cache", ".typecheck", ".hypothesis")
TOP_LEVEL_FOLDERS = ("app", "behaviors", "skills", "hardware", "face", "lab")
NOT_SHIPPED_SUFFIXES = (".md",)  # notes beside the code; anything else in a package folder must reach the wheel
PIP_TIMEOUT_S = 120


@dataclass(frozen=True)
class BuiltWheel:
    path: Path
    names: frozenset[str]
    dist_info: str


def _pip(*args: str, cwd: Path) -> None:
    env = {**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1", "PIP_NO_INPUT": "1"}
    completed = subprocess.run(
        [sys.executable, "-m", "pip", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=PIP_TIMEOUT_S,
        check=False,
    )
    assert completed.returncode == 0, f"pip {' '.join(args)} failed:\n{completed.stdout}\n{completed.stderr}"


def _package_dirs() -> dict[str, str]:
    """Installed package name -> source folder, as pyproject.toml maps them."""
    pyproject = tomllib.loads((PROJECT_ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    mapping: dict[str, str] = pyproject["tool"]["setuptools"]["package-dir"]
    return mapping


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> BuiltWheel:
    work = tmp_path_factory.mktemp("packaging")
    source = work / "source"
    shutil.copytree(PROJECT_ROOT, source, symlinks=True, ignore=shutil.ignore_patterns(*NOT_SOURCE))
    wheels = work / "wheels"
    _pip("wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q", "-w", str(wheels), str(source), cwd=work)
    (path,) = wheels.glob("*.whl")
    with zipfile.ZipFile(path) as archive:
        names = frozenset(archive.namelist())
    (dist_info,) = {name.split("/")[0] for name in names if name.split("/")[0].endswith(".dist-info")}
    return BuiltWheel(path, names, dist_info)


def test_pip_is_there_to_build_with() -> None:
    completed = subprocess.run([sys.executable, "-m", "pip", "--version"], capture_output=True, text=True, check=False)
    assert completed.returncode == 0, completed.stderr


def test_every_module_lives_under_nicol(wheel: BuiltWheel) -> None:
    tops = {name.split("/")[0] for name in wheel.names}
    assert tops == {"nicol", wheel.dist_info}
    assert not tops & set(TOP_LEVEL_FOLDERS)
    for name in (
        "nicol/app/cli.py",
        "nicol/app/model_commands.py",
        "nicol/face/__init__.py",
        "nicol/config/loader.py",
        "nicol/hardware/model/table.py",
        "nicol/hardware/model/joints.csv",
        "nicol/hardware/model/links.csv",
        "nicol/app/py.typed",
        "nicol/face/py.typed",
        "nicol/hardware/py.typed",
        "nicol/hardware/model/py.typed",
    ):
        assert name in wheel.names, name


def test_every_file_of_every_package_folder_is_shipped(wheel: BuiltWheel) -> None:
    """A subpackage missing from pyproject's package list, or a data file no pattern matches, fails here."""
    missing = []
    for package, folder in _package_dirs().items():
        for path in sorted((PROJECT_ROOT / folder).rglob("*")):
            relative = path.relative_to(PROJECT_ROOT / folder)
            if path.is_dir() or "__pycache__" in relative.parts or path.name.startswith("."):
                continue
            if path.suffix in NOT_SHIPPED_SUFFIXES:
                continue
            installed = "/".join([*package.split("."), *relative.parts])
            if installed not in wheel.names:
                missing.append(installed)
    assert missing == []


def test_the_console_script_is_declared(wheel: BuiltWheel) -> None:
    with zipfile.ZipFile(wheel.path) as archive:
        entry_points = archive.read(f"{wheel.dist_info}/entry_points.txt").decode()
    section = entry_points.split("[console_scripts]", 1)[1].split("[", 1)[0]
    assert "nicol-app = nicol.app.entry:main" in [line.strip() for line in section.splitlines()]


def test_the_installed_wheel_imports_and_finds_its_package_data(wheel: BuiltWheel, tmp_path: Path) -> None:
    target = tmp_path / "installed"
    _pip("install", "--no-deps", "--no-index", "-q", "--target", str(target), str(wheel.path), cwd=tmp_path)
    probe = (
        "import json, sys\n"
        f"sys.path.insert(0, {str(target)!r})\n"
        "import nicol.face\n"
        "import nicol.hardware.model.table as table\n"
        "print(json.dumps({'face': nicol.face.__file__, 'table': table.__file__,"
        " 'joints': len(table.load_table().joints), 'links': len(table.load_table().links)}))\n"
    )
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    completed = subprocess.run(
        [sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60, check=False
    )
    assert completed.returncode == 0, completed.stderr
    found = json.loads(completed.stdout.strip().splitlines()[-1])
    assert Path(found["table"]).is_relative_to(target)
    assert Path(found["face"]).is_relative_to(target)
    assert (found["joints"], found["links"]) == (len(load_table().joints), len(load_table().links))
