"""Fixtures shared by the app tests."""

from __future__ import annotations

import pytest

from nicol.hardware.sim.robot import SimRobot


@pytest.fixture
def sim_disconnects(monkeypatch: pytest.MonkeyPatch) -> list[bool]:
    """One entry per `SimRobot.disconnect` call, which still disconnects: a test checks the robot was let go."""
    calls: list[bool] = []
    real_disconnect = SimRobot.disconnect

    def recording_disconnect(robot: SimRobot) -> None:
        calls.append(True)
        real_disconnect(robot)

    monkeypatch.setattr(SimRobot, "disconnect", recording_disconnect)
    return calls
