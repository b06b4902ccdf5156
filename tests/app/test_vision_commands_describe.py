"""`nicol-app vision locate --scenario FILE --object NAME PICTURE...`: any object a scenario declares, found by its
description in sim eye pictures taken from a known head pose."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from PIL import Image

from nicol.app.cli import main
from nicol.hardware.model.parts import LOOK_AT_TABLE_HEAD_RAD
from nicol.hardware.sim.config import SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig, grasp_object
from nicol.skills.vision.locate import SCAN_HEAD_POSES_RAD

TOLERANCE_M = 0.006
BOX_XY_M = (0.45, 0.3)
LEFT_BOX_XY_M = (0.45, 0.55)  # far to the left: seen where the head turns to the left half
LEFT_LOOK_RAD = SCAN_HEAD_POSES_RAD["left"][0]
SCENARIO = """\
scenario: find the green box
world:
  objects:
    - {{name: grasp_object, shape: cylinder, position_xy_m: [0.5, -0.3], radius_m: 0.03, height_m: 0.14}}
    - {{name: green_box, shape: box, position_xy_m: [{x}, {y}], size_m: [0.06, 0.06, 0.1],
       top_colour_rgb: [0.1, 0.7, 0.2], bottom_colour_rgb: [0.1, 0.7, 0.2]}}
    - {{name: blue_box, shape: box, position_xy_m: [0.6, 0.0], size_m: [0.06, 0.06, 0.1],
       top_colour_rgb: [0.1, 0.2, 0.8], bottom_colour_rgb: [0.1, 0.2, 0.8]}}  # declared, never in the pictures
tree:
  locate: {{object: green_box}}
"""


def green_box(xy: tuple[float, float]) -> ObjectConfig:
    green = (0.1, 0.7, 0.2)
    return ObjectConfig(
        name="green_box",
        shape="box",
        position_xy_m=xy,
        size_m=(0.06, 0.06, 0.1),
        top_colour_rgb=green,
        bottom_colour_rgb=green,
    )


def eye_picture(path: Path, box_xy_m: tuple[float, float], head_rad: tuple[float, float], eye: str = "left") -> Path:
    """What the sim's eye sees with the head at `head_rad`, the box and the paper's object on the table."""
    config = SimConfig(objects=[grasp_object((0.5, -0.3)), green_box(box_xy_m)], look_at_table_head_rad=head_rad)
    with SimRobot(config) as robot:
        robot.clock.advance(0.2)  # the objects settle on the table
        Image.fromarray(robot.camera(f"{eye}_eye").capture()).save(path)
    return path


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    here = tmp_path_factory.mktemp("describe-pictures")
    (here / "box.yaml").write_text(SCENARIO.format(x=BOX_XY_M[0], y=BOX_XY_M[1]))
    (here / "left_box.yaml").write_text(SCENARIO.format(x=LEFT_BOX_XY_M[0], y=LEFT_BOX_XY_M[1]))
    eye_picture(here / "box.png", BOX_XY_M, LOOK_AT_TABLE_HEAD_RAD)
    eye_picture(here / "left_box.png", LEFT_BOX_XY_M, LEFT_LOOK_RAD)
    eye_picture(here / "left_box_ahead.png", LEFT_BOX_XY_M, LOOK_AT_TABLE_HEAD_RAD)
    return here


def answer(argv: list[str], capsys: pytest.CaptureFixture[str], codes: tuple[int, ...] = (0,)) -> dict[str, object]:
    assert main(["vision", "locate", *argv]) in codes, capsys.readouterr().err
    found: dict[str, object] = json.loads(capsys.readouterr().out)
    return found


def at(found: dict[str, object], xy: tuple[float, float]) -> bool:
    assert found["found"] is True, found
    return math.hypot(float(found["x_m"]) - xy[0], float(found["y_m"]) - xy[1]) < TOLERANCE_M  # type: ignore[arg-type]


def test_a_declared_green_box_is_found_in_a_sim_eye_picture(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["--scenario", str(folder / "box.yaml"), "--object", "green_box", str(folder / "box.png")]
    found = answer(argv, capsys)
    assert at(found, BOX_XY_M) and found["pipeline"] == "describe" and found["object"] == "green_box"
    assert found == answer([*argv, "--pipeline", "describe"], capsys)  # the scenario's default pipeline: describe


def test_the_head_pose_a_picture_was_taken_from_places_what_it_shows(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--scenario", str(folder / "left_box.yaml"), "--object", "green_box", str(folder / "left_box.png")]
    yaw, pitch = LEFT_LOOK_RAD
    assert at(answer([*argv, "--head", f"{yaw},{pitch}"], capsys), LEFT_BOX_XY_M)
    # Taken as if from the look-at-table pose, the same picture shows the box somewhere else, or no box at all.
    wrong = answer(argv, capsys, codes=(0, 1))
    assert wrong["found"] is False or not at(wrong, LEFT_BOX_XY_M)


def test_several_pictures_are_the_looks_of_one_scan(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    yaw, pitch = LEFT_LOOK_RAD
    argv = ["--scenario", str(folder / "left_box.yaml"), "--object", "green_box"]
    pictures = [str(folder / "left_box_ahead.png"), str(folder / "left_box.png")]
    heads = ["--head", "0.0,0.9", "--head", f"{yaw},{pitch}"]
    assert at(answer([*argv, *heads, *pictures], capsys), LEFT_BOX_XY_M)


def test_a_declared_object_the_pictures_do_not_show_is_not_found(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["--scenario", str(folder / "box.yaml"), "--object", "blue_box", str(folder / "box.png")]
    found = answer(argv, capsys, codes=(1,))
    assert found["found"] is False and "blue_box not found on the table" in str(found["reason"])


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["vision", "locate", *argv]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert captured.out == "" and "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def test_bad_inputs_are_one_line_naming_what_is_wrong(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario, picture = str(folder / "box.yaml"), str(folder / "box.png")
    err = _refused(["--scenario", scenario, "--object", "green_bx", picture], capsys)
    assert "no object 'green_bx'" in err and "did you mean 'green_box'?" in err and scenario in err
    err = _refused(["--scenario", str(folder / "missing.yaml"), "--object", "green_box", picture], capsys)
    assert "missing.yaml: no such file" in err
    err = _refused(["--scenario", scenario, "--object", "green_box", "--pipeline", "cnn", picture], capsys)
    assert "cnn pipeline knows only grasp_object" in err and "--pipeline describe" in err
    assert "--pipeline" in _refused(["--scenario", scenario, "--pipeline", "sonar", picture], capsys)
    assert "give --scenario FILE" in _refused(["--object", "green_box", "--pipeline", "describe", picture], capsys)
    assert "--head" in _refused(["--scenario", scenario, "--object", "green_box", "--head", "up", picture], capsys)
    too_many = [picture] * (len(SCAN_HEAD_POSES_RAD["table"]) + 1)
    assert "pictures" in _refused(["--scenario", scenario, "--object", "green_box", *too_many], capsys)
    assert "--eye" in _refused(["--scenario", scenario, "--object", "green_box", "--eye", "third", picture], capsys)
