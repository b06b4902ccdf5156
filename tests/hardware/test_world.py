"""The world a scenario declares: objects checked against the table plate, the person's handover zones."""

from __future__ import annotations

from typing import get_args

import pytest
from pydantic import ValidationError

from nicol.hardware.model.table_plate import TABLE_X_RANGE_M, TABLE_Y_RANGE_M
from nicol.hardware.world import (
    HANDOVER_ZONE_CENTRES_M,
    PERSON_ACTIONS,
    ObjectConfig,
    PersonAction,
    PersonConfig,
    PersonStep,
    default_objects,
    grasp_object,
)


def test_each_hand_has_a_zone_on_its_own_side() -> None:
    person = PersonConfig()
    assert person.handover_zone_m("right") == HANDOVER_ZONE_CENTRES_M["right"]
    assert person.handover_zone_m("left") == HANDOVER_ZONE_CENTRES_M["left"]
    assert person.handover_zone_m("right")[1] < 0.0 < person.handover_zone_m("left")[1]


def test_a_zone_set_by_hand_serves_both_hands() -> None:
    person = PersonConfig(handover_zone_centre_m=(0.7, 0.0, 1.1))
    assert person.handover_zone_m("right") == person.handover_zone_m("left") == (0.7, 0.0, 1.1)


def test_an_object_must_stand_on_the_plate_the_model_gives() -> None:
    radius_m = 0.03
    inside = (TABLE_X_RANGE_M[1] - radius_m, TABLE_Y_RANGE_M[0] + radius_m)
    assert ObjectConfig(name="cup", shape="cylinder", position_xy_m=inside, radius_m=radius_m, height_m=0.1)
    with pytest.raises(ValidationError, match="off the table"):
        ObjectConfig(
            name="cup", shape="cylinder", position_xy_m=(inside[0] + 0.01, 0.0), radius_m=radius_m, height_m=0.1
        )
    with pytest.raises(ValidationError, match="off the table"):
        ObjectConfig(name="box", shape="box", position_xy_m=(0.5, TABLE_Y_RANGE_M[1]), size_m=(0.1, 0.1, 0.1))


def test_the_default_world_is_the_grasp_object_alone() -> None:
    assert default_objects() == [grasp_object()]
    assert default_objects() is not default_objects()  # each caller gets its own list


def test_a_person_stands_across_the_table() -> None:
    with pytest.raises(ValidationError, match="across the table"):
        PersonConfig(head_position_m=(TABLE_X_RANGE_M[1] - 0.5, 0.0, 1.4))


def test_a_script_step_refuses_a_parameter_its_action_does_not_use() -> None:
    with pytest.raises(ValidationError, match=r"grab does not use to_m \(it takes no parameters\)"):
        PersonStep(action="grab", to_m=(0.5, 0.0, 1.0))
    with pytest.raises(ValidationError, match=r"move_hand does not use distance_m \(it takes to_m, speed_m_s\)"):
        PersonStep(action="move_hand", to_m=(0.5, 0.0, 1.0), distance_m=0.1)
    with pytest.raises(ValidationError, match="move_head needs to_m"):
        PersonStep(action="move_head")
    assert PersonStep(action="pull", distance_m=0.1, speed_m_s=0.5).speed_m_s == 0.5


def test_a_script_step_listens_for_words() -> None:
    with pytest.raises(ValidationError, match="robot_says needs a word to listen for"):
        PersonStep(action="wait", robot_says=" ?! ")
    assert PersonStep(action="wait", robot_says="Take it!").robot_says == "Take it!"


def test_every_action_says_what_it_does_and_takes_only_step_parameters() -> None:
    assert set(PERSON_ACTIONS) == set(get_args(PersonAction))
    for info in PERSON_ACTIONS.values():
        assert info.what and set(info.parameters) <= set(PersonStep.model_fields)
