"""Incidents on the simulator: an object knocked off the table or over is reported once; held, placed or taken, not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nicol.hardware.interfaces import INCIDENT_KINDS, RobotEvent
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M, TABLE_X_RANGE_M
from nicol.hardware.sim.grasp import solve_arm
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import ObjectConfig, PersonConfig, grasp_object

from .conftest import approach_and_close, grasp_joints, run_until, small_config


def _robot(*objects: ObjectConfig, person: bool = False) -> SimRobot:
    return SimRobot(small_config(objects=list(objects), person=PersonConfig(enabled=person)))


def _incidents(robot: SimRobot) -> list[RobotEvent]:
    seen: list[RobotEvent] = []
    robot.subscribe(lambda event: seen.append(event) if event.kind in INCIDENT_KINDS else None)
    return seen


def _tilt(robot: SimRobot, name: str, angle_rad: float) -> None:
    """Stand an object leaning by `angle_rad` about the world x axis, resting on its lower edge (set-up only)."""
    world = robot.world
    sim_object = world.get_object(name)
    item = sim_object.config
    assert item.radius_m is not None
    x, y, _ = sim_object.position_m
    z = TABLE_TOP_Z_M + 0.5 * item.object_height_m * math.cos(angle_rad) + item.radius_m * math.sin(angle_rad)
    quaternion = (math.sin(angle_rad / 2.0), 0.0, 0.0, math.cos(angle_rad / 2.0))
    world.client.resetBasePositionAndOrientation(sim_object.body, [x, y, z + 1e-4], quaternion)


def test_an_object_pushed_off_the_table_is_reported_once_and_its_neighbour_not_at_all() -> None:
    near_edge = grasp_object((0.85, 0.5), name="cup")
    neighbour = grasp_object((0.55, 0.2), name="bottle")
    with _robot(near_edge, neighbour) as robot:
        incidents = _incidents(robot)
        robot.clock.advance(0.5)
        assert incidents == []  # standing still on the table is no incident
        robot.world.push_object("cup", (3.0, 0.0, 0.0))  # toward the far edge of the table
        robot.clock.advance(2.0)  # it keeps falling (and the force keeps pushing) long after it left
        states = robot.object_states()
    assert [(event.kind, event.subject) for event in incidents] == [("knocked_over", "cup"), ("off_table", "cup")]
    assert "beyond the table's edge" in incidents[1].detail
    assert states["cup"].position_m[0] > TABLE_X_RANGE_M[1] and not states["cup"].on_table
    assert states["bottle"].on_table and states["bottle"].upright and states["bottle"].held_by is None


def test_a_tipped_object_is_knocked_over_once_and_lies_on_the_table() -> None:
    block = ObjectConfig(name="block", shape="box", position_xy_m=(0.4, -0.5), size_m=(0.04, 0.06, 0.1), yaw_rad=0.5)
    with _robot(grasp_object((0.55, 0.2), name="bottle"), grasp_object((0.55, -0.3)), block) as robot:
        incidents = _incidents(robot)
        _tilt(robot, "bottle", math.radians(40.0))  # past its tipping point: it falls on its side
        robot.clock.advance(2.0)
        states = robot.object_states()
    tipped = [event for event in incidents if event.kind == "knocked_over"]
    assert len(tipped) == 1 and tipped[0].subject == "bottle" and "tipped over" in tipped[0].detail
    assert [event.kind for event in incidents] == ["knocked_over"]
    assert not states["bottle"].upright and states["bottle"].on_table  # lying on the table top
    assert states["grasp_object"].upright and states["grasp_object"].on_table
    assert states["block"].upright and states["block"].on_table  # a box stands on its base, turned or not


def test_a_slight_lean_or_nudge_is_no_incident_and_an_object_set_up_again_may_be_knocked_again() -> None:
    with _robot(grasp_object((0.55, 0.2), name="bottle")) as robot:
        incidents = _incidents(robot)
        _tilt(robot, "bottle", math.radians(8.0))  # settles back upright
        robot.clock.advance(1.0)
        assert incidents == [] and robot.object_states()["bottle"].upright
        robot.world.push_object("bottle", (0.0, 1.0, 0.0))
        robot.clock.advance(0.2)
        robot.world.push_object("bottle", None)
        robot.clock.advance(2.0)  # it tipped and rolled: still one knock
        assert [event.kind for event in incidents] == ["knocked_over"]
        robot.world.move_object("bottle", (0.55, -0.2))  # stood up again by the experimenter
        robot.clock.advance(0.5)
        robot.world.push_object("bottle", (0.0, -1.0, 0.0))
        robot.clock.advance(0.5)
    assert [event.kind for event in incidents] == ["knocked_over", "knocked_over"]


def test_the_person_taking_an_object_off_the_table_is_no_incident() -> None:
    with _robot(grasp_object((0.85, -0.3)), person=True) as robot:
        incidents = _incidents(robot)
        person = robot.person
        assert person is not None
        person.move_hand(robot.world.object_pose("grasp_object").position_m, speed_m_s=1.0)
        run_until(robot, person.hand_arrived)
        assert person.grab()
        person.move_hand((1.3, -0.3, 1.0), speed_m_s=1.0)  # off the table, toward themselves
        run_until(robot, person.hand_arrived)
        person.release()  # and it falls to the floor: theirs, not the robot's doing
        robot.clock.advance(1.0)
        assert robot.world.object_pose("grasp_object").position_m[0] > TABLE_X_RANGE_M[1]
    assert incidents == []


def test_an_object_held_lifted_and_put_back_is_no_incident_and_says_which_hand_holds_it() -> None:
    item = grasp_object()
    kinematics = Kinematics()
    with _robot(item) as robot:
        incidents = _incidents(robot)
        before, at = grasp_joints(kinematics, item)
        approach_and_close(robot, before, at)
        arm = robot.arms["right"]
        assert robot.hands["right"].holding() == item.name
        lifted = robot.world.frame_pose("r_tool0").matrix()
        lifted[2, 3] += 0.08
        lift = arm.move_to(solve_arm(kinematics, "right", lifted, arm.read_positions()))
        run_until(robot, lambda: lift.done)
        held = robot.object_states()[item.name]
        assert held.held_by == "right" and not held.on_table and held.upright
        lower = arm.move_to(at)
        run_until(robot, lambda: lower.done)
        robot.hands["right"].open()  # placed: it settles on the table
        robot.clock.advance(1.0)
        placed = robot.object_states()[item.name]
    assert placed.held_by is None and placed.on_table and placed.upright
    assert np.allclose(placed.position_m[:2], item.position_xy_m, atol=0.03)
    assert incidents == []


def test_object_states_needs_a_connected_robot() -> None:
    from nicol.hardware.errors import SimulationError

    with pytest.raises(SimulationError, match="not connected"):
        _robot(grasp_object()).object_states()
