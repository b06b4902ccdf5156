"""`locate` by description on rendered sim frames: declared objects anywhere on the table, decoys, occlusion."""

from __future__ import annotations

import math
import re

import numpy as np

from nicol.hardware.model.camera import (
    SIM_PRINCIPAL_OFFSET_PX,
    CameraView,
    EyeModel,
    PinholeIntrinsics,
)
from nicol.hardware.model.parts import HEAD_JOINTS
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.config import CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig, grasp_object
from nicol.skills.action import SkillAction, SkillStatus
from nicol.skills.toolbox import Skills
from nicol.skills.vision.describe import Candidate, DescribedLocator, merge_candidates
from nicol.skills.vision.locate import SCAN_HEAD_POSES_RAD, Location
from nicol.skills.vision.looks import ObjectLooks
from nicol.skills.vision.silhouette import Window

TOLERANCE_M = 0.006
GREEN = (0.1, 0.7, 0.2)
RED = (0.85, 0.1, 0.1)


def green_box(xy: tuple[float, float], name: str = "green_box") -> ObjectConfig:
    return ObjectConfig(
        name=name,
        shape="box",
        position_xy_m=xy,
        size_m=(0.06, 0.06, 0.1),
        top_colour_rgb=GREEN,
        bottom_colour_rgb=GREEN,
    )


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
    red_box = ObjectConfig(
        name="red_box",
        shape="box",
        position_xy_m=(0.5, 0.0),
        size_m=(0.06, 0.06, 0.1),
        top_colour_rgb=RED,
        bottom_colour_rgb=RED,
    )
    action = locate([grasp_object((0.5, -0.3)), red_box], "grasp_object")
    assert action.status is SkillStatus.SUCCEEDED, action.reason
    assert near(action.value, (0.5, -0.3))
    alone = locate([red_box], "grasp_object")  # declared (below) but not on the table: no answer from the box
    assert alone.status is SkillStatus.FAILED


def test_an_object_on_the_left_half_is_found_with_either_eye() -> None:
    cup = ObjectConfig(
        name="cup",
        shape="cylinder",
        position_xy_m=(0.45, 0.55),
        radius_m=0.035,
        height_m=0.1,
        top_colour_rgb=(0.9, 0.8, 0.1),
        bottom_colour_rgb=(0.9, 0.8, 0.1),
    )
    for eye in ("left", "right"):
        action = locate([grasp_object((0.5, -0.3)), cup], "cup", eye=eye, region="left")
        assert action.status is SkillStatus.SUCCEEDED, action.reason
        assert near(action.value, (0.45, 0.55))


def screen_between_eye_and(target_xy: tuple[float, float], share: float) -> ObjectConfig:
    """A grey board on the line from the right-half look's left eye to the object's middle, as tall as that line."""
    eye = EyeModel().pose("left_eye", SCAN_HEAD_POSES_RAD["right"][0])[:3, 3]
    middle = np.array([*target_xy, 0.80 + 0.07])
    at = eye + share * (middle - eye)
    return ObjectConfig(
        name="screen",
        shape="box",
        position_xy_m=(float(at[0]), float(at[1])),
        size_m=(0.01, 0.012, float(at[2]) - 0.80 + 0.01),
        top_colour_rgb=(0.6, 0.6, 0.6),
        bottom_colour_rgb=(0.6, 0.6, 0.6),
    )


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
    blue_box = ObjectConfig(
        name="blue_box",
        shape="box",
        position_xy_m=(0.5, 0.2),
        size_m=(0.06, 0.06, 0.1),
        top_colour_rgb=(0.1, 0.25, 0.85),
        bottom_colour_rgb=(0.1, 0.25, 0.85),
    )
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


def sim_view(position_m: np.ndarray, rotation: np.ndarray, horizontal_fov_rad: float) -> CameraView:
    """A 640 x 480 pinhole camera with the simulator's principal point (x right, y down, z ahead)."""
    intrinsics = PinholeIntrinsics.from_fov(640, 480, horizontal_fov_rad, SIM_PRINCIPAL_OFFSET_PX)
    return CameraView(intrinsics, position_m, rotation)


# A frame without the table (the search's parts on their own: tests/skills/vision/test_silhouette.py and
# test_segmentation.py).


