"""NICOL on its real buses: arms, hands and head over DYNAMIXEL, the face board, cameras, speaker, human sensor.

The control loop is driven by the robot's clock: each `clock.advance(period)` lets the period pass (on the real
robot: waits for the next deadline; on the emulated bus: moves the emulator's time) and then runs one control tick
per control period: read every bus (one Sync Read per layout), act on the e-stop (`Robot.enforce_estop`: a button
or a trigger from another thread), let each part compute its setpoints (limits, speed caps and the workspace fence
apply there), write every bus (one Sync Write per goal register).
A bus error never escapes the tick: the bus is marked faulted (`bus_fault`), the parts on it stop and fail their
running commands with the error's message and refuse new ones until a probe finds the bus answering again; a dead
bus is probed sparingly, so it does not slow the others (`ServoBus.tick_read`). Each fault is also a `part_fault`
incident at the tick it is found, naming the part (the joint `r_joint4`, the finger `right hand index`, `head`);
the face board is checked every `FACE_POLL_INTERVAL_S` without waiting on it, and its fault is a `part_fault` of
`face` as soon as it is seen; a part that works again is a `part_recovered` event. `disconnect()` (also via `with`,
also on Ctrl-C, even one landing inside a bus transfer) sends every servo a hold goal and closes the ports.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Protocol

from nicol.face import FaceFrame
from nicol.hardware.commands import CommandHandle
from nicol.hardware.errors import CommandError
from nicol.hardware.interfaces import (
    Arm,
    Camera,
    FaceDisplay,
    Hand,
    HumanSensor,
    Robot,
    RobotClock,
    RobotEvent,
    Speaker,
)
from nicol.hardware.model.parts import SIDES, Side
from nicol.hardware.real.arm import RealArm, RealHead
from nicol.hardware.real.camera import OpenCvCamera, OpenSource, open_video_capture
from nicol.hardware.real.config import JointConfig, RobotConfig, validate_robot_config
from nicol.hardware.real.face_board import FaceBoard, FaceBoardError
from nicol.hardware.real.hand import RealHand
from nicol.hardware.real.servo_bus import JointServo, ServoBus
from nicol.hardware.workspace import EStop

log = logging.getLogger("nicol.robot")
FACE_POLL_INTERVAL_S = 0.2  # how often the face board is asked to answer [s of robot time]
FACE_REPLY_DEADLINE_S = 0.2  # a poll not answered this long after it was sent faults the face [s of robot time]
PartEvents = Callable[[str, str], None]  # (kind, detail) of one part's fault or recovery


class TimeSource(Protocol):
    """What lets time pass for the control loop: the wall clock, or an emulator's time."""

    def now_s(self) -> float: ...

    def wait(self, period_s: float) -> None: ...


class WallTime:
    """Real time: `wait` sleeps until the next deadline, so the loop keeps its rate and does not drift."""

    def __init__(
        self, clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep
    ) -> None:
        self._clock = clock
        self._sleep = sleep
        self._deadline: float | None = None
        self.overruns = 0  # ticks that started late because the last one took longer than its period

    def now_s(self) -> float:
        return self._clock()

    def wait(self, period_s: float) -> None:
        now = self._clock()
        deadline = (self._deadline if self._deadline is not None else now) + period_s
        if deadline < now:
            self.overruns += 1
            deadline = now
        else:
            self._sleep(deadline - now)
        self._deadline = deadline


class ControlClock(RobotClock):
    """The robot's clock: advancing it lets time pass and runs the control ticks that fall in the period."""

    def __init__(self, source: TimeSource, tick: Callable[[float, float], None], control_period_s: float) -> None:
        self.source = source
        self._tick = tick
        self.control_period_s = control_period_s
        self._start_s = source.now_s()

    def now_s(self) -> float:
        return self.source.now_s() - self._start_s

    def advance(self, period_s: float) -> None:
        if period_s < 0 or not math.isfinite(period_s):
            raise CommandError(f"the clock cannot go back: period {period_s} s")
        if period_s == 0:
            return
        ticks = max(1, round(period_s / self.control_period_s))
        for _ in range(ticks):
            self.source.wait(period_s / ticks)
            self._tick(self.now_s(), period_s / ticks)


