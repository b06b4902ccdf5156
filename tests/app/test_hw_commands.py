"""`nicol-app hw scan`, `nicol-app config check` and `nicol-app bench bus` through the real entry point."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from nicol.app.cli import main
from nicol.app.hw_commands import parse_id_ranges
from nicol.config.errors import ConfigError
from nicol.hardware.emulated.dynamixel_bus import DynamixelBusEmulator
from nicol.hardware.emulated.servo import EmulatedServo
from nicol.hardware.real.config import example_config_text
from nicol.hardware.real.control_tables import MX_64_2, PH54_200_S500_R


@pytest.fixture
def emulator() -> Iterator[DynamixelBusEmulator]:
    with DynamixelBusEmulator([EmulatedServo(1, PH54_200_S500_R), EmulatedServo(19, MX_64_2)]) as running:
        yield running


def test_scan_lists_what_answers(emulator: DynamixelBusEmulator, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hw", "scan", "--port", emulator.port, "--ids", "0-3,18-20", "--timeout-s", "0.02"]) == 0
    out = capsys.readouterr().out
    assert "PH54-200-S500-R" in out and "MX-64-2.0" in out and "2020" in out and "311" in out


def test_scan_with_nobody_there(emulator: DynamixelBusEmulator, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hw", "scan", "--port", emulator.port, "--ids", "5-6", "--timeout-s", "0.02"]) == 1
    assert "no servo answered" in capsys.readouterr().out


def test_scan_mistakes_are_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["hw", "scan", "--port", "/dev/nicol-dxl-missing", "--ids", "1"]) == 2
    assert "cannot open DYNAMIXEL bus /dev/nicol-dxl-missing" in capsys.readouterr().err
    assert main(["hw", "scan", "--port", "/dev/null", "--ids", "1-300"]) == 2
    assert "--ids" in capsys.readouterr().err


def test_id_ranges() -> None:
    assert parse_id_ranges("1-3, 30,2") == [1, 2, 3, 30]
    with pytest.raises(ConfigError, match="expected IDs like"):
        parse_id_ranges("one")


def test_config_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    good = tmp_path / "robot.yaml"
    good.write_text(example_config_text(), encoding="utf-8")
    assert main(["config", "check", str(good)]) == 0
    assert "OK, 28 servos on 5 buses" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text(example_config_text().replace("id: 19,", "id: 300,"), encoding="utf-8")
    assert main(["config", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:" in err and "head.joints[0].id" in err


def test_config_example(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "example"]) == 0
    assert capsys.readouterr().out == example_config_text()
