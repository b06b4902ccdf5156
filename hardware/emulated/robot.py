"""The whole of NICOL emulated byte for byte, with the real driver stack connected to it: `--backend emulated`.

`EmulatedNicol` starts one `DynamixelBusEmulator` per bus of the robot configuration (both arms, both hands, the
head, each servo with its model's control table, the arms at home and the hands open) and the face-board emulator,
all on pseudo-terminals, sharing one `EmulatedTime`. `build_emulated_robot(config)` returns a `RealRobot` whose
ports are those ptys and whose clock moves the emulators' time: every scenario can be rehearsed on the real code
path, tick for tick, without hardware and without waiting. On its own the room has no world, no person and no
sound card: each servo moves by its own model (`nicol.hardware.emulated.servo`), the speaker times each utterance
on the emulated clock, the human sensor sees nobody, unless others are passed in. With a `Plant` (the simulator:
`nicol.hardware.emulated.plant`, what `--backend emulated` runs on) the servos drive its robot and report what it
measured, each period of emulated time.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from nicol.hardware.commands import CommandHandle
from nicol.hardware.emulated.dynamixel_bus import DynamixelBusEmulator
from nicol.hardware.emulated.emulated_time import EmulatedTime
from nicol.hardware.emulated.face_board import FaceBoardEmulator
from nicol.hardware.emulated.servo import EmulatedServo
from nicol.hardware.errors import CommandError
from nicol.hardware.interfaces import HumanSensor, HumanState, RobotEvent, Speaker, Utterance
from nicol.hardware.model.parts import (
    HAND_DOF_NAMES,
    HAND_OPEN_RAD,
    HEAD_JOINTS,
    HOME_ARM_RAD,
    LOOK_AT_TABLE_HEAD_RAD,
    SIDES,
    Side,
    arm_joint_names,
)
from nicol.hardware.real.camera import OpenSource, open_video_capture
from nicol.hardware.real.config import BusConfig, CameraDeviceConfig, JointConfig, RobotConfig, default_robot_config
from nicol.hardware.real.dynamixel_bus import DynamixelBus
from nicol.hardware.real.face_board import FaceBoard
from nicol.hardware.real.robot import RealRobot
from nicol.hardware.speech import estimated_speech_duration_s

EMULATED_REPLY_TIMEOUT_S = 0.1  # the emulator answers in-process; a loaded machine still gets some slack


class Plant(Protocol):
    """A world the emulated servos drive: it takes their goals, runs to a time, and writes back what it measured."""

    def run_until(self, time_s: float) -> None: ...

    def close(self) -> None: ...


class EmulatedTimeSource:
    """The control loop's time on the emulators: waiting a period moves the emulated time by it.

    It first lets every bus emulator serve all the bytes its driver has sent (`watch`), and the face board every
    command (`watch_face`), so that motion and the face board's health do not depend on how the threads were
    scheduled: the same commands give the same run. A plant then runs to the end of the period.
    """

    def __init__(self, time: EmulatedTime, plant: Plant | None = None) -> None:
        self.time = time
        self.plant = plant
        self._watched: list[tuple[DynamixelBusEmulator, Callable[[], int]]] = []
        self._faces: list[tuple[FaceBoardEmulator, Callable[[], int]]] = []

    def watch(self, emulator: DynamixelBusEmulator, bytes_sent: Callable[[], int]) -> None:
        self._watched.append((emulator, bytes_sent))

    def watch_face(self, emulator: FaceBoardEmulator, commands_sent: Callable[[], int]) -> None:
        self._faces.append((emulator, commands_sent))

    def now_s(self) -> float:
        return self.time.now_s()

    def settle(self) -> None:
        """Let every watched bus emulator serve what its driver has sent (each wait bounded by the emulator)."""
        for emulator, bytes_sent in self._watched:
            emulator.wait_served(bytes_sent())
        for face, commands_sent in self._faces:
            face.wait_served(commands_sent())

    def wait(self, period_s: float) -> None:
        self.settle()
        if self.plant is not None:
            self.plant.run_until(self.time.now_s() + period_s)
        self.time.advance(period_s)


class TimedSpeaker(Speaker):
    """The emulated room's speaker: no sound, each utterance lasts as long as saying it calmly takes; `on_start`
    hears each one as it begins (the plant's person)."""

    def __init__(self, time: EmulatedTime, on_start: Callable[[str], None] | None = None) -> None:
        self.time = time
        self.on_start = on_start
        self.spoken: list[Utterance] = []
        self._handle: CommandHandle[Utterance] | None = None
        self._ends_s = 0.0
        self._started_s = 0.0

    def _start(self, text: str) -> CommandHandle[Utterance]:
        utterance = Utterance(text, estimated_speech_duration_s(text))
        self.spoken.append(utterance)
        self._started_s = self.time.now_s()
        self._ends_s = self._started_s + utterance.duration_s
        self._handle = CommandHandle(f"say {text!r}", utterance)
        if self.on_start is not None:
            self.on_start(text)
        return self._handle

    def tick(self, now_s: float) -> None:
        handle = self._handle
        if handle is None or handle.done:
            return
        now = self.time.now_s()
        if now >= self._ends_s:
            handle.succeed()
        else:
            handle.set_progress((now - self._started_s) / max(1e-9, self._ends_s - self._started_s))


class EmptyRoom(HumanSensor):
    """Nobody is there to be seen (the emulators model the robot, not the people around it)."""

    def __init__(self, time: EmulatedTime) -> None:
        self.time = time

    def sense(self) -> HumanState:
        return HumanState(self.time.now_s(), None, {})


def _start_position(joint: JointConfig) -> float:
    """The joint angle a servo starts at: arms at home, hands open, the head looking at the table."""
    for side in SIDES:
        names = arm_joint_names(side)
        if joint.name in names:
            return HOME_ARM_RAD[side][names.index(joint.name)]
    if joint.name in HAND_DOF_NAMES:
        return HAND_OPEN_RAD
    if joint.name in HEAD_JOINTS:
        return LOOK_AT_TABLE_HEAD_RAD[HEAD_JOINTS.index(joint.name)]
    return 0.0


class EmulatedNicol:
    """Every bus of a robot configuration and the face board, emulated on ptys over one `EmulatedTime`."""

    def __init__(self, config: RobotConfig | None = None, *, time: EmulatedTime | None = None) -> None:
        self.source_config = config or default_robot_config()
        self.time = time or EmulatedTime()
        servos: dict[str, list[EmulatedServo]] = {name: [] for name in self.source_config.buses}
        self._servo_by_joint: dict[tuple[str, str], EmulatedServo] = {}
        for _, joint in self.source_config.all_joints():
            motor_rad = joint.direction * _start_position(joint) + joint.offset_rad
            servo = EmulatedServo(joint.id, joint.table, position_rad=motor_rad)
            servos[joint.bus].append(servo)
            self._servo_by_joint[(joint.bus, joint.name)] = servo
        self.buses = {name: DynamixelBusEmulator(group, time=self.time) for name, group in servos.items()}
        self.face_board = FaceBoardEmulator()
        self._started = False

    def start(self) -> EmulatedNicol:
        if not self._started:
            for emulator in self.buses.values():
                emulator.start()
            self.face_board.start()
            self._started = True
        return self

    def stop(self) -> None:
        for emulator in self.buses.values():
            emulator.stop()
        self.face_board.stop()
        self._started = False

    @property
    def config(self) -> RobotConfig:
        """The configuration with every port pointing at its emulator."""
        buses = {
            name: BusConfig(
                port=self.buses[name].port,
                baud_rate=bus.baud_rate,
                reply_timeout_s=max(bus.reply_timeout_s, EMULATED_REPLY_TIMEOUT_S),
                retries=bus.retries,
            )
            for name, bus in self.source_config.buses.items()
        }
        return self.source_config.model_copy(update={"buses": buses, "face_board_port": self.face_board.port})

    def servo(self, joint: str, side: Side | None = None) -> EmulatedServo:
        """The emulated servo of a joint (`r_joint3`, `joint_head_z`) or of a hand DoF (`index`, with `side`)."""
        for (bus, name), servo in self._servo_by_joint.items():
            if name != joint:
                continue
            if joint in HAND_DOF_NAMES:
                if side is None:
                    raise CommandError(f"{joint} is a hand DoF: say which side")
                if bus != self._hand_bus(side):
                    continue
            return servo
        raise CommandError(f"no emulated servo drives {joint!r}")

    def _hand_bus(self, side: Side) -> str:
        return self.source_config.hands[side].dofs[0].bus

    # --- the world the hands feel ---------------------------------------------------------------------------------
    def place_object(self, side: Side, contact_rad: float = 0.3, *, stiffness_ma_per_rad: float = 900.0) -> None:
        """An object between the fingers of a hand: each finger meets it at `contact_rad` (DoF value)."""
        emulator = self.buses[self._hand_bus(side)]
        with emulator.lock:
            for dof in self.source_config.hands[side].dofs:
                servo = self.servo(dof.name, side)
                servo.place_object(
                    dof.direction * contact_rad + dof.offset_rad,
                    closing=dof.direction,
                    stiffness_ma_per_rad=stiffness_ma_per_rad,
                )

    def pull_object(self, side: Side, drag_rad: float = 0.3, extra_current_ma: float = 200.0) -> None:
        """Someone pulls the held object: the fingers are dragged open and their current rises."""
        emulator = self.buses[self._hand_bus(side)]
        with emulator.lock:
            for dof in self.source_config.hands[side].dofs:
                self.servo(dof.name, side).pull_object(drag_rad, extra_current_ma)

    def take_object(self, side: Side) -> None:
        """The object leaves the hand."""
        emulator = self.buses[self._hand_bus(side)]
        with emulator.lock:
            for dof in self.source_config.hands[side].dofs:
                self.servo(dof.name, side).remove_object()

    def joint_positions_rad(self, joints: list[JointConfig]) -> np.ndarray:
        return np.array(
            [
                (self._servo_by_joint[(joint.bus, joint.name)].position_rad - joint.offset_rad) * joint.direction
                for joint in joints
            ]
        )


class EmulatedRobot(RealRobot):
    """A `RealRobot` on an `EmulatedNicol`: `connect()` starts the emulators, `disconnect()` stops them (and closes
    the plant). `camera_devices` and `open_camera_source` give the real camera driver its devices (the plant's
    eyes); without them the robot has no camera."""

    backend = "emulated"

    def __init__(
        self,
        nicol: EmulatedNicol,
        *,
        speaker: Speaker | None = None,
        human_sensor: HumanSensor | None = None,
        plant: Plant | None = None,
        camera_devices: dict[str, CameraDeviceConfig] | None = None,
        open_camera_source: OpenSource | None = None,
    ) -> None:
        self.nicol = nicol.start()
        self.plant = plant
        config = nicol.config
        if camera_devices is not None:
            config = config.model_copy(update={"cameras": camera_devices})
        self.emulated_time = EmulatedTimeSource(nicol.time, plant)
        if speaker is None:
            speaker = TimedSpeaker(nicol.time)
        super().__init__(
            config,
            speaker=speaker,
            human_sensor=human_sensor or EmptyRoom(nicol.time),
            face_board=FaceBoard(config.face_board_port, reset_wait_s=0.0),
            cameras=None if open_camera_source is not None else {},
            time_source=self.emulated_time,
            open_camera_source=open_camera_source or open_video_capture,
        )
        if isinstance(speaker, TimedSpeaker):
            self.add_ticker(speaker.tick)

    def connect(self) -> None:
        """Connect the drivers to the running emulators (once: stopped emulators do not come back)."""
        try:
            super().connect()
        except BaseException:
            self._stop_emulation()
            raise
        for name, bus in self.buses.items():
            self.emulated_time.watch(self.nicol.buses[name], _bytes_written_by(bus.bus))
        board = self.face_board
        self.emulated_time.watch_face(self.nicol.face_board, lambda: board.commands_sent)

    def disconnect(self) -> None:
        try:
            super().disconnect()
        finally:
            self._stop_emulation()

    def _stop_emulation(self) -> None:
        try:
            self.nicol.stop()
        finally:
            if self.plant is not None:
                self.plant.close()

    def __enter__(self) -> EmulatedRobot:
        self.connect()
        return self


class HandoverPartner:
    """A person for rehearsing a handover on the emulators: an object is between the fingers of `side`'s hand, and
    `pull_after_s` after the hand has grasped it, the person pulls; when the hand opens, they take it away.

    Attach it with `robot.add_ticker(partner.tick)` and `robot.subscribe(partner.on_event)`.
    """

    def __init__(
        self, nicol: EmulatedNicol, side: Side = "right", *, contact_rad: float = 0.2, pull_after_s: float = 2.0
    ) -> None:
        self.nicol = nicol
        self.side = side
        self.pull_after_s = pull_after_s
        self._grasped_s: float | None = None
        self.pulled = False
        self.taken = False
        nicol.place_object(side, contact_rad)

    def on_event(self, event: RobotEvent) -> None:
        if self.side not in event.detail:
            return
        if event.kind == "grasped" and self._grasped_s is None:
            self._grasped_s = event.time_s
        elif event.kind == "released" and self.pulled and not self.taken:
            self.nicol.take_object(self.side)
            self.taken = True

    def tick(self, now_s: float) -> None:
        if self._grasped_s is not None and not self.pulled and now_s - self._grasped_s >= self.pull_after_s:
            self.nicol.pull_object(self.side)
            self.pulled = True


def _bytes_written_by(bus: DynamixelBus) -> Callable[[], int]:
    return lambda: bus.bytes_written


def build_emulated_robot(
    config: RobotConfig | None = None,
    *,
    speaker: Speaker | None = None,
    human_sensor: HumanSensor | None = None,
    time: EmulatedTime | None = None,
) -> EmulatedRobot:
    """NICOL's real driver stack on byte-level emulators of every bus and the face board (not yet connected)."""
    return EmulatedRobot(EmulatedNicol(config, time=time), speaker=speaker, human_sensor=human_sensor)
