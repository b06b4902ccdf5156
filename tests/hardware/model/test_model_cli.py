"""`nicol-app model ...`: writes the URDF, lists joints and frames, checks joint values for self-collision."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from typer.testing import CliRunner, Result

from nicol.app.model_commands import model_app, parse_arm_joints
from nicol.config.errors import ConfigError
from nicol.hardware.errors import ModelError
from nicol.hardware.model.kinematics import all_movable_joint_names
from nicol.hardware.model.urdf import build_urdf

WIDE = {"COLUMNS": "200"}  # so rich does not wrap the tables
HOME_RIGHT = "1.57,0,0,0,0,0,0,0"


def _run(*args: str) -> Result:
    return CliRunner().invoke(model_app, list(args), env=WIDE)


def test_urdf_writes_the_generated_file_and_says_where(tmp_path: Path) -> None:
    out = tmp_path / "models" / "nicol.urdf"
    result = _run("urdf", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert out.read_text(encoding="utf-8") == build_urdf()
    assert str(out) in result.output
    assert ET.parse(out).getroot().tag == "robot"


def test_urdf_for_physics_gives_every_link_an_inertia(tmp_path: Path) -> None:
    out = tmp_path / "physics.urdf"
    assert _run("urdf", "--for-physics", "--out", str(out)).exit_code == 0
    links = ET.parse(out).getroot().findall("link")
    assert all(link.find("inertial") is not None for link in links if link.get("name") != "world")
    assert out.read_text(encoding="utf-8") == build_urdf(for_physics=True) != build_urdf()


def test_urdf_to_stdout_prints_only_the_urdf() -> None:
    result = _run("urdf", "--out", "-")
    assert result.exit_code == 0
    assert result.stdout == build_urdf()


def test_urdf_to_an_unwritable_place_is_a_config_error(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("", encoding="utf-8")
    result = _run("urdf", "--out", str(blocker / "nicol.urdf"))
    assert isinstance(result.exception, ConfigError)
    assert str(blocker) in str(result.exception)


def test_info_lists_every_movable_joint_with_its_limits() -> None:
    result = _run("info")
    assert result.exit_code == 0, result.output
    for names in all_movable_joint_names().values():
        for name in names:
            assert re.search(rf"\b{name}\b", result.output), name
    assert re.search(r"r_joint1\s+│\s+0\.0000\s+│\s+2\.5000\s+│", result.output)
    assert re.search(r"l_joint1\s+│\s+-2\.5000\s+│\s+0\.0000\s+│", result.output)
    assert re.search(r"joint_head_y\s+│\s+-0\.5830\s+│\s+1\.2820\s+│", result.output)


def test_info_shows_the_home_pose_positions_of_the_frames_of_interest() -> None:
    result = _run("info")
    assert re.search(r"r_tool0\s.*│\s+0\.650\s+│\s+-0\.512\s+│\s+1\.159\s+│", result.output)
    assert re.search(r"l_tool0\s.*│\s+0\.650\s+│\s+0\.512\s+│\s+1\.159\s+│", result.output)
    for frame in ("head_tool0_link", "left_eye_cam", "right_eye_cam", "realsense_color_optical_frame"):
        assert frame in result.output


def test_check_collisions_at_home_is_clear() -> None:
    result = _run("check-collisions", "--arm", "right", "--joints", HOME_RIGHT)
    assert result.exit_code == 0, result.output
    assert "no self-collision" in result.output


def test_check_collisions_reports_the_table_and_exits_1() -> None:
    result = _run("check-collisions", "--arm", "right", "--joints", "0,0,0,0,0,0,0,0")
    assert result.exit_code == 1
    assert "plate_link <-> r_link6" in result.output
    assert "penetration" in result.output


def test_check_collisions_for_the_left_arm_into_the_right() -> None:
    result = _run("check-collisions", "--arm", "left", "--joints", "[-1.57, 1.5, 0, 0, 0, 0, 0, 0]")
    assert result.exit_code == 1
    assert re.search(r"\bl_\w+ <-> r_\w+|\br_\w+ <-> l_\w+", result.output), result.output


@pytest.mark.parametrize(
    ("arm", "text", "error", "expected"),
    [
        ("right", "1,2,3", ConfigError, r"the right arm needs 8 comma-separated values.*got 3"),
        ("right", "1.57,0,x,0,0,0,0,0", ConfigError, r"^--joints: r_joint3: 'x' is not a number$"),
        ("right", "1.57,0,0,0,0,0,0,nan", ConfigError, r"r_joint8: 'nan' is not a finite number"),
        ("right", "3,0,0,0,0,0,0,0", ModelError, r"^r_joint1 = 3 rad is outside its limits \[0, 2\.5\] rad$"),
        ("left", HOME_RIGHT, ModelError, r"^l_joint1 = 1\.57 rad is outside its limits \[-2\.5, 0\] rad$"),
    ],
)
def test_bad_joint_values_name_the_joint(arm: str, text: str, error: type[Exception], expected: str) -> None:
    result = _run("check-collisions", "--arm", arm, "--joints", text)
    assert isinstance(result.exception, error), result.output
    assert re.search(expected, str(result.exception))


def test_parse_arm_joints_accepts_brackets_and_spaces() -> None:
    assert parse_arm_joints("left", " [-1.57, 0, 0, 0, 0, 0, 0, 0.5] ") == [-1.57, 0, 0, 0, 0, 0, 0, 0.5]


def test_an_unknown_arm_is_a_usage_error() -> None:
    result = _run("check-collisions", "--arm", "middle", "--joints", HOME_RIGHT)
    assert result.exit_code == 2
    assert "middle" in result.output


def test_the_nicol_app_cli_turns_a_bad_joint_into_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from nicol.app.cli import main

    assert main(["model", "urdf", "--out", str(tmp_path / "nicol.urdf")]) == 0
    assert (tmp_path / "nicol.urdf").read_text(encoding="utf-8") == build_urdf()
    assert main(["model", "check-collisions", "--joints", "9,0,0,0,0,0,0,0"]) == 2
    error_lines = capsys.readouterr().err.strip().splitlines()
    assert len(error_lines) == 1
    assert "r_joint1 = 9 rad is outside its limits" in error_lines[0]


def test_the_nicol_app_cli_exits_1_on_contact() -> None:
    from nicol.app.cli import main

    assert main(["model", "check-collisions", "--joints", "0,0,0,0,0,0,0,0"]) == 1


def test_the_nicol_app_cli_exits_2_on_a_usage_error() -> None:
    from nicol.app.cli import main

    assert main(["model", "check-collisions", "--arm", "middle", "--joints", HOME_RIGHT]) == 2
