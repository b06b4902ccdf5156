"""`nicol-app ik solve` and `nicol-app bench ik` through typer's runner and the real entry point."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import typer
from PIL import Image
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from nicol.app.cli import main
from nicol.app.ik_commands import bench_ik, ik_app
from nicol.skills.ik.chain import ArmChain

runner = CliRunner()
cli = typer.Typer()
cli.add_typer(ik_app, name="ik")


def reachable_line(target_id: object, side: str, seed: int) -> str:
    chain = ArmChain("right" if side == "right" else "left")
    rng = np.random.default_rng(seed)
    while True:
        position, rotation = chain.pose(chain.random_joints(rng))
        if position[2] > 0.85:
            break
    record = {
        "id": target_id,
        "arm": side,
        "position": [float(v) for v in position],
        "orientation": [float(v) for v in Rotation.from_matrix(rotation).as_quat()],
    }
    return json.dumps(record)


@pytest.fixture
def targets_file(tmp_path: Path) -> Path:
    lines = [
        reachable_line("a", "right", 1),
        "{not json",
        json.dumps({"id": "b", "arm": "middle", "position": [0.5, 0.0, 1.0]}),
        "",
        reachable_line(7, "left", 2),
        json.dumps({"id": "c", "arm": "right", "position": [0.5, -0.3, 0.6], "orientation": [0, 0, 0, 1]}),
        json.dumps({"id": "d", "arm": "right", "position": [0.5, -0.3]}),
        json.dumps({"id": "e", "arm": "right", "position": [0.55, -0.35, 1.0]}),
    ]
    path = tmp_path / "targets.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_solve_writes_one_answer_per_good_line_and_names_the_bad_ones(targets_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "answers.jsonl"
    result = runner.invoke(cli, ["ik", "solve", "--targets", str(targets_file), "--out", str(out), "--seed", "3"])
    assert result.exit_code == 1, result.output
    assert f"{targets_file}:2: not JSON" in result.output
    assert f"{targets_file}:3: arm: must be 'right' or 'left'" in result.output
    assert f"{targets_file}:6: target z 0.600 m is under the table top" in result.output
    assert f"{targets_file}:7: position: must be a list of 3 numbers" in result.output
    answers = [json.loads(line) for line in out.read_text(encoding="utf-8").splitlines()]
    assert [answer["id"] for answer in answers] == ["a", 7, "e"]
    for answer in answers:
        assert set(answer) == {"id", "joints", "time_s", "position_error_m", "orientation_error_deg"}
        assert len(answer["joints"]) == 8
        assert answer["position_error_m"] < 0.010 and answer["orientation_error_deg"] < 20.0
    again = tmp_path / "again.jsonl"
    runner.invoke(cli, ["ik", "solve", "--targets", str(targets_file), "--out", str(again), "--seed", "3"])
    assert [json.loads(line)["joints"] for line in again.read_text().splitlines()] == [a["joints"] for a in answers]


def test_solve_with_another_solver_and_unreachable_answers_null(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"id": 1, "arm": "right", "position": [2.5, -2.0, 1.0], "orientation": [0, 0, 0, 1]}))
    out = tmp_path / "a.jsonl"
    result = runner.invoke(cli, ["ik", "solve", "--targets", str(path), "--out", str(out), "--solver", "kdl",
                                    "--budget-s", "0.05"])  # fmt: skip
    assert result.exit_code == 0, result.output
    answer = json.loads(out.read_text())
    assert answer["joints"] is None and answer["position_error_m"] > 1.0


def test_a_target_the_solver_cannot_take_is_skipped_with_its_line(targets_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "answers.jsonl"
    result = runner.invoke(cli, ["ik", "solve", "--targets", str(targets_file), "--out", str(out), "--solver",
                                 "trac-ik"])  # fmt: skip
    assert result.exit_code == 1, result.output
    assert f"{targets_file}:8: trac-ik solves full poses only" in result.output
    assert [json.loads(line)["id"] for line in out.read_text().splitlines()] == ["a", 7]


def test_closest_mode_answers_joints_for_an_unreachable_target(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"id": 1, "arm": "right", "position": [1.9, -1.2, 1.1]}))
    out = tmp_path / "a.jsonl"
    result = runner.invoke(cli, ["ik", "solve", "--targets", str(path), "--out", str(out), "--closest",
                                    "--budget-s", "0.5"])  # fmt: skip
    assert result.exit_code == 0, result.output
    answer = json.loads(out.read_text())
    assert len(answer["joints"]) == 8 and answer["position_error_m"] > 0.3


def test_unknown_solver_and_missing_file_are_user_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "a.jsonl")
    assert main(["ik", "solve", "--targets", str(tmp_path / "none.jsonl"), "--out", out]) == 2
    assert "cannot read targets" in capsys.readouterr().err
    path = tmp_path / "t.jsonl"
    path.write_text("")
    assert main(["ik", "solve", "--targets", str(path), "--out", out, "--solver", "ikfast"]) == 2
    assert "unknown solver 'ikfast'" in capsys.readouterr().err
    assert main(["ik", "solve", "--targets", str(path), "--out", out, "--solver", "kdl", "--workers", "2"]) == 2


def test_bench_prints_the_table_and_writes_the_map(tmp_path: Path) -> None:
    app = typer.Typer()
    app.command()(bench_ik)
    png = tmp_path / "map.png"
    result = runner.invoke(app, ["--targets", "2", "--solvers", "gaikpy,kdl", "--budget-s", "0.2", "--map-grid", "2",
                                 "--map-budget-s", "0.05", "--map-out", str(png)])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "| grasp (paper criterion)" in result.output and "| random reachable (1e-5)" in result.output
    assert result.output.count("| gaikpy |") == 2 and result.output.count("| kdl |") == 2
    assert "reachability (2 x 2 grid" in result.output
    with Image.open(png) as image:
        assert image.width > 3 * 2 * 16
