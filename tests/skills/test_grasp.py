"""Pick-and-place of the paper's grasp object on the simulator, tick by tick, through the Hand interface."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from nicol.hardware.model.parts import Side
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig
from nicol.skills.action import SkillStatus
from nicol.skills.grasp import GraspSkills
from nicol.skills.motion import GraspObject, MotionSkills

from .conftest import CAMERAS, TICK_S, run

SMALL_CAMERA = CameraConfig(width_px=160, height_px=120, horizontal_fov_rad=2.5, near_m=0.03)


@pytest.fixture
def robot() -> Iterator[SimRobot]:
    with SimRobot(SimConfig(cameras=CamerasConfig(left_eye=SMALL_CAMERA, right_eye=SMALL_CAMERA))) as sim_robot:
        yield sim_robot


def seen_object(robot: SimRobot) -> GraspObject:
    """The grasp object as a skill is told of it: where it stands and its size (not the simulator's state)."""
    item = robot.config.objects[0]
    assert item.radius_m is not None and item.height_m is not None
    x, y = item.position_xy_m
    return GraspObject(item.name, (x, y, 0.80), item.height_m, item.radius_m)


def test_pick_up_hold_while_moving_and_place(robot: SimRobot) -> None:
    skills = GraspSkills(robot, MotionSkills(robot, np.random.default_rng(0)))
    item = seen_object(robot)
    resting_z = robot.world.object_pose(item.name).position_m[2]
    pick = skills.pick_up("right", item)
    run(robot, pick)
    assert pick.status is SkillStatus.SUCCEEDED, pick.reason
    assert robot.hands["right"].holding() == item.name
    assert robot.world.object_pose(item.name).position_m[2] > resting_z + 0.07  # off the table, in the hand
    offer = skills.motion.move_to_handover_pose("right")
    run(robot, offer)
    assert offer.status is SkillStatus.SUCCEEDED, offer.reason
    held_at = robot.world.object_pose(item.name).position_m
    assert robot.hands["right"].holding() == item.name
    assert np.linalg.norm(held_at[:2] - np.array(item.base_m[:2])) > 0.05  # carried away from where it stood
    place = skills.place("right", item, (0.45, -0.25, 0.80))
    run(robot, place)
    assert place.status is SkillStatus.SUCCEEDED, place.reason
    assert robot.hands["right"].holding() is None
    for _ in range(60):
        robot.clock.advance(TICK_S)
    placed = robot.world.object_pose(item.name)
    assert placed.position_m[2] == pytest.approx(resting_z, abs=0.01)  # standing on the table again
    assert placed.rotation[2, 2] > 0.95  # upright
    np.testing.assert_allclose(placed.position_m[:2], [0.45, -0.25], atol=0.02)


def test_grasp_closes_on_nothing_fails_with_the_reason(robot: SimRobot) -> None:
    skills = GraspSkills(robot, MotionSkills(robot, np.random.default_rng(0)))
    ghost = GraspObject("ghost", (0.55, -0.05, 0.80), 0.14, 0.03)  # nothing stands there, clear of grasp_object
    grasp = skills.grasp("right", ghost)
    run(robot, grasp)
    assert grasp.status is SkillStatus.FAILED
    assert "closed on nothing" in grasp.reason


def test_a_turned_box_is_grasped_across_two_parallel_faces() -> None:
    box = ObjectConfig(name="box", shape="box", position_xy_m=(0.55, -0.2), size_m=(0.05, 0.06, 0.12), yaw_rad=0.6)
    cameras = CamerasConfig(left_eye=SMALL_CAMERA, right_eye=SMALL_CAMERA)
    with SimRobot(SimConfig(objects=[box], cameras=cameras)) as sim:
        motion = MotionSkills(sim, np.random.default_rng(0))
        item = GraspObject.from_state(sim.object_states()["box"])
        assert item.shape == "box" and item.yaw_rad == pytest.approx(0.6, abs=1e-3)
        pick_up = GraspSkills(sim, motion).pick_up("right", item)
        run(sim, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        assert sim.hands["right"].holding() == "box"
        heading = motion._grasp_heading["right"][1]
        assert round(float(np.degrees(heading - 0.6)), 3) % 90.0 == pytest.approx(0.0, abs=1e-6)  # square to a face


LOW_OBJECTS = [
    ("right", ObjectConfig(name="mug", shape="cylinder", position_xy_m=(0.55, -0.35), radius_m=0.035, height_m=0.07)),
    ("left", ObjectConfig(name="mug", shape="cylinder", position_xy_m=(0.45, 0.3), radius_m=0.04, height_m=0.06)),
    ("right", ObjectConfig(name="tin", shape="box", position_xy_m=(0.6, -0.2), size_m=(0.07, 0.06, 0.06), yaw_rad=0.4)),
]


@pytest.mark.parametrize(("side", "config"), LOW_OBJECTS, ids=["mug right", "wide mug left", "low box right"])
def test_a_low_object_is_picked_up_from_above_and_stood_back(side: Side, config: ObjectConfig) -> None:
    """At mid-height of a 7 cm mug the side grasp's little finger would touch the table: the palm goes on top."""
    with SimRobot(SimConfig(objects=[config], cameras=CAMERAS)) as sim:
        motion = MotionSkills(sim, np.random.default_rng(0))
        grasping = GraspSkills(sim, motion)
        item = GraspObject.declared(config)
        resting_z = sim.world.object_pose(config.name).position_m[2]
        pick_up = grasping.pick_up(side, item)
        run(sim, pick_up)
        assert pick_up.status is SkillStatus.SUCCEEDED, pick_up.reason
        assert sim.hands[side].holding() == config.name
        assert sim.world.object_pose(config.name).position_m[2] > resting_z + 0.07  # lifted in the hand
        approach = motion.last_approach[side]
        assert approach.from_above and not approach.down_beside and approach.object == config.name
        place = grasping.place(side, item, item.base_m)
        run(sim, place)
        assert place.status is SkillStatus.SUCCEEDED, place.reason
        for _ in range(60):
            sim.clock.advance(TICK_S)
        placed = sim.object_states()[config.name]
        assert placed.upright and placed.on_table and sim.hands[side].holding() is None
