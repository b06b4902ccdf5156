"""The simulator as the plant behind the emulators: the bytes the real drivers send move pybullet's NICOL, and the
servos report what pybullet measured.

`SimPlant` owns a `SimWorld` (the table's objects, the person, physics) and drives it from the emulated servos'
registers. Each period the emulators' time moves (`EmulatedTimeSource.wait`), once the driver's bytes are served:
- the arms' and the head's joints: each servo's goal position becomes its joint's motor target, approached at the
  servo's speed register (the profile velocity the driver set), under the sim's motor strength; a servo without
  torque (or with a hardware error) leaves its joint limp. After the physics, present position, velocity and
  current (from the torque the motor applied) are the joint's.
- the RH8D's fingers: `PlantHand`, the sim hand with its fingers driven by the finger servos' goals. A closing
  finger stops where it touches an object and then presses on it: its current rises with how far the goal lies
  beyond the contact (`PRESS_MA_PER_RAD`), which is what the real hand driver grips by. The sim's attach rule
  (`nicol.hardware.sim.hand`) decides when the object is held; a finger that opens lets go of it; a pull the sim
  feels on the held object raises the gripping fingers' current by `PULLED_CURRENT_MA`, the real driver's cue.
The eyes are the sim's fisheye eyes behind the real camera driver (`SimEyeCapture`, a `CaptureSource`): each read
renders the fisheye frame the real eye gives, through the sim's ideal lens at `cameras.fisheye_resolution_px`
(1024 x 540 by default, the lens scaled from the sensor's 4096 x 2160), and the driver rectifies it with the lens
and pose on the head that `camera_devices()` gives it, the sim's exact ones, as it does on the robot. The emulated
eyes are fisheye whatever `cameras.eyes` says (that chooses for the sim backend). The person is the sim's
(`SimHumanSensor`). What happened in the world (an object knocked over, dropped, off the table; the
person's steps) is published as the robot's events; what the drivers report themselves (a grasp, a release, a pull
felt in the fingers) comes from the drivers.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import pybullet

from nicol.hardware.arrays import FloatArray
from nicol.hardware.emulated.robot import EmulatedNicol, EmulatedRobot, TimedSpeaker
from nicol.hardware.emulated.servo import DEFAULT_IDLE_CURRENT_MA, DEFAULT_MOVING_CURRENT_MA, EmulatedServo
from nicol.hardware.interfaces import RobotEvent
from nicol.hardware.model.camera import EyeModel
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, HAND_DOF_NAMES, HEAD_JOINTS, SIDES, Side, arm_joint_names
from nicol.hardware.real.camera import CaptureSource
from nicol.hardware.real.config import CameraDeviceConfig, JointConfig, RobotConfig, default_robot_config
from nicol.hardware.sim.config import GraspConfig, SimConfig
from nicol.hardware.sim.hand import DOF_OF_FINGER, SimHand
from nicol.hardware.sim.parts import ARM_MAX_FORCE_NM, HEAD_MAX_FORCE_NM, SimFisheyeEye, SimHumanSensor
from nicol.hardware.sim.person import SimPerson
from nicol.hardware.sim.world import SimWorld

POSITION_GAIN = 0.3  # the sim's position motors (`nicol.hardware.sim.parts`)
MOTOR_MA_PER_NM = 150.0  # a joint motor's current per newton metre it applies (the order of a DYNAMIXEL-P's)
PRESS_MA_PER_RAD = 900.0  # a finger pressing on an object: current per radian its goal lies beyond the contact
PULLED_CURRENT_MA = 200.0  # what a pull on the held object adds to each gripping finger's current
OPENING_RAD = 1e-6  # a finger whose goal lies this far on the open side of where it is opens (not rounding)
EYE_DEVICE_PREFIX = "sim:"  # an eye camera's device on the emulated robot: `sim:left_eye`
EYE_CAMERAS = ("left_eye", "right_eye")
# Events the drivers report themselves, from what the servos say; the plant's own versions stay in the world.
DRIVER_REPORTED_EVENTS = frozenset({"grasped", "released", "pulled"})


@dataclass(frozen=True)
class _Drive:
    """One emulated servo and the joint it turns (motor_rad = direction * joint_rad + offset_rad)."""

    servo: EmulatedServo
    joint: JointConfig
    lock: threading.Lock

    def joint_rad(self, motor_rad: float) -> float:
        return (motor_rad - self.joint.offset_rad) * self.joint.direction

    def motor_rad(self, joint_rad: float) -> float:
        return self.joint.direction * joint_rad + self.joint.offset_rad


class _JointGroup:
    """Joints of one pybullet body driven by their servos: targets approach the goals at each servo's speed."""

    def __init__(self, world: SimWorld, drives: list[_Drive], max_force_nm: list[float]) -> None:
        self.world = world
        self.drives = drives
        refs = [world.bodies.joint(drive.joint.name) for drive in drives]
        self.body = refs[0].body
        self.indices = [ref.index for ref in refs]
        self.max_force_nm = max_force_nm
        self.targets = self._positions()
        self.goals = list(self.targets)
        self.speeds_rad_s = [0.0] * len(drives)
        self.driving = [False] * len(drives)
        world.add_controller(self._before_physics)

    def _states(self) -> list[Any]:
        return list(pybullet.getJointStates(self.body, self.indices, physicsClientId=self.world.client_id))

    def _positions(self) -> list[float]:
        return [float(state[0]) for state in self._states()]

    def read_goals(self) -> None:
        """What each servo asks now, as joint values (the caller holds the servos' bus locks)."""
        for index, drive in enumerate(self.drives):
            servo = drive.servo
            self.goals[index] = drive.joint_rad(servo.goal_rad)
            self.speeds_rad_s[index] = servo.speed_rad_s
            driving = servo.driving
            if driving and not self.driving[index]:
                self.targets[index] = self._positions()[index]  # torque on: it starts from where the joint is
            self.driving[index] = driving

    def _before_physics(self, dt: float) -> None:
        forces = []
        for index in range(len(self.drives)):
            step = self.speeds_rad_s[index] * dt
            target, goal = self.targets[index], self.goals[index]
            self.targets[index] = goal if abs(goal - target) <= step else target + (step if goal > target else -step)
            forces.append(self.max_force_nm[index] if self.driving[index] else 0.0)
        pybullet.setJointMotorControlArray(
            self.body,
            self.indices,
            pybullet.POSITION_CONTROL,
            targetPositions=self.targets,
            forces=forces,
            positionGains=[POSITION_GAIN] * len(self.indices),
            physicsClientId=self.world.client_id,
        )

    def measure(self) -> None:
        """Each servo's present registers from its joint (the caller holds the servos' bus locks)."""
        for drive, state in zip(self.drives, self._states(), strict=True):
            position, velocity, _, torque = state
            current = DEFAULT_IDLE_CURRENT_MA + MOTOR_MA_PER_NM * abs(float(torque))
            drive.servo.measure(drive.motor_rad(float(position)), drive.joint.direction * float(velocity), current)