class BoardFace(FaceDisplay):
    """The face shown on NICO's face board; a board error fails the handle instead of escaping the tick.

    `tick` polls the board once per `FACE_POLL_INTERVAL_S` without waiting on it, so a board unplugged, silent or
    answering garbage is a fault when it happens, not at the next expression; while faulted, `show` refuses at once
    (no waiting on a dead board), and the first good poll reply clears the fault. `events` hears each fault and
    recovery once.
    """

    def __init__(self, board: FaceBoard, events: PartEvents | None = None) -> None:
        self.board = board
        self.events = events
        self.fault: str | None = None
        self._frame = FaceFrame.blank()
        self._poll_sent_s: float | None = None
        self._next_poll_s = 0.0

    def show(self, frame: FaceFrame) -> CommandHandle[FaceFrame]:
        if self.fault is not None:
            return CommandHandle.refused("show face", frame, self.fault)
        try:
            self.board.show(frame)
        except FaceBoardError as error:
            self._faulted(str(error))
            return CommandHandle.refused("show face", frame, str(error))
        self._frame = frame
        return CommandHandle.completed("show face", frame)

    def tick(self, now_s: float) -> None:
        """One control tick: look for the open poll's reply, or send the next poll when it is due."""
        try:
            if self._poll_sent_s is not None:
                if self.board.poll_reply():
                    self._poll_sent_s = None
                    self._answered()
                elif now_s - self._poll_sent_s >= FACE_REPLY_DEADLINE_S - 1e-9:
                    self.board.abandon_poll()
                    self._poll_sent_s = None
                    self._faulted(
                        f"face board on {self.board.port} did not answer a touch-pad read within "
                        f"{FACE_REPLY_DEADLINE_S:g} s"
                    )
                return
            if now_s + 1e-9 >= self._next_poll_s:
                self._next_poll_s = now_s + FACE_POLL_INTERVAL_S
                self.board.start_poll()
                self._poll_sent_s = now_s
        except FaceBoardError as error:
            self.board.abandon_poll()
            self._poll_sent_s = None
            self._faulted(str(error))

    def _faulted(self, reason: str) -> None:
        if self.fault is None:
            log.error("face: %s", reason)
            self.fault = reason
            if self.events is not None:
                self.events("part_fault", reason)

    def _answered(self) -> None:
        if self.fault is not None:
            log.warning("face board answers again after: %s", self.fault)
            if self.events is not None:
                self.events("part_recovered", f"the face board answers again after: {self.fault}")
            self.fault = None

    @property
    def current(self) -> FaceFrame:
        return self._frame


