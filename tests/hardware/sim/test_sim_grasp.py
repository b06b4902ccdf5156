"""The grasp, tick by tick: close until contact, hold by the attach rule, lift, let go, slip, hand over."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from nicol.hardware.errors import SimulationError
from nicol.hardware.model.grasp_rotations import GRASP_ROTATION, PAPER_GRASP_ROTATION_RIGHT
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import HOME_ARM_RAD, Side, hand_joint_names
from nicol.hardware.model.table_plate import TABLE_TOP_Z_M
from nicol.hardware.sim.grasp import grasp_pose, solve_arm
from nicol.hardware.sim.hand import SimHand
from nicol.hardware.sim.robot import SimRobot
from nicol.hardware.world import grasp_object

from .conftest import approach_and_close, grasp_joints, run_until, small_config

ITEM = grasp_object()
REST_Z_M = TABLE_TOP_Z_M + ITEM.object_height_m / 2.0


@pytest.fixture(scope="module")
def kinematics() -> Kinematics:
    return Kinematics()


@pytest.fixture(scope="module")
def item_grasp_joints(kinematics: Kinematics) -> tuple[np.ndarray, np.ndarray]:
    return grasp_joints(kinematics, ITEM)


def kinds(robot: SimRobot) -> list[str]:
    return [event.kind for event in robot.world.events]


@pytest.fixture
def gripped(item_grasp_joints: tuple[np.ndarray, np.ndarray]) -> Iterator[SimRobot]:
    """The right hand approaches the grasp object, closes on it and holds it (still on the table)."""
    with SimRobot(small_config(objects=[ITEM])) as robot:
        assert approach_and_close(robot, *item_grasp_joints).succeeded
        yield robot


def lift(robot: SimRobot, kinematics: Kinematics, height_m: float) -> None:
    arm = robot.arms["right"]
    target = robot.world.frame_pose("r_tool0").matrix()
    target[2, 3] += height_m
    move = arm.move_to(solve_arm(kinematics, "right", target, arm.read_positions()))
    run_until(robot, lambda: move.done)
    assert move.succeeded
    robot.clock.advance(0.3)


def object_in_palm_m(robot: SimRobot) -> np.ndarray:
    palm = robot.world.frame_pose("r_palm")
    return palm.rotation.T @ (robot.world.object_pose(ITEM.name).position_m - palm.position_m)


def test_the_paper_rotation_turns_the_palm_up_and_the_grasp_rotation_sideways(kinematics: Kinematics) -> None:
    """Why the grasp uses its own rotation: with the paper's, the fingers curl toward the ceiling."""
    open_joints = dict.fromkeys(hand_joint_names("right"), 0.0)
    kinematics.set_joints(open_joints)
    straight = kinematics.relative_pose("r_tool0", "r_Mtip")[:3, 3]
    kinematics.set_joints({**open_joints, "r_jointM1": 0.6, "r_jointM2": 0.6})
    curl_in_tool = kinematics.relative_pose("r_tool0", "r_Mtip")[:3, 3] - straight
    curl_in_tool /= np.linalg.norm(curl_in_tool)
    assert (PAPER_GRASP_ROTATION_RIGHT @ curl_in_tool)[2] > 0.8  # up
    assert (GRASP_ROTATION["right"] @ curl_in_tool)[1] > 0.8  # sideways, toward the body's middle (+y)
    kinematics.set_joints(open_joints)
    finger = (
        kinematics.relative_pose("r_tool0", "r_Mtip")[:3, 3] - kinematics.relative_pose("r_tool0", "r_Mproximal")[:3, 3]
    )
    fingers_along = GRASP_ROTATION["right"] @ (finger / np.linalg.norm(finger))
    assert fingers_along[0] > 0.95  # pointing forward


def test_closing_on_the_object_touches_thumb_and_two_fingers_and_holds_it(gripped: SimRobot) -> None:
    hand = gripped.sim_hands["right"]
    assert hand.holding() == ITEM.name
    touching = hand.touching[ITEM.name]
    assert "thumb" in touching and len(touching - {"thumb"}) >= 2, touching
    (grasped,) = [event for event in gripped.world.events if event.kind == "grasped"]
    assert grasped.subject == ITEM.name and "thumb" in grasped.detail
    values = hand.read()
    assert np.all(values < np.pi - 0.1), "closing stopped at contact, short of fully closed"
    np.testing.assert_allclose(gripped.world.object_pose(ITEM.name).position_m[:2], ITEM.position_xy_m, atol=0.005)


def test_a_finger_resting_on_the_object_counts_though_the_contact_list_drops_it(
    item_grasp_joints: tuple[np.ndarray, np.ndarray], monkeypatch: pytest.MonkeyPatch
) -> None:
    """pybullet may stop listing a resting finger's contact while the others still close (nothing having moved):
    the thumb that stopped on the object, and is still that near, must count when the last finger stops."""
    real_touching = SimHand._touching
    thumb_seen: list[bool] = []

    def thumb_listed_once(self: SimHand) -> dict[str, set[str]]:
        touching = real_touching(self)
        for fingers in touching.values():
            if "thumb" in fingers:
                if thumb_seen:
                    fingers.discard("thumb")
                thumb_seen.append(True)
        return touching

    monkeypatch.setattr(SimHand, "_touching", thumb_listed_once)
    with SimRobot(small_config(objects=[ITEM])) as robot:
        assert approach_and_close(robot, *item_grasp_joints).succeeded
        assert len(thumb_seen) > 1, "the thumb stopped before the other fingers"
        assert robot.hands["right"].holding() == ITEM.name
        assert "thumb" in robot.sim_hands["right"].touching[ITEM.name]


