"""What every RH8D hand does alike: targets by name keep the other DoF, open lets go unless refused, close takes the
thumb's share from the model."""

from __future__ import annotations

import numpy as np
import pytest

from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle
from nicol.hardware.errors import CommandError
from nicol.hardware.hand import RH8DHand
from nicol.hardware.model.parts import HAND_CLOSED_RAD, HAND_DOF_NAMES, HAND_OPEN_RAD, THUMB_ABDUCTION_CLOSE_SHARE
from nicol.hardware.safety import GuardedTargets


class RecordingHand(RH8DHand):
    """A hand that records what the shared commands ask of a backend; `refuse` makes every command refused."""

    def __init__(self, refuse: str | None = None) -> None:
        super().__init__("right", speed_cap_rad_s=1.0, on_clip=None)
        self.refuse = refuse
        self.commanded = np.full(len(HAND_DOF_NAMES), HAND_OPEN_RAD)
        self.calls: list[tuple[str, bool]] = []
        self.released = 0
        self.held = 0

    def read(self) -> FloatArray:
        return self.commanded.copy()

    def holding(self) -> str | None:
        return None

    def _commanded_rad(self) -> FloatArray:
        return self.commanded

    def _command(self, goal: FloatArray, until_contact: bool, description: str) -> CommandHandle[GuardedTargets]:
        guarded = self.guard.guard_targets(goal)
        self.calls.append((description, until_contact))
        if self.refuse is not None:
            return CommandHandle.refused(description, guarded, self.refuse)
        self._handle = CommandHandle(description, guarded)
        return self._handle

    def _hold(self) -> None:
        self.held += 1

    def _release(self) -> None:
        self.released += 1


def test_targets_by_name_keep_the_other_dof_where_they_are_commanded() -> None:
    hand = RecordingHand()
    hand.commanded[:] = 0.5
    sent = hand.set_targets({"index": 1.0}).sent.targets_rad
    assert list(sent) == [0.5, 0.5, 1.0, 0.5, 0.5]
    assert hand.calls == [("right hand targets", False)]


def test_a_full_close_swings_the_thumb_in_by_its_share_and_the_fingers_all_the_way() -> None:
    hand = RecordingHand()
    sent = hand.close().sent.targets_rad
    span = HAND_CLOSED_RAD - HAND_OPEN_RAD
    assert sent[0] == pytest.approx(HAND_OPEN_RAD + THUMB_ABDUCTION_CLOSE_SHARE * span)
    assert list(sent[1:]) == pytest.approx([HAND_CLOSED_RAD] * 4)
    assert hand.calls == [("right hand close 1.00", True)]
    with pytest.raises(CommandError, match="close amount must be within"):
        hand.close(1.5)


def test_an_open_lets_go_unless_it_is_refused() -> None:
    moving = RecordingHand()
    moving.open()
    assert moving.released == 1
    refused = RecordingHand(refuse="e-stop pressed")
    assert refused.open().reason == "e-stop pressed"
    assert refused.released == 0  # nothing is dropped


def test_halt_ends_the_running_command_and_holds() -> None:
    hand = RecordingHand()
    handle = hand.close()
    hand.halt("e-stop", cancel=False)
    assert handle.done and handle.reason == "e-stop"
    assert hand.held == 1
