"""The workspace fence through forward kinematics, and the latching e-stop."""

from __future__ import annotations

import threading

import pytest

from nicol.hardware.errors import CommandError
from nicol.hardware.workspace import EStop, WorkspaceFence

HOME = [1.57, 0, 0, 0, 0, 0, 0, 0]
DOWN = [0.9, 0, 0, 0, 0, 0, 0, 0]  # the hand swings below the table top
HANGING = [0, 0, 0, 0, 0, 0, 0, 0]  # power-on pose: the arm hangs down beside the table, behind the frame


@pytest.fixture(scope="module")
def fence() -> WorkspaceFence:
    return WorkspaceFence("right", table_top_z_m=0.80, margin_m=0.03, frame_x_min_m=0.05)


def test_home_is_inside(fence: WorkspaceFence) -> None:
    assert fence.violation(HOME) is None


def test_below_the_table_is_refused(fence: WorkspaceFence) -> None:
    violation = fence.violation(DOWN)
    assert violation is not None and violation.frame in ("r_tool0", "r_palm")
    assert violation.position_m[2] < 0.83
    assert "below the table top + margin (0.830 m)" in str(violation)


def test_behind_the_frame_is_refused(fence: WorkspaceFence) -> None:
    violation = fence.violation([1.57, -1.2, 0, 0, 0, 0, 0, 0])
    assert violation is not None and "behind the robot's frame" in violation.rule


def test_entering_is_refused_but_leaving_is_allowed(fence: WorkspaceFence) -> None:
    assert fence.entering(HOME, DOWN) is not None
    assert fence.violation(HANGING) is not None
    assert fence.entering(HANGING, HOME) is None  # from an outside pose the way back in is open
    assert fence.entering(HOME, HOME) is None


def test_a_higher_margin_moves_the_floor() -> None:
    strict = WorkspaceFence("right", table_top_z_m=0.80, margin_m=0.40, frame_x_min_m=0.05)
    assert strict.violation(HOME) is not None  # the hand at home is about 0.36 m above the table


def test_estop_latches_from_any_thread() -> None:
    stop = EStop()
    assert not stop.engaged and stop.poll() is None
    worker = threading.Thread(target=stop.trigger, args=("from a button thread",))
    worker.start()
    worker.join()
    assert stop.engaged and stop.poll() == "from a button thread"
    stop.trigger("again")
    assert stop.reason == "from a button thread" and stop.triggers == 1
    stop.reset()
    assert not stop.engaged


def test_a_polled_button_and_its_reset() -> None:
    stop = EStop()
    pressed = [False]
    stop.add_input("red button", lambda: pressed[0])
    assert stop.poll() is None
    pressed[0] = True
    assert stop.poll() == "e-stop button 'red button' pressed"
    with pytest.raises(CommandError, match="red button still pressed"):
        stop.reset()
    pressed[0] = False
    stop.reset()
    assert stop.poll() is None