def test_a_lifted_object_moves_with_the_hand(gripped: SimRobot, kinematics: Kinematics) -> None:
    in_palm = object_in_palm_m(gripped)
    lift(gripped, kinematics, 0.10)
    assert gripped.world.object_pose(ITEM.name).position_m[2] == pytest.approx(REST_Z_M + 0.10, abs=0.005)
    np.testing.assert_allclose(object_in_palm_m(gripped), in_palm, atol=0.003)
    assert gripped.hands["right"].holding() == ITEM.name
    assert "slipped" not in kinds(gripped) and "dropped" not in kinds(gripped)


def test_opening_lets_it_fall_and_land_on_the_table(gripped: SimRobot, kinematics: Kinematics) -> None:
    lift(gripped, kinematics, 0.10)
    gripped.hands["right"].open()
    assert gripped.hands["right"].holding() is None
    gripped.clock.advance(1.5)
    pose = gripped.world.object_pose(ITEM.name)
    assert pose.position_m[2] == pytest.approx(REST_Z_M, abs=0.005), "it stands on the table again"
    assert pose.rotation[2, 2] > np.cos(np.radians(15)), "it landed upright"
    assert kinds(gripped)[-2:] == ["released", "dropped"]


def test_pulled_harder_than_the_grip_it_slips_and_the_drop_is_detected(
    gripped: SimRobot, kinematics: Kinematics
) -> None:
    lift(gripped, kinematics, 0.10)
    hold_n = gripped.config.grasp.hold_force_n
    gripped.world.push_object(ITEM.name, (0.0, 0.0, -1.5 * hold_n))  # a tug down, harder than the grip
    hand = gripped.hands["right"]
    run_until(gripped, lambda: hand.holding() is None, timeout_s=0.5)
    gripped.world.push_object(ITEM.name, None)
    gripped.clock.advance(0.5)
    assert kinds(gripped)[-2:] == ["slipped", "dropped"]
    gripped.clock.advance(1.0)
    assert gripped.world.object_pose(ITEM.name).position_m[2] < REST_Z_M + 0.01


def test_a_pull_weaker_than_the_grip_is_felt_but_does_not_slip(gripped: SimRobot, kinematics: Kinematics) -> None:
    lift(gripped, kinematics, 0.05)
    grip = gripped.config.grasp
    gripped.world.push_object(ITEM.name, (grip.pull_detect_force_n * 2.0, 0.0, 0.0))
    gripped.clock.advance(0.3)
    hand = gripped.hands["right"]
    assert hand.pulled and hand.holding() == ITEM.name
    assert "pulled" in kinds(gripped) and "slipped" not in kinds(gripped)


def test_the_person_takes_the_object_from_the_hand(gripped: SimRobot, kinematics: Kinematics) -> None:
    person = gripped.person
    assert person is not None
    lift(gripped, kinematics, 0.10)
    person.move_hand(gripped.world.object_pose(ITEM.name).position_m, speed_m_s=1.0)
    run_until(gripped, person.hand_arrived)
    assert person.grab()
    person.pull(0.25)
    hand = gripped.hands["right"]
    run_until(gripped, lambda: hand.pulled, timeout_s=2.0)
    hand.open()
    run_until(gripped, person.hand_arrived)
    gripped.clock.advance(0.3)
    assert person.holding == ITEM.name and gripped.world.objects[ITEM.name].held_by == "person"
    assert float(np.linalg.norm(gripped.world.object_pose(ITEM.name).position_m - person.hand_position_m)) < 0.03
    assert kinds(gripped).index("released") < kinds(gripped).index("person_took")
    assert "dropped" not in kinds(gripped)


def test_closing_on_nothing_closes_fully_and_holds_nothing() -> None:
    with SimRobot(small_config(objects=[])) as robot:
        close = robot.hands["left"].close()
        run_until(robot, lambda: close.done)
        assert close.succeeded and robot.hands["left"].holding() is None
        np.testing.assert_allclose(robot.hands["left"].read()[1:], np.pi)


def test_the_arm_solver_reaches_the_grasp_pose_and_refuses_an_unreachable_one(kinematics: Kinematics) -> None:
    sides: tuple[tuple[Side, tuple[float, float]], ...] = (("right", (0.6, -0.3)), ("left", (0.5, 0.25)))
    for side, xy in sides:
        target = grasp_pose(kinematics, side, grasp_object(xy))
        seed = list(HOME_ARM_RAD[side])
        joints = solve_arm(kinematics, side, target, seed)
        kinematics.set_arm(side, joints.tolist())
        reached = kinematics.frame_pose(f"{side[0]}_tool0")
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < 5e-4
        lower, upper = kinematics.limits([f"{side[0]}_joint{index}" for index in range(1, 9)])
        assert np.all(joints >= lower) and np.all(joints <= upper)
    too_far = np.eye(4)
    too_far[:3, 3] = (2.0, -0.3, 1.0)
    with pytest.raises(SimulationError, match=r"right arm: no joints reach the pose \(left \d+\.\d mm"):
        solve_arm(kinematics, "right", too_far, np.zeros(8))
