"""Arm motion skills on the simulator, tick by tick: reach, lift, retract, handover, pointing, and refusals."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError

from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import arm_joint_names
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.robot import SimRobot
from nicol.skills.action import SkillAction, SkillStatus
from nicol.skills.ik.chain import ArmChain
from nicol.skills.motion import GraspObject, MotionConfig, MotionError, MotionSkills, pose_matrix
from nicol.skills.paths import _Scene

SMALL_CAMERA = CameraConfig(width_px=160, height_px=120, horizontal_fov_rad=2.5, near_m=0.03)
TICK_S = 1.0 / 60.0
MAX_TICKS = 1500


@pytest.fixture
def robot() -> Iterator[SimRobot]:
    with SimRobot(SimConfig(cameras=CamerasConfig(left_eye=SMALL_CAMERA, right_eye=SMALL_CAMERA))) as sim_robot:
        yield sim_robot


def run(robot: SimRobot, action: SkillAction[Any]) -> int:
    """Tick until the action ends; the number of ticks it took."""
    for tick in range(MAX_TICKS):
        if action.poll() is not SkillStatus.RUNNING:
            return tick
        robot.clock.advance(TICK_S)
    raise AssertionError(f"{action} still running after {MAX_TICKS} ticks")


def tool_position(robot: SimRobot, side: str = "right") -> np.ndarray:
    chain = ArmChain("right" if side == "right" else "left")
    return chain.pose(robot.arms[chain.side].read_positions())[0]


def test_reach_a_pose_then_lift_and_retract(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(0))
    goal = pose_matrix((0.5, -0.3, 1.0), [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    action = motion.reach("right", goal)
    assert action.status is SkillStatus.RUNNING  # planned (inline), now moving
    ticks = run(robot, action)
    assert action.status is SkillStatus.SUCCEEDED, action.reason
    assert ticks > 10  # it really moved over time, not at once
    assert np.linalg.norm(tool_position(robot) - goal[:3, 3]) < 0.01
    before = tool_position(robot)
    lift = motion.lift("right", 0.08)
    run(robot, lift)
    assert lift.status is SkillStatus.SUCCEEDED, lift.reason
    np.testing.assert_allclose(tool_position(robot) - before, [0.0, 0.0, 0.08], atol=0.01)
    before = tool_position(robot)
    retract = motion.retract("right")
    run(robot, retract)
    assert retract.status is SkillStatus.SUCCEEDED, retract.reason
    moved = tool_position(robot) - before
    assert moved[1] == pytest.approx(-0.12, abs=0.015)  # back along the palm's normal (+y for the right grasp)


def test_planned_motion_respects_the_speed(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(0), config=MotionConfig(speed_rad_s=0.3))
    start = robot.arms["right"].read_positions()
    goal = pose_matrix((0.5, -0.3, 1.0), [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    joints = motion.planner.solve("right", goal, start, "goal")
    trajectory = motion.planner.trajectory("right", [start, joints])
    assert float(np.max(np.abs(joints - start))) / trajectory.duration_s == pytest.approx(0.3)


def test_point_at_aims_the_fingers(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(1))
    target = np.array([0.8, -0.5, 0.85])
    action = motion.point_at(target)
    run(robot, action)
    assert action.status is SkillStatus.SUCCEEDED, action.reason
    position, rotation = ArmChain("right").pose(robot.arms["right"].read_positions())
    fingers = -rotation[:, 1]
    to_target = (target - position) / np.linalg.norm(target - position)
    assert np.degrees(np.arccos(np.clip(fingers @ to_target, -1, 1))) < 15.0


def test_handover_pose_goes_toward_the_persons_hand(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(2))
    action = motion.move_to_handover_pose("right", person_hand_m=(0.9, -0.2, 1.1))
    run(robot, action)
    assert action.status is SkillStatus.SUCCEEDED, action.reason
    np.testing.assert_allclose(tool_position(robot), [0.75, -0.2, 1.1], atol=0.01)


def test_refusals_fail_with_a_reason_and_nothing_moves(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(0), config=MotionConfig(ik_budget_s=0.05))
    start = robot.arms["right"].read_positions()
    under = motion.reach("right", pose_matrix((0.5, -0.3, 0.7), np.eye(3)))
    assert under.status is SkillStatus.FAILED and "under the table" in under.reason
    far = motion.reach("right", pose_matrix((1.8, -1.5, 1.0), np.eye(3)))
    assert far.status is SkillStatus.FAILED and "no IK solution for the pre-grasp pose" in far.reason
    robot.clock.advance(0.2)
    np.testing.assert_allclose(robot.arms["right"].read_positions(), start, atol=1e-3)


def _hand_above_table(kinematics: Kinematics) -> bool:
    frames = ("r_palm", "r_tool0", "r_Itip", "r_Mtip", "r_Rtip", "r_Ltip", "r_Ttip")
    return all(kinematics.frame_pose(frame)[2, 3] > TABLE_TOP_Z_M + 0.05 for frame in frames)


def test_paths_through_the_table_or_the_body_are_refused(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(0))
    chain = ArmChain("right")
    kinematics = Kinematics()
    rng = np.random.default_rng(5)
    start = robot.arms["right"].read_positions()
    found_table = found_body = False
    for _ in range(400):
        joints = chain.random_joints(rng)
        low = chain.pose(joints)[0][2] < TABLE_TOP_Z_M - 0.05
        kinematics.set_joints(dict(zip(arm_joint_names("right"), joints, strict=True)))
        if low and not found_table:
            with pytest.raises(MotionError, match="table top"):
                motion.planner.trajectory("right", [start, joints], motion.planner.scene("right", {"grasp_object"}))
            found_table = True
        elif (
            not (low or found_body)
            and chain.pose(joints)[0][2] > TABLE_TOP_Z_M + 0.2
            and kinematics.self_collisions()
            and _hand_above_table(kinematics)
        ):
            with pytest.raises(MotionError, match="would collide"):
                motion.planner.check_segment("right", joints, joints, _Scene([], []), np.zeros(0))
            found_body = True
        if found_table and found_body:
            break
    assert found_table and found_body


def test_cancel_stops_the_arm(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(0))
    action = motion.reach("right", pose_matrix((0.5, -0.3, 1.0), [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    for _ in range(20):
        robot.clock.advance(TICK_S)
        action.poll()
    action.cancel("person too close")
    assert action.status is SkillStatus.CANCELLED
    held = robot.arms["right"].read_positions()
    for _ in range(30):
        robot.clock.advance(TICK_S)
    np.testing.assert_allclose(robot.arms["right"].read_positions(), held, atol=0.02)


def test_straight_line_waypoints_are_warm_started_and_on_the_line_at_the_strict_tolerance(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(0))
    assert motion.tolerance.position_m == 1e-5  # motion goals are precise unless configured otherwise
    chain = ArmChain("right")
    start = robot.arms["right"].read_positions()
    here = pose_matrix(*chain.pose(start))
    there = here.copy()
    there[:3, 3] += [0.0, 0.0, 0.06]
    waypoints = motion.planner.straight("right", start, here, there)
    assert len(waypoints) == motion.config.approach_waypoints
    previous = start
    for step, joints in enumerate(waypoints, start=1):
        position, rotation = chain.pose(joints)
        expected = here[:3, 3] + (there[:3, 3] - here[:3, 3]) * step / len(waypoints)
        assert np.linalg.norm(position - expected) <= 1e-5
        np.testing.assert_allclose(rotation, here[:3, :3], atol=1e-4)
        assert np.max(np.abs(joints - previous)) < 0.1  # each waypoint near the one before: continuous joints
        previous = joints


def test_the_clearance_near_the_target_is_checked_against_the_transit_one() -> None:
    assert MotionConfig().approach_clearance_m < MotionConfig().object_clearance_m
    with pytest.raises(ValidationError, match=r"approach_clearance_m .* must not exceed object_clearance_m"):
        MotionConfig(approach_clearance_m=0.02)
    with pytest.raises(ValidationError, match="approach_clearance_m"):
        MotionConfig(approach_clearance_m=-0.001)
    assert MotionConfig(object_clearance_m=0.004, approach_clearance_m=0.004).approach_clearance_m == 0.004


def test_a_grasp_rests_at_the_pre_grasp_pose_before_the_straight_approach(robot: SimRobot) -> None:
    motion = MotionSkills(robot, np.random.default_rng(0), config=MotionConfig(pre_grasp_settle_s=0.4))
    item = GraspObject("cup", (0.55, -0.15, TABLE_TOP_Z_M), 0.14, 0.03)
    plan, _ = motion._reach_plan("right", item, None, 0.0)
    trajectory = plan()
    waypoints = motion.config.approach_waypoints
    rest = len(trajectory.times_s) - waypoints - 1  # the knot that holds the pre-grasp pose
    np.testing.assert_allclose(trajectory.positions_rad[rest], trajectory.positions_rad[rest - 1])
    assert trajectory.times_s[rest] - trajectory.times_s[rest - 1] == pytest.approx(0.4)