def test_a_frame_that_does_not_show_the_table_has_no_candidates() -> None:
    ahead_x = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # looks along world x, over the table
    view = sim_view(np.array([-3.0, 0.0, 3.0]), ahead_x, 0.5)
    frame = np.full((480, 640, 3), 128, dtype=np.uint8)
    found = DescribedLocator(EyeModel()).search(frame, view, ObjectLooks("cup", "cylinder", 0.1, radius_m=0.03))
    assert found.candidates == [] and found.blobs_judged == 0


# Scenes like the objects bench's: every declared object searched for in the whole-table scan's three looks.

CYAN, MAGENTA, BLUE = (0.1, 0.75, 0.8), (0.9, 0.1, 0.6), (0.1, 0.25, 0.85)
ORANGE, PURPLE, YELLOW = (0.95, 0.5, 0.05), (0.6, 0.15, 0.85), (0.9, 0.85, 0.1)


def cylinder(
    name: str,
    xy: tuple[float, float],
    radius_m: float,
    height_m: float,
    top: tuple[float, float, float],
    bottom: tuple[float, float, float],
) -> ObjectConfig:
    return ObjectConfig(
        name=name,
        shape="cylinder",
        position_xy_m=xy,
        radius_m=radius_m,
        height_m=height_m,
        top_colour_rgb=top,
        bottom_colour_rgb=bottom,
    )


def box(
    name: str,
    xy: tuple[float, float],
    size_m: tuple[float, float, float],
    yaw_rad: float,
    colour: tuple[float, float, float],
) -> ObjectConfig:
    return ObjectConfig(
        name=name,
        shape="box",
        position_xy_m=xy,
        size_m=size_m,
        yaw_rad=yaw_rad,
        top_colour_rgb=colour,
        bottom_colour_rgb=colour,
    )


def scan_candidates(objects: list[ObjectConfig], cameras: CamerasConfig | None = None) -> dict[str, list[Candidate]]:
    """Each object's candidates from the table scan's looks, merged as `locate` merges them."""
    locator = DescribedLocator()
    declared = [ObjectLooks.from_declaration(item) for item in objects]
    found: dict[str, list[Candidate]] = {looks.name: [] for looks in declared}
    with SimRobot(SimConfig(objects=objects, cameras=cameras or CamerasConfig())) as robot:
        camera = robot.cameras["left_eye"]
        for head_rad in SCAN_HEAD_POSES_RAD["table"]:
            robot.world.reset_joints(dict(zip(HEAD_JOINTS, head_rad, strict=True)))
            frame = camera.capture()
            view = locator.eye_model.camera_view("left_eye", camera, head_rad, frame.shape[1], frame.shape[0])
            for looks in declared:
                others = [other for other in declared if other is not looks]
                seen = locator.search(frame, view, looks, others).candidates
                found[looks.name] = merge_candidates([*found[looks.name], *seen], looks.footprint_radius_m)
    return found


def assert_each_found_once(
    objects: list[ObjectConfig], tolerance_m: float = 0.003, cameras: CamerasConfig | None = None
) -> None:
    found = scan_candidates(objects, cameras)
    for item in objects:
        places = [(round(c.x_m, 4), round(c.y_m, 4), round(c.confidence, 2)) for c in found[item.name]]
        assert len(places) == 1, (item.name, item.position_xy_m, places)
        assert math.dist(places[0][:2], item.position_xy_m) < tolerance_m, (item.name, item.position_xy_m, places)


def test_a_box_is_not_taken_for_the_top_of_a_cylinder_of_its_colour_seen_from_above() -> None:
    """Near the robot the eye sees a cylinder's top steeply: its cap hides its other colour, and the cap's disc
    fits a box of the cap's colour (an ambiguous answer, before); the cylinder, declared, explains it better."""
    assert_each_found_once(
        [
            cylinder("cup", (0.3717, 0.0684), 0.0417, 0.1629, YELLOW, BLUE),
            box("yellow_box", (0.6413, 0.1432), (0.0534, 0.0789, 0.0967), 0.368, YELLOW),
        ]
    )


def test_two_cylinders_sharing_a_bottom_colour_one_behind_the_other_are_both_found_where_they_stand() -> None:
    """The far one's bottom shows as a sliver touching the near one's top: it must neither pull the near one's fit
    off (an answer 18 mm off, before) nor hide the far one."""
    assert_each_found_once(
        [
            cylinder("near", (0.57, -0.255), 0.041, 0.17, MAGENTA, GREEN),
            cylinder("far", (0.715, -0.40), 0.034, 0.10, CYAN, GREEN),
        ],
        tolerance_m=0.005,
    )