class RealRobot(Robot):
    """NICOL's hardware from a `RobotConfig`; the speaker and the human sensor are plugged in by the caller."""

    backend = "real"

    def __init__(
        self,
        config: RobotConfig,
        *,
        speaker: Speaker,
        human_sensor: HumanSensor,
        face_board: FaceBoard | None = None,
        cameras: dict[str, Camera] | None = None,
        time_source: TimeSource | None = None,
        estop: EStop | None = None,
        open_camera_source: OpenSource = open_video_capture,
    ) -> None:
        self.config = validate_robot_config(config)
        self.speaker = speaker
        self.human_sensor = human_sensor
        self.face_board = face_board or FaceBoard(config.face_board_port)
        self._tickers: list[Callable[[float], None]] = []
        self.cameras: dict[str, Camera] = {}
        self._cameras_given = cameras
        self._open_camera_source = open_camera_source  # how a configured camera's device is opened
        self.time_source: TimeSource = time_source or WallTime()
        self.estop = estop or EStop()
        self.speaker.estop = self.estop
        self.buses: dict[str, ServoBus] = {}
        self._servo_parts: dict[tuple[str, int], tuple[str, str]] = {}  # (bus, ID) -> (incident subject, part)
        self._connected = False
        self.ticks = 0
        self.clock = ControlClock(self.time_source, self.control_tick, config.control.period_s)

    @property
    def is_connected(self) -> bool:
        return self._connected

    def _event(self, kind: str, subject: str, detail: str = "") -> None:
        self.publish(RobotEvent(self.clock.now_s(), kind, subject, detail))

    def _bus_events(self, bus_name: str) -> Callable[[str, str], None]:
        def publish(kind: str, detail: str) -> None:
            self._event(kind, self.config.buses[bus_name].port, detail)
            if kind == "bus_fault":
                self._part_event("part_fault", bus_name)
            elif kind == "bus_recovered":
                self._part_event("part_recovered", bus_name)

        return publish

    def _part_event(self, kind: str, bus_name: str) -> None:
        """A bus's fault (or recovery) as the part it concerns: the servo's part where the fault names a servo
        (`r_joint4`, `right hand index`, `head`), else every part on the bus; the detail says what stopped."""
        bus = self.buses.get(bus_name)
        if bus is None:
            return
        parts = list(dict.fromkeys(part for (name, _), (_, part) in self._servo_parts.items() if name == bus_name))
        servo = bus.fault_servo
        subject = self._servo_parts[(bus_name, servo.dxl_id)][0] if servo is not None else ", ".join(parts)
        if kind == "part_fault":
            detail = f"{bus.fault} (bus {bus_name}; stopped: {', '.join(parts)})"
        else:
            detail = f"bus {bus_name} answers again after: {bus.fault}"
        self._event(kind, subject, detail)

    def _clipped(self, part: str, detail: str) -> None:
        self._event("clipped", part, detail)

    def _servos_by_bus(self) -> dict[str, list[JointServo]]:
        grouped: dict[str, list[JointServo]] = {}
        for _, joint in self.config.all_joints():
            grouped.setdefault(joint.bus, []).append(JointServo(joint))
        return grouped

    def add_ticker(self, ticker: Callable[[float], None]) -> None:
        """Run `ticker(now_s)` at the end of every control tick (parts outside the buses: an emulated speaker)."""
        self._tickers.append(ticker)

    def connect(self) -> None:
        """Open every bus, check and prepare every servo (torque on, holding), the face board and the cameras."""
        if self._connected:
            return
        config = self.config
        caps = config.speed_caps
        grouped = self._servos_by_bus()
        control = config.control
        self.buses = {
            name: ServoBus(
                name,
                config.buses[name],
                servos,
                control_period_s=control.period_s,
                overrun_limit_s=control.overrun_limit_s,
                events=self._bus_events(name),
            )
            for name, servos in grouped.items()
        }
        speed_caps = {joint.name: caps.arm_speed_rad_s for _, joint in config.all_joints()}
        speed_caps.update({dof.name: caps.hand_speed_rad_s for side in SIDES for dof in config.hands[side].dofs})
        speed_caps.update({joint.name: caps.head_speed_rad_s for joint in config.head.joints})
        opened: list[ServoBus] = []
        opened_board = False
        try:
            for bus in self.buses.values():
                bus.connect(speed_caps)
                opened.append(bus)
            self._build_parts()
            self.face_board.connect()
            opened_board = True
            self.face = BoardFace(self.face_board, lambda kind, detail: self._event(kind, "face", detail))
            self.cameras = self._cameras_given if self._cameras_given is not None else self._open_cameras()
        except BaseException:
            for bus in opened:
                bus.disconnect()
            if opened_board:
                self.face_board.disconnect()
            raise
        self.estop.release()  # a new session: a button still pressed latches it again at the first tick
        self._connected = True

    def _open_cameras(self) -> dict[str, Camera]:
        """Open every configured camera; when one fails, those already open are closed again."""
        cameras: dict[str, OpenCvCamera] = {}
        try:
            for name, camera_config in self.config.cameras.items():
                camera = OpenCvCamera(name, camera_config, open_source=self._open_camera_source)
                camera.open()
                cameras[name] = camera
        except BaseException:
            for opened in cameras.values():
                opened.close()
            raise
        return dict(cameras)

    def _build_parts(self) -> None:
        config, caps, buses = self.config, self.config.speed_caps, self.buses

        def servos_for(joints: list[JointConfig]) -> list[JointServo]:
            by_key = {(servo.config.bus, servo.dxl_id): servo for bus in buses.values() for servo in bus.servos}
            return [by_key[(joint.bus, joint.id)] for joint in joints]

        self.real_arms: dict[Side, RealArm] = {}
        self.real_hands: dict[Side, RealHand] = {}
        for side in SIDES:
            self.real_arms[side] = RealArm(
                side,
                servos_for(config.arms[side].joints),
                buses,
                speed_cap_rad_s=caps.arm_speed_rad_s,
                control=config.control,
                workspace=config.workspace,
                estop=self.estop,
                on_clip=self._clipped,
            )
            hand_config = config.hands[side]
            self.real_hands[side] = RealHand(
                side,
                servos_for(hand_config.dofs),
                buses[hand_config.dofs[0].bus],  # one bus for all five DoF: checked with the configuration
                hand_config,
                speed_cap_rad_s=caps.hand_speed_rad_s,
                control=config.control,
                estop=self.estop,
                events=self._event,
                on_clip=self._clipped,
            )
        self.real_head = RealHead(
            servos_for(config.head.joints),
            buses,
            speed_cap_rad_s=caps.head_speed_rad_s,
            control=config.control,
            estop=self.estop,
            on_clip=self._clipped,
        )
        self.arms: dict[Side, Arm] = dict(self.real_arms)
        self.hands: dict[Side, Hand] = dict(self.real_hands)
        self.head = self.real_head
        parts: dict[tuple[str, int], tuple[str, str]] = {}
        for side in SIDES:
            for servo in self.real_arms[side].servos:
                parts[(servo.config.bus, servo.dxl_id)] = (servo.name, f"{side} arm")
            for servo in self.real_hands[side].servos:
                parts[(servo.config.bus, servo.dxl_id)] = (f"{side} hand {servo.name}", f"{side} hand")
        for servo in self.real_head.servos:
            parts[(servo.config.bus, servo.dxl_id)] = ("head", "head")
        self._servo_parts = parts

    def _parts(self) -> list[RealArm | RealHand | RealHead]:
        return [*self.real_arms.values(), *self.real_hands.values(), self.real_head]

    def control_tick(self, now_s: float, dt_s: float) -> None:
        """One control period: read all buses, e-stop, part updates, write all buses."""
        if not self._connected:
            return
        self.ticks += 1
        for bus in self.buses.values():
            bus.tick_read(now_s)
        self.enforce_estop()
        parts = self._parts()
        for part in parts:
            part.update(now_s, dt_s)
        newly_failed = False
        for bus in self.buses.values():
            if not bus.tick_write(now_s):
                newly_failed = True
        if newly_failed:  # stop the parts on the failed bus at once, and hold them on the buses still working
            for part in parts:
                part.update(now_s, 0.0)
            for bus in self.buses.values():
                if bus.fault is None:
                    bus.tick_write(now_s)
        if isinstance(self.face, BoardFace):
            self.face.tick(now_s)
        for ticker in self._tickers:
            ticker(now_s)

    def halt_all(self, reason: str, *, cancel: bool = False) -> None:
        """Every part holds where it is, its running command ending with `reason`, and speech stops."""
        if self._connected:
            for motion in [*(arm.motion for arm in self.real_arms.values()), self.real_head.motion]:
                if cancel:
                    motion.stop(reason)
                else:
                    motion.halt(reason)
            for hand in self.real_hands.values():
                hand.halt(reason, cancel=cancel)
        self.speaker.stop()

    def disconnect(self) -> None:
        """Hold every servo and close every port, the face board and the cameras; safe to call twice."""
        if not self._connected:
            return
        try:
            try:
                for arm in self.real_arms.values():
                    arm.stop()
                for hand in self.real_hands.values():
                    hand.stop()
                self.real_head.stop()
                self.speaker.stop()
            finally:
                self._connected = False
                for bus in self.buses.values():
                    bus.disconnect()
        finally:
            self.face_board.disconnect()
            for camera in self.cameras.values():
                if isinstance(camera, OpenCvCamera):
                    camera.close()

    def __enter__(self) -> RealRobot:
        self.connect()
        return self


def build_real_robot(config: RobotConfig, *, human_sensor: HumanSensor, speaker: Speaker | None = None) -> RealRobot:
    """NICOL's real hardware from its configuration (not yet connected); the speaker defaults to the sound card's."""
    if speaker is None:
        from nicol.hardware.real.speaker import RealSpeaker

        speaker = RealSpeaker()
    return RealRobot(config, speaker=speaker, human_sensor=human_sensor)
