"""`nicol-app ik solve` through typer's runner and the real entry point."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
import typer
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from nicol.app.cli import main
from nicol.app.ik_commands import ik_app
from nicol.skills.ik.base import IKTolerance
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
        assert set(answer) == {"id", "joints", "reached", "time_s", "position_error_m", "orientation_error_deg"}
        assert len(answer["joints"]) == 8
        assert answer["position_error_m"] < 0.010 and answer["orientation_error_deg"] < 20.0
    again = tmp_path / "again.jsonl"
    runner.invoke(cli, ["ik", "solve", "--targets", str(targets_file), "--out", str(again), "--seed", "3"])
    assert [json.loads(line)["joints"] for line in again.read_text().splitlines()] == [a["joints"] for a in answers]


def test_solve_with_another_solver_and_unreachable_answers_null(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"id": 1, "arm": "right", "position": [2.5, -2.0, 1.0], "orientation": [0, 0, 0, 1]}))
    out = tmp_path / "a.jsonl"
    result = runner.invoke(
        cli, ["ik", "solve", "--targets", str(path), "--out", str(out), "--solver", "kdl", "--budget-s", "0.05"]
    )
    assert result.exit_code == 0, result.output
    answer = json.loads(out.read_text())
    assert answer["joints"] is None and answer["position_error_m"] > 1.0


def test_a_target_the_solver_cannot_take_is_skipped_with_its_line(targets_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "answers.jsonl"
    result = runner.invoke(
        cli, ["ik", "solve", "--targets", str(targets_file), "--out", str(out), "--solver", "trac-ik"]
    )
    assert result.exit_code == 1, result.output
    assert f"{targets_file}:8: trac-ik solves full poses only" in result.output
    assert [json.loads(line)["id"] for line in out.read_text().splitlines()] == ["a", 7]


def test_closest_mode_answers_joints_for_an_unreachable_target(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"id": 1, "arm": "right", "position": [1.9, -1.2, 1.1]}))
    out = tmp_path / "a.jsonl"
    result = runner.invoke(
        cli, ["ik", "solve", "--targets", str(path), "--out", str(out), "--closest", "--budget-s", "0.5"]
    )
    assert result.exit_code == 0, result.output
    answer = json.loads(out.read_text())
    assert len(answer["joints"]) == 8 and answer["position_error_m"] > 0.3


def test_unknown_solver_and_missing_file_are_user_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "a.jsonl")
    assert main(["ik", "solve", "--targets", str(tmp_path / "none.jsonl"), "--out", out]) == 2
    assert "none.jsonl: no such file" in capsys.readouterr().err
    path = tmp_path / "t.jsonl"
    path.write_text("")
    assert main(["ik", "solve", "--targets", str(path), "--out", out, "--solver", "ikfast"]) == 2
    assert "unknown solver 'ikfast'" in capsys.readouterr().err
    assert main(["ik", "solve", "--targets", str(path), "--out", out, "--solver", "kdl", "--closest"]) == 2
    assert main(["ik", "solve", "--targets", str(path), "--out", out, "--solver", "kdl", "--config", "paper"]) == 2
    assert main(["ik", "solve", "--targets", str(path), "--out", out, "--config", "quick"]) == 2


# --- hostile targets files -----------------------------------------------------------------------------------------


def hostile_file(tmp_path: Path, hostile: bytes) -> Path:
    """A good line, the hostile one, another good line."""
    path = tmp_path / "hostile.jsonl"
    good_first = reachable_line("first", "right", 1).encode()
    good_last = reachable_line("last", "left", 2).encode()
    path.write_bytes(good_first + b"\n" + hostile + b"\n" + good_last + b"\n")
    return path


@pytest.mark.parametrize(
    ("hostile", "says"),
    [
        (b'{"id": 1, "arm": "right", "position": [' + b"9" * 400 + b", 0.0, 1.0]}", "position: must be"),
        (b"[" * 100_000 + b"]" * 100_000, "longer than"),
        (b"[" * 1_000 + b"]" * 1_000, "nested deeper than"),
        (b'{"id": "\xff\xfe", "arm": "right", "position": [0.5, -0.3, 1.0]}', "not UTF-8"),
        (b'{"id": ' + b"7" * 5000 + b', "arm": "right", "position": [0.5, -0.3, 1.0]}', "longer than"),
        (b'{"id": ' + b"7" * 400 + b', "arm": "right", "position": [0.5, -0.3, 1.0]}', "id: must be"),
        (b'{"id": 1, "arm": "' + b"x" * 3000 + b'", "position": [0.5, -0.3, 1.0]}', "arm: must be"),
    ],
    ids=[
        "400-digit number",
        "100k nested brackets",
        "1000 nested brackets",
        "not utf-8",
        "5000-digit id",
        "400-digit id",
        "long arm",
    ],
)
def test_a_hostile_line_is_reported_briefly_and_the_others_solved(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], hostile: bytes, says: str
) -> None:
    path = hostile_file(tmp_path, hostile)
    out = tmp_path / "answers.jsonl"
    code = main(["ik", "solve", "--targets", str(path), "--out", str(out), "--tolerance", "paper"])
    captured = capsys.readouterr()
    assert code == 1, captured
    assert "Traceback" not in captured.err + captured.out
    assert f"{path}:2: " in captured.err and says in captured.err
    assert len(captured.err) < 600  # the hostile content is not echoed
    assert [json.loads(line)["id"] for line in out.read_text().splitlines()] == ["first", "last"]


def test_a_device_or_a_directory_is_refused_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "a.jsonl")
    for source, says in (("/dev/zero", "is a character device, not a regular file"), (str(tmp_path), "is a folder")):
        assert main(["ik", "solve", "--targets", source, "--out", out]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and f"{source}: {says}" in err


def test_a_named_pipe_is_refused_without_waiting_for_a_writer(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pipe = tmp_path / "targets.jsonl"
    os.mkfifo(pipe)
    started_s = time.monotonic()
    assert main(["ik", "solve", "--targets", str(pipe), "--out", str(tmp_path / "a.jsonl")]) == 2
    assert time.monotonic() - started_s < 5.0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "is a named pipe, not a regular file" in err


def test_an_oversized_targets_file_is_refused_before_it_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from nicol.app import ik_commands

    monkeypatch.setattr(ik_commands, "MAX_TARGETS_FILE_BYTES", 1000)
    path = tmp_path / "big.jsonl"
    path.write_text((reachable_line("a", "right", 1) + "\n") * 20)
    assert main(["ik", "solve", "--targets", str(path), "--out", str(tmp_path / "a.jsonl")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{path}: " in err and "larger than the 1000 bytes limit for a targets file" in err


def test_nesting_depth_ignores_brackets_inside_strings() -> None:
    from nicol.app.ik_commands import nesting_depth

    assert nesting_depth('{"id": "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[", "a": [[1]]}') == 3
    assert nesting_depth('{"id": "\\"[[[[[[[[[[[[[[[[[[[[[[[[[[", "a": [1]}') == 2
    assert nesting_depth("[" * 50 + "]" * 50) == 50


# --- tolerance and reporting ---------------------------------------------------------------------------------------


def test_solve_answers_at_the_strict_tolerance_by_default(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(reachable_line("a", "right", 5) + "\n" + reachable_line("b", "left", 6) + "\n")
    out = tmp_path / "a.jsonl"
    result = runner.invoke(cli, ["ik", "solve", "--targets", str(path), "--out", str(out)])
    assert result.exit_code == 0, result.output
    for answer in map(json.loads, out.read_text().splitlines()):
        assert answer["reached"] is True
        assert answer["position_error_m"] <= 1e-5 and answer["orientation_error_deg"] <= np.degrees(1e-5)
    assert "targets/s" in result.output


@pytest.mark.parametrize(
    ("value", "says"),
    [("loose", "strict, paper or MM,DEG"), ("1,-2", "positive"), ("1,nan", "positive"), ("1,2,3", "MM,DEG")],
)
def test_a_bad_tolerance_is_a_user_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str, says: str
) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(reachable_line("a", "right", 5) + "\n")
    assert main(["ik", "solve", "--targets", str(path), "--out", str(tmp_path / "a.jsonl"), "--tolerance", value]) == 2
    err = capsys.readouterr().err
    assert "--tolerance" in err and says in err


def test_tolerance_in_millimetres_and_degrees_and_closest_reports_not_reached(tmp_path: Path) -> None:
    from nicol.skills.ik.base import parse_tolerance

    assert parse_tolerance("2.5,3") == IKTolerance(0.0025, 3.0)
    assert parse_tolerance("paper") == IKTolerance(0.010, 20.0)
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"id": 1, "arm": "right", "position": [1.9, -1.2, 1.1], "orientation": [0, 0, 0, 1]}))
    out = tmp_path / "a.jsonl"
    result = runner.invoke(
        cli, ["ik", "solve", "--targets", str(path), "--out", str(out), "--closest", "--budget-s", "0.2"]
    )
    assert result.exit_code == 0, result.output
    answer = json.loads(out.read_text())
    assert answer["reached"] is False and len(answer["joints"]) == 8 and answer["position_error_m"] > 0.3


def test_two_workers_give_the_same_answers_in_the_same_order(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text("".join(reachable_line(index, ("right", "left")[index % 2], index) + "\n" for index in range(6)))
    answers = []
    for workers in ("1", "2"):
        out = tmp_path / f"a{workers}.jsonl"
        result = runner.invoke(cli, ["ik", "solve", "--targets", str(path), "--out", str(out), "--workers", workers])
        assert result.exit_code == 0, result.output
        assert f"on {workers} worker(s)" in result.output
        answers.append([json.loads(line) for line in out.read_text().splitlines()])
    assert [answer["id"] for answer in answers[1]] == list(range(6))
    assert [answer["joints"] for answer in answers[0]] == [answer["joints"] for answer in answers[1]]


def test_the_papers_configuration_is_still_there(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(reachable_line("a", "right", 5) + "\n")
    out = tmp_path / "a.jsonl"
    result = runner.invoke(
        cli, ["ik", "solve", "--targets", str(path), "--out", str(out), "--config", "paper", "--tolerance", "paper"]
    )
    assert result.exit_code == 0, result.output
    assert "gaikpy-paper: 1/1 reached (paper: 10 mm, 20 deg)" in result.output


def test_many_bad_lines_are_counted_past_the_first_hundred(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text("{bad\n" * 250 + reachable_line("good", "right", 1) + "\n")
    out = tmp_path / "a.jsonl"
    assert main(["ik", "solve", "--targets", str(path), "--out", str(out), "--tolerance", "paper"]) == 1
    captured = capsys.readouterr()
    assert captured.err.count("not JSON") == 100 and "150 more bad line(s)" in captured.err
    assert "250 bad line(s) skipped" in captured.out
    assert [json.loads(line)["id"] for line in out.read_text().splitlines()] == ["good"]


def test_a_line_at_the_length_limit_is_read(tmp_path: Path) -> None:
    from nicol.app.ik_commands import MAX_LINE_BYTES, read_targets

    text = reachable_line("x", "right", 1)
    padded = "{" + " " * (MAX_LINE_BYTES - len(text)) + text[1:]  # white space grows the line to the limit
    assert len(padded) == MAX_LINE_BYTES
    path = tmp_path / "t.jsonl"
    path.write_text(padded + "\n" + padded + " \n")
    read = read_targets(path)
    assert len(read.targets) == 1 and read.bad_lines == 1


def test_a_file_whose_every_line_is_bad_is_a_user_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Nothing to solve is not "0/0 reached": exit 2, one line naming the file and the first bad line."""
    path = tmp_path / "t.jsonl"
    path.write_text("\n{bad\n" + json.dumps({"id": 1, "arm": "middle", "position": [0.5, 0.0, 1.0]}) + "\n")
    out = tmp_path / "a.jsonl"
    assert main(["ik", "solve", "--targets", str(path), "--out", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.count("\n") == 0, err
    assert f"{path}:2: not JSON" in err and "every line of the file is bad (2 lines)" in err
    assert "reached" not in captured.out and not out.exists()


def test_a_file_whose_every_target_the_solver_refuses_is_a_user_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"id": 1, "arm": "right", "position": [0.55, -0.35, 1.0]}) + "\n")
    out = tmp_path / "a.jsonl"
    assert main(["ik", "solve", "--targets", str(path), "--out", str(out), "--solver", "trac-ik"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:1: trac-ik solves full poses only" in err and "every line of the file is bad (1 line)" in err


def test_a_target_beyond_the_arms_reach_is_answered_at_once_with_the_reason(tmp_path: Path) -> None:
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"id": 1, "arm": "left", "position": [1.2, 1.0, 1.2], "orientation": [0, 0, 0, 1]}))
    out = tmp_path / "a.jsonl"
    result = runner.invoke(cli, ["ik", "solve", "--targets", str(path), "--out", str(out)])
    assert result.exit_code == 0, result.output
    answer = json.loads(out.read_text())
    assert answer["reached"] is False and answer["joints"] is None and answer["time_s"] == 0.0
    assert "beyond the left arm's reach of 0.915 m from its shoulder" in answer["out_of_reach"]
    assert answer["position_error_m"] > 0.5 and answer["orientation_error_deg"] is None
