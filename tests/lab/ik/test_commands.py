"""`nicol-app bench ik` through typer's runner."""

from __future__ import annotations

from pathlib import Path

import typer
from PIL import Image
from typer.testing import CliRunner

from nicol.lab.ik.commands import bench_ik

runner = CliRunner()


def test_bench_prints_the_tables_and_writes_the_map(tmp_path: Path) -> None:
    app = typer.Typer()
    app.command()(bench_ik)
    png = tmp_path / "map.png"
    options = ["--targets", "3", "--solvers", "gaikpy,trac-ik", "--budget-s", "0.2", "--map-grid", "2"]
    options += ["--map-budget-s", "0.05", "--map-out", str(png), "--pickups", "1", "--workers", "1"]
    result = runner.invoke(app, options)
    assert result.exit_code == 0, result.output
    assert "| grasp (strict: 1e-5 m, 1e-5 rad)" in result.output and "| random (strict" in result.output
    assert result.output.count("| gaikpy |") == 3 and result.output.count("| trac-ik |") == 3
    assert "Scored on an independent model" in result.output and "batch, 1 workers" in result.output
    assert "gaikpy / trac-ik: random median time x" in result.output
    assert "pick-up planning" in result.output
    assert "reachability (2 x 2 grid" in result.output
    with Image.open(png) as image:
        assert image.width > 3 * 2 * 16


def test_the_bench_takes_its_helpers_from_the_ik_room_not_from_a_cli_module() -> None:
    """The tolerance parsing and the solver check live beside the tolerances (`skills/ik/base.py`)."""
    import ast
    import inspect

    from nicol.lab.ik import commands

    tree = ast.parse(inspect.getsource(commands))
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
    assert not any(module.startswith("nicol.app") for module in imported), imported
