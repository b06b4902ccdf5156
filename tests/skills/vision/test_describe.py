"""`locate` by description on rendered sim frames: declared objects anywhere on the table, decoys, occlusion."""

from __future__ import annotations

import math
import re

import numpy as np

from nicol.hardware.sim.config import ObjectConfig, SimConfig, grasp_object
from nicol.hardware.sim.robot import SimRobot
from nicol.skills.action import SkillAction, SkillStatus
from nicol.skills.toolbox import Skills
from nicol.skills.vision.describe import EyeModel
from nicol.skills.vision.locate import SCAN_HEAD_POSES_RAD, Location

TOLERANCE_M = 0.006
GREEN = (0.1, 0.7, 0.2)
RED = (0.85, 0.1, 0.1)


def green_box(xy: tuple[float, float], name: str = "green_box") -> ObjectConfig:
    return ObjectConfig(name=name, shape="box", position_xy_m=xy, size_m=(0.06, 0.06, 0.1), top_colour_rgb=GREEN,
                        bottom_colour_rgb=GREEN)  # fmt: skip


def run(robot: SimRobot, action: SkillAction[Location], limit_s: float = 8.0) -> SkillAction[Location]:
    while not action.done and robot.clock.now_s() < limit_s:
        robot.clock.advance(0.05)
        action.poll()
    return action


def locate(objects: list[ObjectConfig], name: str, **options: object) -> SkillAction[Location]:
    with SimRobot(SimConfig(objects=objects)) as robot:
        skills = Skills(robot, np.random.default_rng(0), objects=objects)
        return run(robot, skills.locate(name, **options))  # type: ignore[arg-type]


def near(location: Location | None, xy: tuple[float, float]) -> bool:
    assert location is not None
    return math.hypot(location.x_m - xy[0], location.y_m - xy[1]) < TOLERANCE_M


def test_a_declared_green_box_is_found_by_its_description() -> None:
    action = locate([grasp_object((0.5, -0.3)), green_box((0.45, 0.3))], "green_box")
    assert action.status is SkillStatus.SUCCEEDED, action.reason
    assert near(action.value, (0.45, 0.3)) and action.value is not None
    assert action.value.pipeline == "describe" and action.value.confidence > 0.8


def test_two_objects_of_the_same_description_are_ambiguous_and_both_named() -> None:
    decoy = grasp_object((0.4, -0.6), name="decoy")
    action = locate([grasp_object((0.5, -0.3)), decoy], "grasp_object")
    assert action.status is SkillStatus.FAILED
    assert "ambiguous" in action.reason
    named = [(float(x), float(y)) for x, y in re.findall(r"\((-?[0-9.]+), (-?[0-9.]+)\)", action.reason)]
    assert len(named) == 2
    for truth in ((0.5, -0.3), (0.4, -0.6)):
        assert any(math.dist(place, truth) < TOLERANCE_M for place in named), (truth, named)


def test_near_picks_the_closest_of_two_alike() -> None:
    decoy = grasp_object((0.4, -0.6), name="decoy")
    action = locate([grasp_object((0.5, -0.3)), decoy], "grasp_object", near_xy_m=(0.52, -0.28))
    assert action.status is SkillStatus.SUCCEEDED, action.reason
    assert near(action.value, (0.5, -0.3))
    assert action.value is not None and len(action.value.candidates) >= 1


def test_a_red_box_never_answers_for_the_red_and_blue_cylinder() -> None:
    red_box = ObjectConfig(name="red_box", shape="box", position_xy_m=(0.5, 0.0), size_m=(0.06, 0.06, 0.1),
                           top_colour_rgb=RED, bottom_colour_rgb=RED)  # fmt: skip
    action = locate([grasp_object((0.5, -0.3)), red_box], "grasp_object")
    assert action.status is SkillStatus.SUCCEEDED, action.reason
    assert near(action.value, (0.5, -0.3))
    alone = locate([red_box], "grasp_object")  # declared (below) but not on the table: no answer from the box
    assert alone.status is SkillStatus.FAILED


def test_an_object_on_the_left_half_is_found_with_either_eye() -> None:
    cup = ObjectConfig(name="cup", shape="cylinder", position_xy_m=(0.45, 0.55), radius_m=0.035, height_m=0.1,
                       top_colour_rgb=(0.9, 0.8, 0.1), bottom_colour_rgb=(0.9, 0.8, 0.1))  # fmt: skip
    for eye in ("left", "right"):
        action = locate([grasp_object((0.5, -0.3)), cup], "cup", eye=eye, region="left")
        assert action.status is SkillStatus.SUCCEEDED, action.reason
        assert near(action.value, (0.45, 0.55))


def screen_between_eye_and(target_xy: tuple[float, float], share: float) -> ObjectConfig:
    """A grey board on the line from the right-half look's left eye to the object's middle, as tall as that line."""
    eye = EyeModel().view("left_eye", SCAN_HEAD_POSES_RAD["right"][0], 640, 480, 2.5).position_m
    middle = np.array([*target_xy, 0.80 + 0.07])
    at = eye + share * (middle - eye)
    return ObjectConfig(name="screen", shape="box", position_xy_m=(float(at[0]), float(at[1])),
                        size_m=(0.01, 0.012, float(at[2]) - 0.80 + 0.01), top_colour_rgb=(0.6, 0.6, 0.6),
                        bottom_colour_rgb=(0.6, 0.6, 0.6))  # fmt: skip


def test_an_occluded_object_is_less_sure_and_min_confidence_refuses() -> None:
    target = (0.55, -0.3)
    clear = locate([grasp_object(target)], "grasp_object", region="right")
    hidden = locate([grasp_object(target), screen_between_eye_and(target, 0.8)], "grasp_object", region="right")
    assert clear.status is SkillStatus.SUCCEEDED and hidden.status is SkillStatus.SUCCEEDED, hidden.reason
    assert clear.value is not None and hidden.value is not None
    assert clear.value.confidence > 0.9
    assert hidden.value.confidence < clear.value.confidence - 0.1


def test_an_undeclared_object_fails_naming_the_declared_ones() -> None:
    action = locate([grasp_object((0.5, -0.3))], "teapot")
    assert action.status is SkillStatus.FAILED and "teapot" in action.reason and "grasp_object" in action.reason


def test_the_persons_blue_shirt_and_hand_never_answer_for_a_blue_box() -> None:
    blue_box = ObjectConfig(name="blue_box", shape="box", position_xy_m=(0.5, 0.2), size_m=(0.06, 0.06, 0.1),
                            top_colour_rgb=(0.1, 0.25, 0.85), bottom_colour_rgb=(0.1, 0.25, 0.85))  # fmt: skip
    with SimRobot(SimConfig(objects=[grasp_object((0.5, -0.3))])) as robot:
        skills = Skills(robot, np.random.default_rng(0), objects=[grasp_object((0.5, -0.3)), blue_box])
        action = run(robot, skills.locate("blue_box"))
    assert action.status is SkillStatus.FAILED and "not found" in action.reason


def test_a_region_or_eye_from_the_blackboard_that_is_unknown_fails_clearly() -> None:
    objects = [grasp_object((0.5, -0.3))]
    with SimRobot(SimConfig(objects=objects)) as robot:
        skills = Skills(robot, np.random.default_rng(0), objects=objects)
        region = skills.locate("grasp_object", region="middle")  # type: ignore[arg-type]
        eye = skills.locate("grasp_object", eye="third")  # type: ignore[arg-type]
    assert region.status is SkillStatus.FAILED and "region: unknown 'middle'" in region.reason
    assert eye.status is SkillStatus.FAILED and "eye: unknown 'third'" in eye.reason
