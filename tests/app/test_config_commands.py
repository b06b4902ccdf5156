"""`nicol-app config check` looks for the serial ports a robot file names."""

from __future__ import annotations

from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.hardware.real.config import example_config_text


def _robot_file(tmp_path: Path) -> Path:
    """The example file with each bus on its own file under `tmp_path`: all present but the right hand's."""
    text = example_config_text()
    for number in range(5):
        device = tmp_path / ("ttyNICOL-right-hand" if number == 2 else f"device{number}")
        if number != 2:
            device.touch()
        text = text.replace(f"port: /dev/ttyUSB{number}", f"port: {device}")
    path = tmp_path / "robot.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_port_that_is_not_present_is_a_warning_naming_it_and_its_bus(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _robot_file(tmp_path)
    assert main(["config", "check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "OK, 28 servos on 5 buses" in out
    warnings = [line for line in out.splitlines() if "warning" in line]
    assert warnings == [f"{path}: warning: port {tmp_path / 'ttyNICOL-right-hand'} of bus right_hand is not present"]


def test_strict_makes_a_missing_port_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _robot_file(tmp_path)
    assert main(["config", "check", "--strict", str(path)]) == 2
    assert "ttyNICOL-right-hand of bus right_hand is not present" in capsys.readouterr().out
    (tmp_path / "ttyNICOL-right-hand").touch()
    assert main(["config", "check", "--strict", str(path)]) == 0
    assert "warning" not in capsys.readouterr().out


def test_a_missing_face_board_port_is_named_too(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _robot_file(tmp_path)
    (tmp_path / "ttyNICOL-right-hand").touch()
    text = path.read_text(encoding="utf-8").replace("face_board_port: null", "face_board_port: /dev/nicol-face-gone")
    path.write_text(text, encoding="utf-8")
    assert main(["config", "check", str(path)]) == 0
    assert "port /dev/nicol-face-gone of the face board is not present" in capsys.readouterr().out