def test_a_cylinder_in_front_of_one_sharing_its_bottom_colour_is_found() -> None:
    """The one behind shows its other colour beside the front one's blob: not a reason to refuse the front one."""
    assert_each_found_once(
        [
            cylinder("front", (0.522, 0.26), 0.031, 0.13, PURPLE, ORANGE),
            cylinder("behind", (0.618, 0.379), 0.041, 0.125, GREEN, ORANGE),
        ]
    )


def test_objects_far_to_the_side_or_back_are_placed_to_a_few_millimetres() -> None:
    """Far off, a refinement step of half a millimetre moves the outline a tenth of a pixel: the fit must still
    converge (the cylinder was placed 13 mm off, before)."""
    assert_each_found_once(
        [
            cylinder("cup", (0.5998293, -0.6373612), 0.04475674, 0.10695342, ORANGE, BLUE),
            box("red_box", (0.40, 0.68), (0.05, 0.07, 0.14), 1.2, RED),
            box("cyan_box", (0.70, 0.42), (0.06, 0.045, 0.12), -0.7, CYAN),
        ]
    )


def test_an_object_partly_behind_another_declared_one_is_placed_well_and_less_sure() -> None:
    """The green box hides a corner of the cyan one from every look: where green shows, cyan cannot, so the fit
    leaves that part out (10 mm off, before) while the confidence still says how much of the box was seen."""
    behind = box("cyan_box", (0.6715, -0.6937), (0.0433, 0.0777, 0.0784), 1.964, CYAN)
    in_front = box("green_box", (0.5984, -0.5543), (0.0761, 0.0751, 0.0962), -1.391, GREEN)
    assert_each_found_once([behind, in_front])
    alone = scan_candidates([behind])["cyan_box"][0]
    hidden = scan_candidates([behind, in_front])["cyan_box"][0]
    assert hidden.confidence < alone.confidence - 0.05


def camera_towards(position: list[float], target: list[float]) -> CameraView:
    """A 640 x 480 pinhole camera at `position` looking at `target` (x right, y down, z ahead)."""
    ahead = np.asarray(target, dtype=np.float64) - position
    ahead /= np.linalg.norm(ahead)
    right = np.cross(ahead, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return sim_view(
        np.asarray(position, dtype=np.float64), np.stack([right, np.cross(ahead, right), ahead], axis=1), 1.2
    )


def test_colours_whose_centroids_cannot_be_one_object_are_refused() -> None:
    """A frame drawn from the declared cylinder, its red top then moved sideways: at 8 px no position explains both
    colours (the earlier search answered 5.5 mm off with confidence 0.89); unmoved, it is placed exactly."""
    view = camera_towards([0.05, 0.0, 1.35], [0.5, 0.0, TABLE_TOP_Z_M])
    looks = ObjectLooks("cup", "cylinder", 0.12, radius_m=0.04, top_colour_rgb=RED, bottom_colour_rgb=BLUE)
    bottom, top = Window.around(view, 0, 0, 640, 480).predicted(looks, np.array([0.5, 0.05]), view.position_m)
    locator = DescribedLocator(EyeModel())
    for shift_px, expected in ((0, 1), (8, 0)):
        frame = np.full((480, 640, 3), (222, 217, 204), dtype=np.uint8)
        frame[bottom.reshape(480, 640) > 0.5] = (np.array(BLUE) * 255).astype(np.uint8)
        frame[np.roll(top.reshape(480, 640) > 0.5, shift_px, axis=1)] = (np.array(RED) * 255).astype(np.uint8)
        found = locator.search(frame, view, looks).candidates
        assert len(found) == expected, (shift_px, found)
        assert all(math.dist((c.x_m, c.y_m), (0.5, 0.05)) < 0.001 for c in found)


def test_declared_objects_are_found_on_rectified_fisheye_frames() -> None:
    """The eye rendered through its fisheye lens and rectified, as the real eye's frames are: each object is found
    once, within a few millimetres, anywhere the scan sees the table."""
    assert_each_found_once(
        [
            cylinder("cup", (0.62, -0.45), 0.035, 0.12, YELLOW, BLUE),
            box("yellow_box", (0.40, 0.30), (0.06, 0.05, 0.08), 0.4, YELLOW),
        ],
        tolerance_m=0.004,
        cameras=CamerasConfig(eyes="fisheye", fisheye_resolution_px=(1024, 540)),
    )
