"""Grasp and release through the Hand interface only: open, reach the object, close, and check what is held.

Whether the hand really holds the object is the backend's answer (`Hand.holding()`): on the simulator a grasp
happens by contact, on the real robot by the hand's own sensing. A grasp that closes on nothing fails with the
reason; so does a reach that cannot be planned.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from nicol.hardware.interfaces import Robot, holds
from nicol.hardware.model.parts import Side
from nicol.skills.action import CommandAction, FinishedAction, SkillAction
from nicol.skills.combinators import SequenceAction
from nicol.skills.motion import GraspObject, MotionError, MotionSkills

PLACE_HEIGHT_M = 0.01  # an object is let go this far above where it stands


class GraspSkills:
    """Pick up and let go with either hand, over the motion skills of the same robot."""

    def __init__(self, robot: Robot, motion: MotionSkills) -> None:
        self.robot = robot
        self.motion = motion

    def _hand_open(self, side: Side) -> Callable[[], SkillAction[Any]]:
        return lambda: CommandAction(f"open the {side} hand", self.robot.hands[side].open())

    def _hand_close(self, side: Side) -> Callable[[], SkillAction[Any]]:
        return lambda: CommandAction(f"close the {side} hand", self.robot.hands[side].close())

    def _check_holding(self, side: Side, name: str) -> Callable[[], SkillAction[Any]]:
        def check() -> SkillAction[Any]:
            held = self.robot.hands[side].holding()
            if holds(held, name):
                return FinishedAction(f"hold {name}", value=name)
            what = "nothing" if held is None else repr(held)
            return FinishedAction(f"hold {name}", failure=f"the {side} hand closed on {what}, not {name!r}")

        return check

    def _check_spot_clear(self, there: GraspObject) -> SkillAction[Any]:
        try:
            self.motion.check_place(there)
        except MotionError as crowded:
            return FinishedAction(f"find room for {there.name}", failure=str(crowded))
        return FinishedAction(f"find room for {there.name}", value=there.name)

    def grasp(self, side: Side, item: GraspObject) -> SkillAction[Any]:
        """Open, reach the object (pre-grasp, straight approach), close until contact, and check it is held."""
        return SequenceAction(
            f"grasp {item.name} with the {side} hand",
            [
                self._hand_open(side),
                lambda: self.motion.reach(side, item),
                self._hand_close(side),
                self._check_holding(side, item.name),
            ],
        )

    def release(self, side: Side) -> SkillAction[Any]:
        """Open the hand (the backend lets go of what it held), then draw the hand back from the object."""
        return SequenceAction(
            f"release with the {side} hand", [self._hand_open(side), lambda: self.motion.retract(side)]
        )

    def place(self, side: Side, item: GraspObject, base_m: tuple[float, float, float]) -> SkillAction[Any]:
        """Put the held object down standing at `base_m`: from above, straight down, let go, draw back.

        A spot nearer another object than the motion's `place_gap_m` is refused, naming it. The hand goes where it
        would grasp the object standing there, raised by `PLACE_HEIGHT_M`, so the object
        (held as it was grasped) ends just above the table top and settles on it when released.
        """
        there = dataclasses.replace(item, base_m=base_m)
        return SequenceAction(
            f"place {item.name} with the {side} hand",
            [
                self._check_holding(side, item.name),
                lambda: self._check_spot_clear(there),
                lambda: self.motion.reach(side, there, approach=(0.0, 0.0, -1.0), lift_m=PLACE_HEIGHT_M),
                lambda: self.release(side),
            ],
        )

    def pick_up(self, side: Side, item: GraspObject) -> SkillAction[Any]:
        """Grasp, then lift: the object leaves the table in the hand."""
        return SequenceAction(
            f"pick up {item.name} with the {side} hand",
            [lambda: self.grasp(side, item), lambda: self.motion.lift(side)],
        )
