"""`nicol-app bench bus`: the emulated buses' cycle and bytes, and what a fault costs."""

from __future__ import annotations

import logging

import pytest

from nicol.app.cli import main
from nicol.lab.bus_bench import measure_bus_cycle, measure_fault


def test_bus_benchmark_measures(capsys: pytest.CaptureFixture[str]) -> None:
    result = measure_bus_cycle(5)
    assert result.servos == 26 and result.buses == 4
    # per arm bus: sync write (14 + 6 * 5 B), sync read (14 + 6 B) and 6 status packets of 11 + 10 B
    assert result.bytes_per_cycle == pytest.approx(2 * (44 + 20 + 6 * 21) + 2 * (35 + 21 + 7 * 45), rel=0.05)
    assert 0 < result.median_period_s < 1.0
    assert main(["bench", "bus", "--cycles", "5"]) == 0
    assert "bytes per cycle" in capsys.readouterr().out


def test_the_fault_bench_times_a_silent_servo(capsys: pytest.CaptureFixture[str]) -> None:
    result = measure_fault("silent", robot_s=0.6)
    assert result.detected_after_s is not None and result.detected_after_s <= 0.1
    assert "r_joint2 (ID 2" in result.reason and result.wall_s > 0 and result.healthy_wall_s > 0
    assert main(["bench", "bus", "--fault", "unheard-of"]) == 2
    assert "--fault: unknown fault 'unheard-of'" in capsys.readouterr().err


def test_the_late_fault_bench_blames_the_late_servo_in_every_hold_warning(caplog: pytest.LogCaptureFixture) -> None:
    """A reply 0.3 s late still holds the line when the hold goals are checked at disconnect: the servo that did not
    answer first (r_joint4) is the one named, never the first servo of the next request (r_joint1)."""
    with caplog.at_level(logging.WARNING, logger="nicol.dynamixel"):
        result = measure_fault("late", robot_s=0.6)
    assert "r_joint4 (ID 4" in result.reason
    warnings = [record.getMessage() for record in caplog.records if record.levelno == logging.WARNING]
    holds = [message for message in warnings if "hold" in message]
    assert holds, warnings
    assert all("r_joint4 (ID 4" in message for message in holds), holds
    assert not any("r_joint1" in message for message in warnings), warnings


@pytest.mark.parametrize(
    ("fault", "subject"),
    [("finger-overload", "right hand index"), ("head-unplugged", "head"), ("face-silent", "face")],
)
def test_the_fault_bench_times_the_incident_naming_the_part(fault: str, subject: str) -> None:
    result = measure_fault(fault, robot_s=0.6)
    assert result.incident_subject == subject
    assert result.incident_after_s is not None and result.incident_after_s <= 0.5


def test_the_fault_bench_prints_the_incident(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "bus", "--fault", "head-unplugged"]) == 0
    assert "robot time from the fault to the part_fault incident (head)" in capsys.readouterr().out
