"""Shared set-up for the hardware tests: the real driver stack on the bus and face-board emulators.

`tests/hardware/sim` overrides `robot` with the simulator.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from nicol.hardware.emulated.robot import EmulatedRobot, build_emulated_robot


@pytest.fixture
def robot() -> Iterator[EmulatedRobot]:
    """The emulated NICOL, connected (arms at home, hands open), disconnected after the test."""
    with build_emulated_robot() as connected:
        yield connected
