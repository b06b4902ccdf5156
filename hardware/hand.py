"""What every RH8D hand does alike, whichever backend drives it: targets by order or by name, open, close by an
amount, halt. A backend says how a command starts (`_command`), how the hand holds still (`_hold`) and how it lets
go of what it holds (`_release`); the DoF range and the thumb's share of a close live in `nicol.hardware.model.parts`.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray
from nicol.hardware.commands import CommandHandle
from nicol.hardware.interfaces import Hand
from nicol.hardware.model.parts import (
    HAND_CLOSED_RAD,
    HAND_DOF_NAMES,
    HAND_OPEN_RAD,
    THUMB_ABDUCTION_CLOSE_SHARE,
    Side,
)
from nicol.hardware.safety import ClipReport, GuardedTargets, JointGuard, close_targets, target_vector


class RH8DHand(Hand):
    """The commands of the `Hand` interface in terms of a backend's `_command`, `_hold` and `_release`."""

    def __init__(self, side: Side, speed_cap_rad_s: float, on_clip: ClipReport | None) -> None:
        self.side = side
        self.dof_names = HAND_DOF_NAMES
        dof = len(HAND_DOF_NAMES)
        self.guard = JointGuard(
            f"{side} hand",
            list(HAND_DOF_NAMES),
            np.full(dof, HAND_OPEN_RAD),
            np.full(dof, HAND_CLOSED_RAD),
            speed_cap_rad_s,
            on_clip,
        )
        self._handle: CommandHandle[GuardedTargets] | None = None

    def set_targets(self, targets: npt.ArrayLike | Mapping[str, float]) -> CommandHandle[GuardedTargets]:
        return self._command(
            target_vector(f"{self.side} hand", HAND_DOF_NAMES, targets, self._commanded_rad()),
            until_contact=False,
            description=f"{self.side} hand targets",
        )

    def open(self) -> CommandHandle[GuardedTargets]:
        goal = np.full(len(HAND_DOF_NAMES), HAND_OPEN_RAD)
        handle = self._command(goal, until_contact=False, description=f"{self.side} hand open")
        if not handle.done:  # a refused open (the e-stop, a faulted bus) keeps the grip: nothing is dropped
            self._release()
        return handle

    def close(self, amount: float = 1.0) -> CommandHandle[GuardedTargets]:
        part = f"{self.side} hand"
        goal = close_targets(part, amount, THUMB_ABDUCTION_CLOSE_SHARE, HAND_OPEN_RAD, HAND_CLOSED_RAD)
        return self._command(goal, until_contact=True, description=f"{part} close {amount:.2f}")

    def halt(self, reason: str, *, cancel: bool = False) -> None:
        """Stop where the fingers are (a grip holds on); the running command fails (or is cancelled) with the
        reason (the e-stop)."""
        if self._handle is not None:
            self._handle.end(reason, cancel=cancel)
        self._hold()

    @abc.abstractmethod
    def _commanded_rad(self) -> FloatArray:
        """Where each DoF is commanded now: a target that names some DoF leaves the others there."""

    @abc.abstractmethod
    def _command(self, goal: FloatArray, until_contact: bool, description: str) -> CommandHandle[GuardedTargets]:
        """Start moving toward `goal` (each finger stopping at contact when `until_contact`), or refuse."""

    @abc.abstractmethod
    def _hold(self) -> None:
        """Stop where the fingers are commanded now."""

    @abc.abstractmethod
    def _release(self) -> None:
        """Let go of what the hand holds (an open that moves ends the grip at once)."""
