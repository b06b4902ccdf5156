"""The simulator as the emulators' plant: the real drivers' bytes move pybullet's NICOL, the servos report what it
measured, the fingers grip what the sim's attach rule holds, and the eyes' fisheye frames arrive through the real
camera driver, which rectifies them."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import cv2
import numpy as np
import pybullet
import pytest

from nicol.hardware.arrays import UInt8Array
from nicol.hardware.commands import CommandHandle
from nicol.hardware.emulated.plant import SimPlant, build_plant_robot
from nicol.hardware.emulated.robot import EmulatedRobot
from nicol.hardware.interfaces import UNKNOWN_HELD_OBJECT, RobotEvent
from nicol.hardware.model.camera import EyeModel
from nicol.hardware.model.kinematics import Kinematics
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, HOME_ARM_RAD, arm_joint_names
from nicol.hardware.real.camera import CameraError, OpenCvCamera
from nicol.hardware.real.config import CameraDeviceConfig
from nicol.hardware.sim.config import CameraConfig, CamerasConfig, SimConfig
from nicol.hardware.sim.grasp import grasp_pose, solve_arm
from nicol.hardware.sim.parts import SimCamera
from nicol.hardware.world import ObjectConfig, PersonConfig, grasp_object

PERIOD_S = 0.05
ITEM = grasp_object()
SMALL_EYE = CameraConfig(width_px=160, height_px=120, horizontal_fov_rad=1.2, near_m=0.03)
SMALL_FISHEYE_PX = (512, 270)  # the sim lens scaled to half the default fisheye frame: quicker renders
GREEN_RGB = (0.1, 0.7, 0.2)
GREEN_AHEAD = ObjectConfig(  # in the middle of the left eye's view at the start
    name="green_cylinder",
    shape="cylinder",
    position_xy_m=(0.6, 0.05),
    radius_m=0.04,
    height_m=0.14,
    top_colour_rgb=GREEN_RGB,
    bottom_colour_rgb=GREEN_RGB,
)


def _sim_config() -> SimConfig:
    return SimConfig(
        objects=[ITEM],
        person=PersonConfig(enabled=False),
        cameras=CamerasConfig(left_eye=SMALL_EYE, right_eye=SMALL_EYE, fisheye_resolution_px=SMALL_FISHEYE_PX),
    )


@pytest.fixture
def robot() -> Iterator[EmulatedRobot]:
    with build_plant_robot(sim_config=_sim_config()) as connected:
        yield connected


@pytest.fixture
def events(robot: EmulatedRobot) -> list[RobotEvent]:
    published: list[RobotEvent] = []
    robot.subscribe(published.append)
    return published


def _plant(robot: EmulatedRobot) -> SimPlant:
    assert isinstance(robot.plant, SimPlant)
    return robot.plant


def _run(robot: EmulatedRobot, handle: CommandHandle[object], timeout_s: float = 8.0) -> None:
    _run_until(robot, lambda: handle.done, timeout_s)
    assert handle.succeeded, handle.error


def _run_until(robot: EmulatedRobot, done: Callable[[], bool], timeout_s: float = 8.0) -> None:
    deadline = robot.clock.now_s() + timeout_s
    while not done() and robot.clock.now_s() < deadline:
        robot.clock.advance(PERIOD_S)
    assert done(), f"not done within {timeout_s} s"


def _sim_joints(plant: SimPlant, names: list[str]) -> np.ndarray:
    refs = [plant.world.bodies.joint(name) for name in names]
    return np.array(
        [pybullet.getJointState(ref.body, ref.index, physicsClientId=plant.world.client_id)[0] for ref in refs]
    )


def test_the_drivers_goals_move_the_sim_joints_and_the_servos_report_the_sim(robot: EmulatedRobot) -> None:
    plant = _plant(robot)
    names = arm_joint_names("right")
    goal = np.array(HOME_ARM_RAD["right"]) + np.array([0.3, -0.2, 0.0, 0.25, 0.0, 0.0, 0.0, 0.0])
    _run(robot, robot.arms["right"].move_to(goal))
    robot.clock.advance(0.5)
    sim = _sim_joints(plant, names)
    assert np.allclose(sim, goal, atol=0.02)  # the sim's joints went where the driver sent its servos
    read = robot.arms["right"].read_positions()
    servo = robot.nicol.servo("r_joint1")
    assert np.allclose(read, sim, atol=2 * servo.table.rad_per_tick)  # the driver reads what pybullet measured
    assert robot.nicol.servo("r_joint4").goal_writes()  # moved by the bytes the driver wrote
    assert robot.clock.now_s() == pytest.approx(plant.world.time_s, abs=plant.config.timestep_s)


def test_a_joint_moved_in_the_sim_is_read_by_the_driver_where_the_sim_has_it(
    robot: EmulatedRobot, events: list[RobotEvent]
) -> None:
    plant = _plant(robot)
    servo = robot.nicol.servo("r_joint4")
    servo.overload()  # the servo drops torque: nothing holds the joint but the sim's physics
    ref = plant.world.bodies.joint("r_joint4")
    robot.clock.advance(PERIOD_S)
    plant.world.client.resetJointState(ref.body, ref.index, 0.7)
    robot.clock.advance(PERIOD_S)
    measured = pybullet.getJointState(ref.body, ref.index, physicsClientId=plant.world.client_id)[0]
    assert servo.position_rad == pytest.approx(measured, abs=servo.table.rad_per_tick)
    faults = [event for event in events if event.kind == "part_fault"]
    assert faults and faults[0].subject == "r_joint4"  # the fault injection still reaches the drivers


def _grasp(robot: EmulatedRobot) -> None:
    """The right arm goes to the grasp pose on the object (through a pose 6 cm back) and the hand closes."""
    kinematics = Kinematics()
    home = list(HOME_ARM_RAD["right"])
    before = solve_arm(kinematics, "right", grasp_pose(kinematics, "right", ITEM, back_off_m=0.06), home)
    at = solve_arm(kinematics, "right", grasp_pose(kinematics, "right", ITEM), before)
    arm = robot.arms["right"]
    _run(robot, arm.move_to(before))
    _run(robot, arm.move_to(at))
    _run(robot, robot.hands["right"].close())


def test_the_hand_grips_what_the_sim_holds_by_the_current_its_fingers_feel(
    robot: EmulatedRobot, events: list[RobotEvent]
) -> None:
    plant = _plant(robot)
    hand = robot.hands["right"]
    _grasp(robot)
    assert hand.holding() == UNKNOWN_HELD_OBJECT  # the real driver: gripping at the grip current
    assert [event.kind for event in events].count("grasped") == 1  # the driver's, not also the plant's
    sim_object = plant.world.objects[ITEM.name]
    assert sim_object.held_by == "right"  # the sim's attach rule holds it
    assert plant.hands["right"].values[2] < 2.0  # the index stopped on the cup, far from closed (pi)
    currents = robot.real_hands["right"].read_currents_ma()
    assert np.count_nonzero(currents >= robot.config.hands["right"].grip_current_ma) >= 2
    z_before = plant.world.object_pose(ITEM.name).position_m[2]
    arm = robot.arms["right"]
    above = plant.world.frame_pose("r_tool0").matrix()
    above[2, 3] += 0.08
    _run(robot, arm.move_to(solve_arm(Kinematics(), "right", above, arm.read_positions())))
    assert plant.world.object_pose(ITEM.name).position_m[2] > z_before + 0.06  # carried up with the hand
    _run(robot, hand.open())
    assert sim_object.held_by is None and hand.holding() is None


def test_the_same_commands_give_the_same_run() -> None:
    def run() -> tuple[list[float], list[float]]:
        with build_plant_robot(sim_config=_sim_config()) as robot:
            _grasp(robot)
            plant = _plant(robot)
            return robot.arms["right"].read_positions().tolist(), plant.world.object_pose(ITEM.name).position_m.tolist()

    assert run() == run()


def test_the_eyes_arrive_through_the_real_camera_driver(robot: EmulatedRobot) -> None:
    plant = _plant(robot)
    eye = robot.cameras["left_eye"]
    assert isinstance(eye, OpenCvCamera) and eye.config.device == "sim:left_eye"
    frame = eye.capture()
    assert frame.shape == (SMALL_EYE.height_px, SMALL_EYE.width_px, 3)
    assert np.array_equal(frame, plant.eyes["left_eye"].capture())  # RGB again after the driver's BGR conversion
    missing = OpenCvCamera("nose", CameraDeviceConfig(device="sim:nose"), open_source=plant.open_camera)
    with pytest.raises(CameraError, match="camera nose: cannot open device 'sim:nose'"):
        missing.open()
    robot.disconnect()
    with pytest.raises(CameraError, match="is not open"):
        eye.capture()


def _green(frame: UInt8Array) -> np.ndarray:
    """Where the green cylinder is in an RGB frame (its hue, saturated; not the grey table or the white sky)."""
    hsv = cv2.cvtColor(frame, cv2.COLOR_RGB2HSV)
    return np.asarray((hsv[..., 0] > 45) & (hsv[..., 0] < 80) & (hsv[..., 1] > 100))


def test_the_eyes_fisheye_frames_are_rectified_by_the_driver_to_the_sims_pinhole_view() -> None:
    """The driver's camera has the sim eye's lens and pose; what it rectifies matches a pinhole render of that view."""
    view = CameraConfig(width_px=320, height_px=240, horizontal_fov_rad=1.2, near_m=0.03)
    config = SimConfig(
        objects=[GREEN_AHEAD],
        person=PersonConfig(enabled=False),
        cameras=CamerasConfig(left_eye=view, right_eye=view),
    )
    with build_plant_robot(sim_config=config) as robot:
        plant = _plant(robot)
        eye = robot.cameras["left_eye"]
        assert isinstance(eye, OpenCvCamera)
        model = eye.camera_model
        assert model.lens is not None and model.lens == plant.eye_models["left_eye"].lens  # the sim's exact lens
        assert model.resolution_px == config.cameras.fisheye_resolution_px == (1024, 540)
        assert model.pose_on_head == EyeModel().model_pose_on_head("left_eye")  # where the sim's eye sits
        ok, fisheye = plant.open_camera("sim:left_eye").read()
        assert ok and fisheye.shape == (540, 1024, 3)
        assert not fisheye[0, 0].any() and not fisheye[-1, -1].any()  # the corners lie outside the lens's circle
        rectified = eye.capture()
        pinhole = SimCamera(plant.world, "pinhole", view, link=EYE_CAMERA_FRAMES["left_eye"]).capture()
    assert rectified.shape == pinhole.shape == (240, 320, 3)
    seen, rendered = _green(rectified), _green(pinhole)
    assert rendered.sum() > 1000  # the cylinder is well in view
    assert (seen & rendered).sum() / (seen | rendered).sum() > 0.9


def test_a_servo_the_plant_drives_refuses_a_scripted_object(robot: EmulatedRobot) -> None:
    """Objects are the plant's: the servo model's scripted grip would fight the sim's, so it is refused by name."""
    with pytest.raises(ValueError, match=r"servo \d+ is driven by a plant: put the object in the plant's world"):
        robot.nicol.place_object("right")
