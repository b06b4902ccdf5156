"""What a node receives when it starts: its parameters' values model, each `$key` read and of its value type.

A whole number from the blackboard arrives as an `int`, a point as a tuple of floats, an arm as `right` or `left`;
a key holding what the parameter cannot take still fails the node with the one line it always did.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from py_trees.common import Status

from nicol.behaviors.leaf import ContextNode, ParamsNode
from nicol.behaviors.registry import default_registry
from nicol.behaviors.skill_leaves import ObjectValues, SayParams, ShowExpressionValues
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M

Harness = Callable[..., Any]


def test_a_whole_number_from_the_blackboard_reaches_the_leaf_as_an_int(leaf_harness: Harness) -> None:
    harness = leaf_harness(
        "show_expression", {"expression": "happiness", "morph_steps": "$steps"}, blackboard={"steps": np.int64(5)}
    )
    assert harness.tick() is Status.RUNNING
    ((path, (expression, steps)),) = harness.calls
    assert (path, expression, steps, type(steps)) == ("social.show_expression", "happiness", 5, int)
    assert harness.node.values == ShowExpressionValues(expression="happiness", morph_steps=5)


def test_a_point_from_the_blackboard_reaches_the_leaf_as_a_tuple_of_floats(leaf_harness: Harness) -> None:
    spot = np.array([0.5, -0.3])  # what a skill writes: an array, not the list a file holds
    harness = leaf_harness("grasp", {"arm": "auto", "at": "$spot"}, blackboard={"spot": spot})
    harness.answers["motion.arm_for"] = "left"
    harness.tick()
    values = harness.node.values
    assert isinstance(values, ObjectValues)
    assert values.at == (0.5, -0.3) and all(type(item) is float for item in values.at)
    grasp = next(args for path, args in harness.calls if path == "grasping.grasp")
    assert grasp[0] == "left" and grasp[1].base_m == (0.5, -0.3, TABLE_TOP_Z_M)


def test_the_arm_an_auto_leaf_chose_is_its_own_value_and_the_start_record_keeps_auto(leaf_harness: Harness) -> None:
    harness = leaf_harness("pick_up", {"arm": "auto", "at": [0.5, -0.3], "arm_output": "used"})
    harness.answers["motion.arm_for"] = "left"
    harness.tick()
    (start,) = harness.events.of_kind("leaf_start")
    assert start.fields["params"] == {
        "arm": "auto",
        "arm_output": "used",
        "object": "grasp_object",
        "at": [0.5, -0.3],
        "height_m": None,  # not written: the declaration's (here the paper's object) is planned with
        "radius_m": None,
    }
    assert list(start.fields["params"]) == ["arm", "arm_output", "object", "at", "height_m", "radius_m"]
    assert start.fields["planned_for"] == {
        "name": "grasp_object",
        "shape": "cylinder",
        "height_m": 0.14,
        "radius_m": 0.03,
        "at": [0.5, -0.3],
        "grasp": "from the side",
    }
    assert (harness.node.values.arm, harness.node.arm_used, harness.blackboard.get("used")) == ("auto", "left", "left")
    (cue,) = harness.events.of_kind("cue")
    assert cue.fields["arm"] == "left"


@pytest.mark.parametrize(
    ("node", "params", "held", "expected"),
    [
        (
            "show_expression",
            {"expression": "happiness", "morph_steps": "$d"},
            2.5,
            "show_expression: morph_steps is $d, which holds 2.5: Input should be a valid integer; "
            "expected a whole number 1..100",
        ),
        (
            "grasp",
            {"at": "$d"},
            [0.5, "x"],
            "grasp: at is $d, which holds [0.5, x]: [1]: Input should be a valid number; "
            "expected a table point [x, y] [m]",
        ),
        (
            "lift",
            {"height_m": "$d"},
            True,
            "lift: height_m is $d, which holds true: Input should be a valid number; expected a height 0..0.4 m",
        ),
    ],
)
def test_a_key_of_the_wrong_type_fails_the_leaf_with_its_one_line_and_starts_nothing(
    leaf_harness: Harness, node: str, params: dict[str, Any], held: Any, expected: str
) -> None:
    harness = leaf_harness(node, params, blackboard={"d": held})
    assert harness.tick() is Status.FAILURE
    assert harness.node.feedback_message == expected
    assert harness.node.values is None and not harness.calls
    (start,) = harness.events.of_kind("leaf_start")
    assert start.fields["params"][next(iter(params.keys() - {"expression"}))] == "$d"  # as written: nothing read


def test_every_node_that_reads_parameters_has_a_values_model_of_the_same_fields() -> None:
    registry = default_registry()
    for spec in (registry.get(name) for name in registry.names()):
        node = spec.node
        if isinstance(node, type) and issubclass(node, ContextNode):
            values = node._values_model
            assert values is not None, spec.name
            assert list(values.model_fields) == [name for name in spec.params.model_fields if name != "name"], spec.name


def test_a_values_model_that_does_not_match_its_parameters_is_refused_when_the_class_is_made() -> None:
    with pytest.raises(TypeError, match=r"ShowExpressionValues has the fields \['expression', 'morph_steps'\]"):

        class Mismatched(ParamsNode[SayParams, ShowExpressionValues]):
            """Says something with the values of an expression."""