class PlantHand(SimHand):
    """The sim's RH8D with its fingers driven by the finger servos' goals instead of by hand commands.

    Each DoF moves toward its goal at its servo's speed; one whose finger touches an object stops closing there
    (it may still open). With every DoF stopped, the attach rule holds the object; any DoF opening releases it.
    """

    def __init__(self, world: SimWorld, side: Side, speed_cap_rad_s: float, grasp: GraspConfig) -> None:
        super().__init__(world, side, speed_cap_rad_s, grasp)
        dof = len(HAND_DOF_NAMES)
        self.goals = self.values.copy()
        self.speeds_rad_s = np.zeros(dof)
        self.driving = np.zeros(dof, dtype=bool)
        self._step_moved = np.zeros(dof, dtype=bool)
        self.velocities_rad_s = np.zeros(dof)  # each DoF's speed over the last step

    def drive(self, goals: FloatArray, speeds_rad_s: FloatArray, driving: np.ndarray[Any, np.dtype[np.bool_]]) -> None:
        self.goals = goals
        self.speeds_rad_s = speeds_rad_s
        self.driving = driving

    def currents_ma(self) -> FloatArray:
        """Each DoF's motor current: idle or moving, plus pressing on what it touches, plus a pull while held."""
        pressing = np.where(self._blocked, np.clip(self.goals - self.values, 0.0, None), 0.0)
        current = np.where(self._step_moved, DEFAULT_MOVING_CURRENT_MA, DEFAULT_IDLE_CURRENT_MA)
        current = current + PRESS_MA_PER_RAD * pressing
        if self._held is not None and self.pulled:
            current = current + np.where(self._blocked, PULLED_CURRENT_MA, 0.0)
        return np.where(self.driving, current, 0.0)

    def _stopped_touching(self) -> None:
        """Block each DoF whose finger touches an object (from the contacts of the step just taken)."""
        for name, fingers in self._touching().items():
            self.touching[name] = self.touching.get(name, frozenset()) | fingers
            for finger in fingers:
                self._blocked[list(DOF_OF_FINGER[finger])] = True

    def _after_physics(self, dt: float) -> None:
        state = pybullet.getLinkState(self.palm.body, self.palm.index, physicsClientId=self.world.client_id)
        palm = (state[4], state[5])
        active = self.driving & (self.goals != self.values)
        if not (np.any(active) or self._held is not None or self._near_an_object(palm[0])):
            self._step_moved[:] = False
            self.velocities_rad_s[:] = 0.0
            return  # nothing moves and nothing is in reach
        opening = self.driving & (self.goals < self.values - OPENING_RAD)
        if self._held is not None and np.any(opening):
            self._release()
        if np.any(opening & self._blocked):
            self._blocked &= ~opening
            self.touching = {
                name: kept
                for name, fingers in self.touching.items()
                if (kept := frozenset(f for f in fingers if np.any(self._blocked[list(DOF_OF_FINGER[f])])))
            }
        if self._held is None:
            self._stopped_touching()
        else:
            self._watch_held_object()
            if self._held is None:  # it slipped out: nothing stops the fingers any more
                self._blocked[:] = False
                self.touching = {}
        step = self.speeds_rad_s * dt
        delta = np.clip(self.goals - self.values, -step, step)
        free = self.driving & ~(self._blocked & (delta > 0))
        arrived = np.abs(self.goals - self.values) <= step
        moved = np.where(free, np.where(arrived, self.goals, self.values + delta), self.values)
        self._step_moved = moved != self.values
        self.velocities_rad_s = (moved - self.values) / dt
        self.values = moved
        if self._held is None and self.touching and not np.any(self._step_moved):
            self._grasp_if_held()
        self._sync(palm)


