"""The nodes about the person and the held object, over a hand and a sensor the test sets: what each answers."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from py_trees.common import Status

from nicol.hardware.interfaces import HumanSensor, HumanState

Harness = Callable[..., Any]


class FakeHand:
    def __init__(self, held: str | None = None, pulled: bool = False) -> None:
        self.held = held
        self.pulled = pulled

    def holding(self) -> str | None:
        return self.held


class FakeSensor(HumanSensor):
    def __init__(self, face: list[float] | None = None, hands: dict[str, list[float]] | None = None) -> None:
        self.state = HumanState(
            0.0,
            None if face is None else np.array(face),
            {side: np.array(point) for side, point in (hands or {}).items()},
        )

    def sense(self) -> HumanState:
        return self.state


def _with_hand(harness: Any, hand: FakeHand) -> Any:
    harness.robot.hands = {"right": hand, "left": FakeHand()}
    return harness


def test_wait_for_take_runs_until_the_person_pulls(leaf_harness: Harness) -> None:
    hand = FakeHand("cup")
    harness = _with_hand(leaf_harness("wait_for_take", {"arm": "right"}), hand)
    assert harness.tick() is Status.RUNNING and harness.node.feedback_message == "waiting for the person to take it"
    hand.pulled = True
    assert harness.tick() is Status.SUCCESS


def test_wait_for_take_fails_at_once_when_nothing_is_held(leaf_harness: Harness) -> None:
    harness = _with_hand(leaf_harness("wait_for_take", {"arm": "right"}), FakeHand())
    assert harness.tick() is Status.FAILURE and harness.node.feedback_message == "the right hand holds nothing"


@pytest.mark.parametrize(
    ("held", "wanted", "status"),
    [
        ("cup", None, Status.SUCCESS),
        ("cup", "cup", Status.SUCCESS),
        ("cup", "grasp_object", Status.FAILURE),
        (None, None, Status.FAILURE),
    ],
)
def test_holding_answers_whether_the_hand_holds_the_object(
    leaf_harness: Harness, held: str | None, wanted: str | None, status: Status
) -> None:
    harness = _with_hand(leaf_harness("holding", {"arm": "right", "object": wanted}), FakeHand(held))
    assert harness.tick() is status
    assert harness.node.feedback_message == (f"holding {held}" if held else "holding nothing")


@pytest.mark.parametrize(
    ("hands", "status", "message"),
    [
        ({"right": [0.5, 0.0, 1.0]}, Status.SUCCESS, "nearest hand 0.00 m away"),
        ({"right": [0.9, 0.0, 1.0], "left": [0.5, 0.1, 1.0]}, Status.SUCCESS, "nearest hand 0.10 m away"),
        ({"right": [0.9, 0.0, 1.0]}, Status.FAILURE, "nearest hand 0.40 m away"),
        ({}, Status.FAILURE, "no hand in view"),
    ],
)
def test_person_hand_near_measures_to_the_nearest_hand(
    leaf_harness: Harness, hands: dict[str, list[float]], status: Status, message: str
) -> None:
    harness = leaf_harness("person_hand_near", {"point_m": [0.5, 0.0, 1.0], "radius_m": 0.15})
    harness.robot.human_sensor = FakeSensor(hands=hands)
    assert harness.tick() is status and harness.node.feedback_message == message


@pytest.mark.parametrize(("face", "status"), [([0.9, 0.0, 1.4], Status.SUCCESS), (None, Status.FAILURE)])
def test_person_seen_answers_whether_a_face_is_in_view(
    leaf_harness: Harness, face: list[float] | None, status: Status
) -> None:
    harness = leaf_harness("person_seen", {})
    harness.robot.human_sensor = FakeSensor(face=face)
    assert harness.tick() is status
