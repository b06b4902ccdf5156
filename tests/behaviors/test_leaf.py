"""Each leaf kind over scripted skills: `initialise` starts one skill call, `update` polls it, `terminate` cancels.

A leaf's start and end, and the cue it makes, go to the run's record; a refused or failed skill is a FAILURE with
one line, never a traceback.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from py_trees.common import Status

from nicol.behaviors.skill_leaves import TargetError, gaze_target
from nicol.behaviors.timing import Wait, WaitParams
from nicol.config.errors import NicolError
from nicol.skills.motion import GraspObject

Harness = Callable[..., Any]
AT = [0.5, -0.3]
POINT = [0.5, 0.0, 1.0]

# node, parameters, the skill it calls, the arguments it passes (checked), the cue it records (None: no cue)
LEAVES: list[tuple[str, dict[str, Any], str, Callable[[tuple[Any, ...]], bool], dict[str, Any] | None]] = [
    ("say", {"text": "Hello"}, "social.say", lambda args: args == ("Hello",), {"cue": "utterance", "text": "Hello"}),
    (
        "look_at",
        {"target": POINT},
        "social.look_at",
        lambda args: np.allclose(args[0], POINT),
        {"cue": "gaze", "target": "[0.5, 0.0, 1.0]"},
    ),
    (
        "follow",
        {"target": POINT},
        "social.follow",
        lambda args: np.allclose(args[0], POINT),
        {"cue": "gaze", "target": "[0.5, 0.0, 1.0]", "follow": True},
    ),
    (
        "show_expression",
        {"expression": "happiness", "morph_steps": 3},
        "social.show_expression",
        lambda args: args == ("happiness", 3),
        {"cue": "expression", "expression": "happiness"},
    ),
    (
        "reach",
        {"at": AT},
        "motion.reach",
        lambda args: args[0] == "right" and isinstance(args[1], GraspObject),
        {"cue": "motion", "motion": "reach", "arm": "right", "object": "grasp_object"},
    ),
    ("can_reach", {"arm": "left", "at": AT}, "motion.check_reach", lambda args: args[0] == "left", None),
    (
        "grasp",
        {"at": AT},
        "grasping.grasp",
        lambda args: args[1].base_m[:2] == (0.5, -0.3),
        {"cue": "motion", "motion": "grasp", "arm": "right", "object": "grasp_object"},
    ),
    (
        "pick_up",
        {"at": AT},
        "grasping.pick_up",
        lambda args: args[0] == "right",
        {"cue": "motion", "motion": "pick_up", "arm": "right", "object": "grasp_object"},
    ),
    (
        "place",
        {"at": AT, "to": [0.4, -0.2]},
        "grasping.place",
        lambda args: args[2][:2] == (0.4, -0.2),
        {"cue": "motion", "motion": "place", "arm": "right", "object": "grasp_object"},
    ),
    ("release", {"arm": "left"}, "grasping.release", lambda args: args == ("left",), None),
    ("retract", {"arm": "left"}, "motion.retract", lambda args: args == ("left",), None),
    ("park", {}, "motion.park", lambda args: args == ("right",), None),
    ("lift", {"height_m": 0.2}, "motion.lift", lambda args: args == ("right", 0.2), None),
    (
        "point_at",
        {"target": POINT, "arm": "left"},
        "motion.point_at",
        lambda args: np.allclose(args[0], POINT) and args[1] == "left",
        {"cue": "motion", "motion": "point", "target": "[0.5, 0.0, 1.0]"},
    ),
]
IDS = [leaf[0] for leaf in LEAVES]


def _only_call(harness: Any) -> tuple[str, tuple[Any, ...]]:
    started = [(path, args) for path, args in harness.calls if path not in harness.answers]
    assert len(started) == 1, harness.calls
    return started[0]


@pytest.mark.parametrize(("node", "params", "skill", "passes", "cue"), LEAVES, ids=IDS)
def test_a_leaf_starts_its_skill_once_polls_it_and_records_start_cue_and_end(
    leaf_harness: Harness, node: str, params: dict[str, Any], skill: str, passes: Any, cue: dict[str, Any] | None
) -> None:
    harness = leaf_harness(node, params)
    assert harness.tick() is Status.RUNNING
    path, args = _only_call(harness)
    assert path == skill and passes(args), (path, args)
    assert harness.tick() is Status.SUCCESS
    assert len(harness.actions) == 1 and harness.actions[0].polls == 2  # polled once a tick, never started again
    kinds = [kind for kind in harness.kinds() if kind != "cue_started"]  # started: when the robot reports it
    assert kinds == (["leaf_start", "cue", "cue_ended", "leaf_end"] if cue else ["leaf_start", "leaf_end"])
    if cue is not None:
        (recorded,) = harness.events.of_kind("cue")
        expected = {"node": node, **cue}  # the record may carry more (when, where from): these must be there
        assert {key: recorded.fields.get(key) for key in expected} == expected
    (end,) = harness.events.of_kind("leaf_end")
    assert end.fields["status"] == "succeeded"


@pytest.mark.parametrize(("node", "params", "skill", "passes", "cue"), LEAVES, ids=IDS)
def test_an_interrupted_leaf_cancels_its_running_skill(
    leaf_harness: Harness, node: str, params: dict[str, Any], skill: str, passes: Any, cue: dict[str, Any] | None
) -> None:
    harness = leaf_harness(node, params)
    harness.action_ticks = 100
    assert harness.tick() is Status.RUNNING
    harness.node.stop(Status.INVALID)
    (action,) = harness.actions
    assert action.cancelled and action.reason == "interrupted by the tree"
    (end,) = harness.events.of_kind("leaf_end")
    assert (end.fields["status"], end.fields["reason"]) == ("cancelled", "interrupted by the tree")


def test_a_finished_leaf_is_not_cancelled_when_the_tree_stops_it(leaf_harness: Harness) -> None:
    harness = leaf_harness("say", {"text": "Hi"})
    harness.tick()
    assert harness.tick() is Status.SUCCESS
    harness.node.stop(Status.INVALID)
    assert not harness.actions[0].cancelled and len(harness.events.of_kind("leaf_end")) == 1


def test_a_failed_skill_fails_the_leaf_with_its_reason_on_one_line(leaf_harness: Harness) -> None:
    harness = leaf_harness("lift", {"height_m": 0.1})
    harness.failure = "no joint solution\n  for the lifted pose"
    harness.tick()
    assert harness.tick() is Status.FAILURE
    assert harness.node.feedback_message == "no joint solution for the lifted pose"


def test_a_refused_start_fails_the_leaf_and_makes_no_cue(leaf_harness: Harness) -> None:
    harness = leaf_harness("say", {"text": "Hi"})

    def refuse(path: str) -> Any:
        raise NicolError("the speaker is\nmuted")

    harness.skills.social.say  # noqa: B018 - the recorder hands its scripted answer to children made from now on
    harness.skills.next_action = refuse
    assert harness.tick() is Status.FAILURE
    assert harness.node.feedback_message == "the speaker is muted"
    assert harness.kinds() == ["leaf_start", "leaf_end"]


def test_a_target_that_is_no_point_fails_at_start(leaf_harness: Harness) -> None:
    harness = leaf_harness("look_at", {"target": "$where"}, blackboard={"where": [1.0, 2.0]})
    harness.blackboard.set("where", "nowhere")
    assert harness.tick() is Status.FAILURE
    assert "which holds 'nowhere'" in harness.node.feedback_message
    assert not harness.calls


def test_arm_auto_asks_the_motion_skill_and_writes_the_arm_it_chose(leaf_harness: Harness) -> None:
    harness = leaf_harness("grasp", {"arm": "auto", "at": AT, "arm_output": "used"})
    harness.answers["motion.arm_for"] = "left"
    harness.tick()
    path, args = _only_call(harness)
    assert (path, args[0], harness.blackboard.get("used")) == ("grasping.grasp", "left", "left")
    (cue,) = harness.events.of_kind("cue")
    assert cue.fields["arm"] == "left"


def test_the_handover_writes_where_the_hand_ended_up(leaf_harness: Harness) -> None:
    harness = leaf_harness("move_to_handover_pose", {"toward_person": False, "output": "there"})

    class Arm:
        def read_positions(self) -> Any:
            return np.zeros(8)

    class Chain:
        def pose(self, joints: Any) -> tuple[Any, Any]:
            return np.array([0.61234, -0.2, 1.1]), None

    harness.robot.arms = {"right": Arm()}
    harness.attributes["motion.chains"] = {"right": Chain()}
    harness.tick()
    assert _only_call(harness) == ("motion.move_to_handover_pose", ("right", None))
    assert harness.tick() is Status.SUCCESS
    assert harness.blackboard.get("there") == [0.6123, -0.2, 1.1]


def test_an_unknown_gaze_name_from_a_key_is_a_target_error() -> None:
    with pytest.raises(TargetError, match="unknown 'the_moon'"):
        gaze_target(object(), "the_moon")  # type: ignore[arg-type]


def test_a_node_ticked_before_setup_says_so() -> None:
    node = Wait("lonely", WaitParams(duration_s=1.0))
    with pytest.raises(RuntimeError, match="lonely: the tree was ticked before setup"):
        _ = node.context
    with pytest.raises(TypeError, match="setup\\(\\) needs context=ScenarioContext"):
        node.setup(context="not a context")