def _eye_device(name: str) -> str:
    return f"{EYE_DEVICE_PREFIX}{name}"


class SimEyeCapture:
    """A `CaptureSource` that renders a sim eye's fisheye frame on `read()`, in BGR as OpenCV gives frames; it keeps
    its own resolution, as a device that grants only what it has."""

    def __init__(self, camera: SimFisheyeEye, fps: float) -> None:
        self.camera = camera
        self.width_px, self.height_px = camera.renderer.cube.resolution_px
        self.fps = fps
        self._open = True

    def isOpened(self) -> bool:  # noqa: N802 (OpenCV's names)
        return self._open

    def set(self, prop_id: int, value: float) -> bool:
        return False

    def get(self, prop_id: int) -> float:
        if prop_id == cv2.CAP_PROP_FRAME_WIDTH:
            return float(self.width_px)
        if prop_id == cv2.CAP_PROP_FRAME_HEIGHT:
            return float(self.height_px)
        if prop_id == cv2.CAP_PROP_FPS:
            return self.fps
        return 0.0

    def read(self) -> tuple[bool, Any]:
        if not self._open:
            return False, None
        return True, cv2.cvtColor(self.camera.capture_fisheye(), cv2.COLOR_RGB2BGR)

    def release(self) -> None:
        self._open = False


class _NoDevice:
    """What opening a device the plant does not have gives: a capture that is not open."""

    def isOpened(self) -> bool:  # noqa: N802 (OpenCV's names)
        return False

    def set(self, prop_id: int, value: float) -> bool:
        return False

    def get(self, prop_id: int) -> float:
        return 0.0

    def read(self) -> tuple[bool, Any]:
        return False, None

    def release(self) -> None:
        pass


