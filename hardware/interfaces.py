"""One small interface per part of NICOL; the sim, real and emulated backends implement them.

Commands never block: each returns a `CommandHandle` the caller polls. Time moves only through `RobotClock.advance`,
called by whoever owns the tick loop, so a test can step a whole run one period at a time.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy.typing as npt

from nicol.face import FaceFrame
from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.commands import CommandHandle
from nicol.hardware.errors import CommandError
from nicol.hardware.model.camera import CameraModel
from nicol.hardware.model.parts import Side
from nicol.hardware.safety import GuardedTargets, JointTrajectory
from nicol.hardware.workspace import EStop


class RobotClock(abc.ABC):
    """The robot's time: the physics clock in sim, the wall clock on the real robot."""

    @abc.abstractmethod
    def now_s(self) -> float:
        """Seconds since the robot was connected."""

    @abc.abstractmethod
    def advance(self, period_s: float) -> None:
        """Let `period_s` of robot time pass (sim: step the physics; real: wait for the next period)."""


@dataclass(frozen=True)
class ArmMove:
    """What an arm move really sent: targets after clamping, and the speed after capping."""

    targets: GuardedTargets
    speed_rad_s: float


class Arm(abc.ABC):
    """One 8-joint arm (joint1..joint8, 7 and 8 the wrist)."""

    side: Side
    joint_names: list[str]

    @abc.abstractmethod
    def read_positions(self) -> FloatArray:
        """Measured joint angles [rad], joint1..joint8."""

    @abc.abstractmethod
    def move_to(self, targets_rad: npt.ArrayLike, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        """Move all joints to targets, arriving together, no joint faster than the speed (capped)."""

    @abc.abstractmethod
    def follow(self, trajectory: JointTrajectory) -> CommandHandle[JointTrajectory]:
        """Follow timed waypoints (clamped and slowed to the caps); the handle carries the trajectory sent."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Hold the current position at once; any running command is cancelled."""


# What `Hand.holding()` answers when the hand feels it holds something but cannot tell what (the real RH8D).
UNKNOWN_HELD_OBJECT = "object in hand"


def holds(held: str | None, name: str | None) -> bool:
    """Whether a hand answering `held` holds `name` (any object for None); a hand that cannot tell counts as yes."""
    return held is not None and (name is None or held in (name, UNKNOWN_HELD_OBJECT))


class Hand(abc.ABC):
    """An RH8D hand: five actuated DoF, each in [-pi, pi] (-pi open, +pi closed), as the NICOL API takes them.

    `pulled` turns true when something pulls the held object (a person taking it); it resets at the next grasp.
    """

    side: Side
    dof_names: tuple[str, ...]
    pulled: bool

    @abc.abstractmethod
    def read(self) -> FloatArray:
        """Current DoF values in [-pi, pi]."""

    @abc.abstractmethod
    def set_targets(self, targets: npt.ArrayLike | Mapping[str, float]) -> CommandHandle[GuardedTargets]:
        """Move each DoF to a target (by order or by name)."""

    @abc.abstractmethod
    def open(self) -> CommandHandle[GuardedTargets]:
        """All DoF to -pi."""

    @abc.abstractmethod
    def close(self, amount: float = 1.0) -> CommandHandle[GuardedTargets]:
        """Close the fingers by `amount` in [0, 1], each stopping where it touches something."""

    @abc.abstractmethod
    def holding(self) -> str | None:
        """Name of the object the hand holds (`UNKNOWN_HELD_OBJECT` when it cannot tell which), or None."""


class Head(abc.ABC):
    """The head: yaw about z (joint_head_z) and pitch about y (joint_head_y, positive looks down)."""

    joint_names: tuple[str, str]

    @abc.abstractmethod
    def read(self) -> FloatArray:
        """[yaw, pitch] in rad."""

    @abc.abstractmethod
    def move_to(self, yaw_rad: float, pitch_rad: float, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        """Turn to yaw and pitch (clamped to the limits) at the speed (capped)."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Hold where it is."""


class FaceDisplay(abc.ABC):
    """The three LED matrices behind the head shell."""

    @abc.abstractmethod
    def show(self, frame: FaceFrame) -> CommandHandle[FaceFrame]:
        """Show a frame; instant, so the handle has already succeeded."""

    @property
    @abc.abstractmethod
    def current(self) -> FaceFrame:
        """The frame shown now."""


@dataclass(frozen=True)
class Utterance:
    """What the speaker was asked to say, and how long it takes [s]."""

    text: str
    duration_s: float


class Speaker(abc.ABC):
    """The head's speaker; `estop` is the robot's e-stop (set by the robot): while it is engaged, `say` is refused.

    `say` checks the text and the e-stop and stops what is being said on every backend alike; a backend starts the
    utterance in `_start` and keeps its handle in `_handle`, which `stop` cancels.
    """

    estop: EStop | None = None
    _handle: CommandHandle[Utterance] | None = None

    def refusal(self, text: str) -> CommandHandle[Utterance] | None:
        """A failed handle for `text` while the e-stop is engaged (implementations return it from `say`), or None."""
        reason = self.estop.refusal() if self.estop is not None else None
        if reason is None:
            return None
        handle: CommandHandle[Utterance] = CommandHandle(f"say {text!r}", Utterance(text, 0.0))
        handle.fail(reason)
        return handle

    def say(self, text: str) -> CommandHandle[Utterance]:
        """Start saying `text`; the handle succeeds when the speech has finished."""
        if not text.strip():
            raise CommandError("say needs some text")
        refused = self.refusal(text)
        if refused is not None:
            return refused
        self.stop()
        return self._start(text)

    def stop(self) -> None:
        """Stop speaking mid-sentence."""
        handle = self._handle
        if handle is not None and not handle.done:
            handle.cancel("stopped mid-sentence")

    @abc.abstractmethod
    def _start(self, text: str) -> CommandHandle[Utterance]:
        """Start saying `text` (checked, nothing else being said) and keep its handle in `_handle`."""


class Camera(abc.ABC):
    """A camera that gives RGB frames; `camera_model` is its data (lens, resolution, pose on the head, the pinhole
    view of its frames: `nicol.hardware.model.camera`), None for a camera without (a stand-in)."""

    name: str
    width_px: int
    height_px: int
    camera_model: CameraModel | None = None

    @abc.abstractmethod
    def capture(self) -> UInt8Array:
        """One frame, shape (height, width, 3), RGB."""

    def preview(self, width_px: int) -> Camera:
        """This camera giving pictures at most `width_px` wide, where fewer pixels cost less (a rendered one);
        any other camera gives its frames as they are."""
        return self


@dataclass(frozen=True)
class HumanState:
    """Where the person is [m, world frame]; None for what is not seen."""

    time_s: float
    face_position_m: FloatArray | None
    hand_positions_m: dict[str, FloatArray] = field(default_factory=dict)
    holding: str | None = None  # the object the person's hand holds, when the sensor can tell


class HumanSensor(abc.ABC):
    """Where the person's face and hands are."""

    @abc.abstractmethod
    def sense(self) -> HumanState:
        """The latest estimate."""


# Event kinds that are incidents: the study log and the run's summary list every one of them.
INCIDENT_KINDS = frozenset(
    {
        "dropped",  # the hand lost the object it held
        "off_table",  # an object left the table top (knocked off, fell)
        "knocked_over",  # an object no hand holds was moved or tipped
        "bus_error",  # a bus transfer failed (subject: the bus, detail: the servo and the error)
        "bus_fault",  # a bus was marked faulted and its parts stopped
        "part_fault",  # a part stopped working (subject: the part, `r_joint4`, `right hand index`, `head`, `face`)
        "clipped",  # safety changed a command (limits, speed caps, workspace fence)
        "estop",  # the e-stop engaged (detail: why)
    }
)
# Event kinds of the person across the table: the study log's `human` records, which a study's measures may name.
PERSON_EVENT_KINDS = frozenset(
    {
        "person_step",  # a step of the person's script began (subject: its action, `reach_handover`, `grab`...)
        "person_step_done",  # that step ended (subject: its action)
        "person_grabbed",  # the person's hand closed on an object (subject: the object)
        "person_took",  # the person holds the object alone: no robot hand holds it any more (subject: the object)
        "person_released",  # the person let go of the object (subject: the object)
        "pulled",  # someone pulls at the object a robot hand holds (subject: the object, detail: the force)
    }
)


@dataclass(frozen=True)
class RobotEvent:
    """Something a backend noticed: an object grasped, slipped or dropped, the person taking hold, a pull, a part
    working again (`part_recovered`); or an incident (`INCIDENT_KINDS`)."""

    time_s: float
    kind: str
    subject: str
    detail: str = ""


@dataclass(frozen=True)
class ObjectState:
    """What a backend knows of one declared object: where it is, whether it stands upright on the table.

    `shape` and `size_m` (a cylinder's diameter, diameter, height; a box's edges x y z) let motion keep clear of
    it; None where the backend does not know them. `yaw_rad` turns a box about the vertical.
    """

    name: str
    position_m: tuple[float, float, float]
    upright: bool
    on_table: bool
    held_by: Side | None = None
    shape: Literal["cylinder", "box"] | None = None
    size_m: tuple[float, float, float] | None = None
    yaw_rad: float = 0.0


class Robot(abc.ABC):
    """All of NICOL's parts on one backend, with connect / disconnect like lerobot's `Robot`."""

    backend: str
    clock: RobotClock
    arms: dict[Side, Arm]
    hands: dict[Side, Hand]
    head: Head
    face: FaceDisplay
    speaker: Speaker
    cameras: dict[str, Camera]
    human_sensor: HumanSensor

    @abc.abstractmethod
    def connect(self) -> None:
        """Open the devices (sim: build the world); torque on."""

    @abc.abstractmethod
    def disconnect(self) -> None:
        """Stop every motion and leave the robot safe; always safe to call twice."""

    @property
    def estop(self) -> EStop:
        """The robot's e-stop latch (`nicol.hardware.workspace.EStop`), one per robot."""
        found = self.__dict__.get("_estop")
        if found is None:
            found = self.__dict__["_estop"] = EStop()
        return found

    @estop.setter
    def estop(self, estop: EStop) -> None:
        self.__dict__["_estop"] = estop

    def stop_all(self, reason: str = "software e-stop") -> None:
        """E-stop: latch, every part holds where it is (running commands are cancelled with `e-stop: <reason>`),
        speech stops, one `estop` event is published; from then on every new arm, hand and head motion and every
        utterance is refused (a failed handle, `e-stop: <reason>`) until disconnect."""
        self.estop.trigger(reason)
        self._act_on_estop(cancel=True)

    def enforce_estop(self) -> None:
        """Act on the e-stop once it is engaged; backends call it every tick, for a stop the program did not ask
        for (a button, a trigger from another thread), so running commands fail with `e-stop: <reason>`."""
        self.estop.poll()
        self._act_on_estop(cancel=False)

    def _act_on_estop(self, *, cancel: bool) -> None:
        reason = self.estop.announce()
        if reason is None:
            return
        self.halt_all(f"e-stop: {reason}", cancel=cancel)
        self.publish(RobotEvent(self.clock.now_s(), "estop", "robot", reason))

    def halt_all(self, reason: str, *, cancel: bool = False) -> None:
        """Every part holds where it is, its running command cancelled or failed with `reason` (backends override
        this to say why; the default can only cancel), and speech stops."""
        for arm in self.arms.values():
            arm.stop()
        self.head.stop()
        self.speaker.stop()

    def estop_reason(self) -> str | None:
        """Why the e-stop is engaged, or None. While engaged the robot refuses every new motion and utterance."""
        return self.estop.reason

    def object_states(self) -> dict[str, ObjectState]:
        """The declared objects as the backend sees them (the simulator knows them all; a real robot may not)."""
        return {}

    def subscribe(self, listener: Callable[[RobotEvent], None]) -> None:
        """Be told of every event the backend notices (the study log records them)."""
        self.__dict__.setdefault("_event_listeners", []).append(listener)

    def publish(self, event: RobotEvent) -> None:
        """Backends call this for each event; listeners run at once, on the tick that noticed it."""
        for listener in self.__dict__.get("_event_listeners", []):
            listener(event)

    def __enter__(self) -> Robot:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.disconnect()