class SimPlant:
    """The sim world behind an `EmulatedNicol`'s servos (which it marks `plant_driven`)."""

    def __init__(self, nicol: EmulatedNicol, config: SimConfig | None = None) -> None:
        self.config = config or SimConfig()
        self.nicol = nicol
        self.world = SimWorld(self.config)
        self._closed = False
        self.person = SimPerson(self.world, self.config.person) if self.config.person.enabled else None
        self.human_sensor = SimHumanSensor(self.world, self.person)
        robot_config = nicol.source_config
        lock_of = {name: emulator.lock for name, emulator in nicol.buses.items()}

        def drives(joints: list[JointConfig], side: Side | None = None) -> list[_Drive]:
            found = []
            for joint in joints:
                servo = nicol.servo(joint.name, side if joint.name in HAND_DOF_NAMES else None)
                servo.plant_driven = True
                found.append(_Drive(servo, joint, lock_of[joint.bus]))
            return found

        self._groups: list[_JointGroup] = []
        for side in SIDES:
            arm = robot_config.arms[side].joints
            by_name = {joint.name: joint for joint in arm}
            ordered = [by_name[name] for name in arm_joint_names(side)]
            self._groups.append(_JointGroup(self.world, drives(ordered), list(ARM_MAX_FORCE_NM)))
        head = {joint.name: joint for joint in robot_config.head.joints}
        self._groups.append(
            _JointGroup(self.world, drives([head[name] for name in HEAD_JOINTS]), list(HEAD_MAX_FORCE_NM))
        )
        hand_speed = self.config.speed_caps.hand_speed_rad_s
        self.hands = {side: PlantHand(self.world, side, hand_speed, self.config.grasp) for side in SIDES}
        self._fingers: dict[Side, list[_Drive]] = {}
        for side in SIDES:
            dofs = {dof.name: dof for dof in robot_config.hands[side].dofs}
            self._fingers[side] = drives([dofs[name] for name in HAND_DOF_NAMES], side)
        cameras = self.config.cameras.model_copy(update={"eyes": "fisheye"})
        eye_model = EyeModel()
        self.eye_models = {name: cameras.eye_model(name, eye_model) for name in EYE_CAMERAS}
        self.eyes = {
            name: SimFisheyeEye(self.world, name, getattr(cameras, name), EYE_CAMERA_FRAMES[name], model)
            for name, model in self.eye_models.items()
        }
        self._measure()  # the servos start where the sim's joints are

    # --- the robot's side ----------------------------------------------------------------------------------------
    def camera_devices(self, fps: float = 30.0) -> dict[str, CameraDeviceConfig]:
        """The eye cameras as the robot configuration names them: devices only this plant opens, each with the sim
        eye's exact lens, pose on the head and rectified view (so the driver rectifies as on the robot)."""
        return {
            name: CameraDeviceConfig.of_model(_eye_device(name), model, fps) for name, model in self.eye_models.items()
        }

    def open_camera(self, device: int | str) -> CaptureSource:
        """The real camera driver's way in: `sim:left_eye` renders that eye; any other device does not open."""
        for name, camera in self.eyes.items():
            if device == _eye_device(name):
                return SimEyeCapture(camera, fps=30.0)
        return _NoDevice()

    def hear(self, text: str) -> None:
        """The robot said something: the person hears it (their script may wait for it)."""
        self.world.emit("robot_said", "speaker", text)

    def publish_to(self, publish: Callable[[RobotEvent], None]) -> None:
        """Tell `publish` of each world event but those the drivers report themselves."""
        self.world.on_event(lambda event: None if event.kind in DRIVER_REPORTED_EVENTS else publish(event))

    # --- time ----------------------------------------------------------------------------------------------------
    def run_until(self, time_s: float) -> None:
        """Take the servos' goals, step the physics to `time_s`, write back what was measured."""
        with self._locked():
            for group in self._groups:
                group.read_goals()
            for side, fingers in self._fingers.items():
                self.hands[side].drive(
                    np.array([drive.joint_rad(drive.servo.goal_rad) for drive in fingers]),
                    np.array([drive.servo.speed_rad_s for drive in fingers]),
                    np.array([drive.servo.driving for drive in fingers]),
                )
        self.world.step_until(time_s)
        self._measure()

    def _measure(self) -> None:
        with self._locked():
            for group in self._groups:
                group.measure()
            for side, fingers in self._fingers.items():
                hand = self.hands[side]
                currents = hand.currents_ma()
                for index, drive in enumerate(fingers):
                    drive.servo.measure(
                        drive.motor_rad(float(hand.values[index])),
                        drive.joint.direction * float(hand.velocities_rad_s[index]),
                        float(currents[index]),
                    )

    def _locked(self) -> contextlib.ExitStack:
        """Every bus's lock (the servers take theirs per packet; they are idle once the driver's bytes are served)."""
        stack = contextlib.ExitStack()
        for emulator in self.nicol.buses.values():
            stack.enter_context(emulator.lock)
        return stack

    def close(self) -> None:
        """Close the physics client (once: closing again does nothing)."""
        if not self._closed:
            self._closed = True
            self.world.close()


def build_plant_robot(config: RobotConfig | None = None, sim_config: SimConfig | None = None) -> EmulatedRobot:
    """NICOL's real driver stack on the emulators, with the simulator as the plant: its world, person and eyes."""
    nicol = EmulatedNicol(config or default_robot_config())
    plant = SimPlant(nicol, sim_config)
    speaker = TimedSpeaker(nicol.time, on_start=plant.hear)
    robot = EmulatedRobot(
        nicol,
        speaker=speaker,
        human_sensor=plant.human_sensor,
        plant=plant,
        camera_devices=plant.camera_devices(),
        open_camera_source=plant.open_camera,
    )
    plant.publish_to(robot.publish)
    return robot
