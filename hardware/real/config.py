"""The real robot's configuration: buses, servo IDs, the motor model of every joint, offsets, directions, caps.

Typed models checked on load; cross-checks the models cannot make alone (a joint on a bus that is not defined, one
ID used twice on a bus, a joint missing from an arm) are reported with the file, line and column of the entry at
fault through `nicol.config.loader`. `default_robot_config()` is NICOL as the facts describe it; the
example file `robot.example.yaml` next to this module spells the same out for a user to edit.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from importlib import resources
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from nicol.config.errors import ConfigError
from nicol.config.loader import (
    ConfigFileError,
    ConfigIssue,
    SourceMap,
    format_path,
    load_yaml_data,
    model_from_data,
)
from nicol.hardware.model.camera import (
    EYE_FISHEYE_FOV_RAD,
    EYE_HORIZONTAL_FOV_RAD,
    EYE_RECTIFIED_RESOLUTION_PX,
    CameraModel,
    EyeModel,
    FisheyeLens,
    PinholeIntrinsics,
    PoseOnHead,
)
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, HAND_DOF_NAMES, HEAD_JOINTS, SIDES, Side, arm_joint_names
from nicol.hardware.real.control_tables import MODEL_NAMES, ControlTable, control_table
from nicol.hardware.real.dynamixel_bus import DEFAULT_BAUD_RATE, DEFAULT_REPLY_TIMEOUT_S, DEFAULT_RETRIES, MAX_SERVO_ID
from nicol.hardware.safety import SpeedCaps
from nicol.hardware.workspace import WorkspaceConfig

EXAMPLE_CONFIG_NAME = "robot.example.yaml"
SUPPORTED_BAUD_RATES = (57_600, 115_200, 1_000_000, 2_000_000, 3_000_000, 4_000_000)
EntryPath = tuple[Hashable, ...]  # keys and indices from the document root, as the loader's source map takes


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BusConfig(_Strict):
    """One serial port with servos on it (an RS-485 or TTL USB adapter)."""

    port: str = Field(min_length=1, description="serial device, e.g. /dev/ttyUSB0")
    baud_rate: int = DEFAULT_BAUD_RATE
    reply_timeout_s: float = Field(DEFAULT_REPLY_TIMEOUT_S, gt=0, le=1.0, description="wait for a status packet [s]")
    retries: int = Field(DEFAULT_RETRIES, ge=0, le=10, description="repeats of a request that got no usable reply")

    @field_validator("baud_rate")
    @classmethod
    def _supported(cls, baud_rate: int) -> int:
        if baud_rate not in SUPPORTED_BAUD_RATES:
            raise ValueError(f"baud rate must be one of {', '.join(map(str, SUPPORTED_BAUD_RATES))}")
        return baud_rate


class JointConfig(_Strict):
    """One servo: where it is and how its angle maps to the joint's: motor_rad = direction * joint_rad + offset_rad."""

    name: str = Field(min_length=1)
    bus: str = Field(min_length=1, description="a key of `buses`")
    id: int = Field(ge=0, le=MAX_SERVO_ID)
    model: str
    offset_rad: float = Field(0.0, ge=-3.2, le=3.2, description="motor angle at the joint's zero [rad]")
    direction: Literal[1, -1] = 1

    @field_validator("model")
    @classmethod
    def _known_model(cls, model: str) -> str:
        if model not in MODEL_NAMES:
            raise ValueError(f"unknown motor model {model!r}; known: {', '.join(MODEL_NAMES)}")
        return model

    @property
    def table(self) -> ControlTable:
        return control_table(self.model)


class ArmConfig(_Strict):
    joints: list[JointConfig] = Field(description="joint1..joint8 in order; 7 and 8 are the RH8D wrist")


class HandConfig(_Strict):
    """The RH8D's five actuated DoF and how a grasp is judged from current and position."""

    dofs: list[JointConfig] = Field(description=f"the DoF in order: {', '.join(HAND_DOF_NAMES)}")
    grip_current_ma: float = Field(300.0, gt=0, le=2000, description="a closing finger stops at this current [mA]")
    min_gripping_fingers: int = Field(2, ge=1, le=5, description="fingers at the grip current that make a hold")
    pull_current_rise_ma: float = Field(120.0, gt=0, description="rise over the grip current that is a pull [mA]")
    pull_opening_rad: float = Field(0.15, gt=0, description="a held finger dragged open this far is a pull [rad]")


class HeadConfig(_Strict):
    joints: list[JointConfig] = Field(description="joint_head_z (yaw) then joint_head_y (pitch)")


class FisheyeLensConfig(_Strict):
    """A fisheye lens as OpenCV's fisheye calibration gives it, at the camera's `width_px` x `height_px`."""

    fx_px: float = Field(gt=0, description="focal length along the rows [px]")
    fy_px: float = Field(gt=0, description="focal length along the columns [px]")
    cx_px: float = Field(description="principal point, column [px, pixel centres at integers as OpenCV counts]")
    cy_px: float = Field(description="principal point, row [px, pixel centres at integers as OpenCV counts]")
    k1: float = Field(0.0, ge=-10, le=10)
    k2: float = Field(0.0, ge=-10, le=10)
    k3: float = Field(0.0, ge=-10, le=10)
    k4: float = Field(0.0, ge=-10, le=10)
    field_of_view_rad: float = Field(EYE_FISHEYE_FOV_RAD, gt=0, lt=6.28, description="what the lens sees [rad]")

    def lens(self) -> FisheyeLens:
        return FisheyeLens(
            self.fx_px, self.fy_px, self.cx_px, self.cy_px, (self.k1, self.k2, self.k3, self.k4), self.field_of_view_rad
        )

    @classmethod
    def of(cls, lens: FisheyeLens) -> FisheyeLensConfig:
        k1, k2, k3, k4 = lens.k
        return cls(
            fx_px=lens.fx_px,
            fy_px=lens.fy_px,
            cx_px=lens.cx_px,
            cy_px=lens.cy_px,
            k1=k1,
            k2=k2,
            k3=k3,
            k4=k4,
            field_of_view_rad=lens.field_of_view_rad,
        )


class PoseOnHeadConfig(_Strict):
    """Where the camera's optical frame (x right, y down, z ahead) sits relative to the head link (face_link)."""

    translation_m: tuple[float, float, float] = Field(description="[m], in the head link's frame")
    rpy_rad: tuple[float, float, float] = Field(description="roll, pitch, yaw [rad] (URDF's convention)")

    @field_validator("translation_m")
    @classmethod
    def _on_the_head(cls, translation_m: tuple[float, float, float]) -> tuple[float, float, float]:
        if max(abs(value) for value in translation_m) > 0.5:
            raise ValueError("a camera on the head sits within 0.5 m of the head link")
        return translation_m

    def pose(self) -> PoseOnHead:
        return PoseOnHead(self.translation_m, self.rpy_rad)


class RectifiedViewConfig(_Strict):
    """The pinhole picture a fisheye camera's frames are rectified to (what every pipeline looks at); a camera
    without a lens gives its frames as taken, at the device's resolution over this horizontal field of view."""

    width_px: int = Field(EYE_RECTIFIED_RESOLUTION_PX[0], gt=0, le=4096)
    height_px: int = Field(EYE_RECTIFIED_RESOLUTION_PX[1], gt=0, le=4096)
    horizontal_fov_rad: float = Field(EYE_HORIZONTAL_FOV_RAD, gt=0, lt=3.1)


class CameraDeviceConfig(_Strict):
    """An OpenCV capture device (an index, or a path such as /dev/video2) and the resolution asked of it; for an
    eye, its lens (its frames are then rectified to `rectified`) and where it sits on the head."""

    device: int | str
    width_px: int = Field(1280, gt=0, le=8192)
    height_px: int = Field(720, gt=0, le=8192)
    fps: float = Field(30.0, gt=0, le=240)
    lens: FisheyeLensConfig | None = Field(None, description="None: a pinhole camera, frames given as taken")
    pose_on_head: PoseOnHeadConfig | None = Field(None, description="None: where the robot model puts the eye")
    rectified: RectifiedViewConfig = Field(default_factory=RectifiedViewConfig)

    @classmethod
    def of_model(cls, device: int | str, model: CameraModel, fps: float = 30.0) -> CameraDeviceConfig:
        """The configuration of a camera whose data is known exactly (the simulator's eyes behind the emulated
        robot): the device gives frames at the model's resolution, through its lens, from its pose on the head,
        rectified to its view."""
        width, height = model.resolution_px
        pose = model.pose_on_head
        view = model.view
        return cls(
            device=device,
            width_px=width,
            height_px=height,
            fps=fps,
            lens=None if model.lens is None else FisheyeLensConfig.of(model.lens),
            pose_on_head=None
            if pose is None
            else PoseOnHeadConfig(translation_m=pose.translation_m, rpy_rad=pose.rpy_rad),
            rectified=RectifiedViewConfig(
                width_px=view.width_px, height_px=view.height_px, horizontal_fov_rad=view.horizontal_fov_rad
            ),
        )

    def camera_model(self, name: str, resolution_px: tuple[int, int] | None = None) -> CameraModel:
        """The camera as data at the resolution the device gives (`resolution_px`; None: the one asked of it)."""
        width, height = resolution_px or (self.width_px, self.height_px)
        on_head: PoseOnHead | None = None
        if name in EYE_CAMERA_FRAMES:
            on_head = self.pose_on_head.pose() if self.pose_on_head else EyeModel().model_pose_on_head(name)
        if self.lens is None:  # frames as taken: a pinhole over the field of view given under `rectified`
            view = PinholeIntrinsics.from_fov(width, height, self.rectified.horizontal_fov_rad)
            return CameraModel(None, (width, height), on_head, view)
        lens = self.lens.lens().scaled(width / self.width_px, height / self.height_px)
        rectified = self.rectified
        return CameraModel.fisheye(
            lens, (width, height), on_head, (rectified.width_px, rectified.height_px), rectified.horizontal_fov_rad
        )


class ControlConfig(_Strict):
    period_s: float = Field(0.02, gt=0, le=0.2, description="control tick: one sync write + sync read per bus [s]")
    arrival_tolerance_rad: float = Field(0.02, gt=0, le=0.2, description="a move is done within this [rad]")
    settle_timeout_s: float = Field(2.0, gt=0, description="time a joint may lag after its setpoint arrived [s]")
    finger_settle_timeout_s: float = Field(
        1.0, gt=0, le=10.0, description="time a finger may lag after its setpoint arrived before the command fails [s]"
    )
    overrun_limit_s: float = Field(
        0.5, gt=0, le=5.0, description="a bus whose reads overrun the control period this long in a row faults [s]"
    )


class RobotConfig(_Strict):
    """NICOL's real hardware."""

    buses: dict[str, BusConfig]
    arms: dict[Side, ArmConfig]
    hands: dict[Side, HandConfig]
    head: HeadConfig
    cameras: dict[str, CameraDeviceConfig] = Field(default_factory=dict)
    face_board_port: str | None = Field(None, description="None: find the board by its USB manufacturer")
    speed_caps: SpeedCaps = Field(default_factory=SpeedCaps)
    workspace: WorkspaceConfig = Field(default_factory=WorkspaceConfig)
    control: ControlConfig = Field(default_factory=ControlConfig)

    def all_joints(self) -> list[tuple[EntryPath, JointConfig]]:
        """Every servo with its path in the document (for messages)."""
        found: list[tuple[EntryPath, JointConfig]] = []
        for side, arm in self.arms.items():
            found += [(("arms", side, "joints", index), joint) for index, joint in enumerate(arm.joints)]
        for side, hand in self.hands.items():
            found += [(("hands", side, "dofs", index), joint) for index, joint in enumerate(hand.dofs)]
        found += [(("head", "joints", index), joint) for index, joint in enumerate(self.head.joints)]
        return found


def _expect_names(
    problems: list[tuple[EntryPath, str]], path: EntryPath, joints: Sequence[JointConfig], expected: Sequence[str]
) -> None:
    names = [joint.name for joint in joints]
    if names == list(expected):
        return
    if len(names) != len(expected):
        problems.append((path, f"needs {len(expected)} entries ({', '.join(expected)}), got {len(names)}"))
        return
    for index, (name, wanted) in enumerate(zip(names, expected, strict=True)):
        if name != wanted:
            problems.append(((*path, index, "name"), f"expected {wanted!r} here (the order is fixed), got {name!r}"))


def check_robot_config(config: RobotConfig) -> list[tuple[EntryPath, str]]:
    """Problems the field checks cannot see, each with the path of the entry at fault."""
    problems: list[tuple[EntryPath, str]] = []
    for side in SIDES:
        if side not in config.arms:
            problems.append((("arms",), f"the {side} arm is missing"))
        if side not in config.hands:
            problems.append((("hands",), f"the {side} hand is missing"))
    for side, arm in config.arms.items():
        _expect_names(problems, ("arms", side, "joints"), arm.joints, arm_joint_names(side))
    for side, hand in config.hands.items():
        _expect_names(problems, ("hands", side, "dofs"), hand.dofs, HAND_DOF_NAMES)
        for index, dof in enumerate(hand.dofs[1:], start=1):
            if dof.bus != hand.dofs[0].bus:
                problems.append(
                    (
                        ("hands", side, "dofs", index, "bus"),
                        f"all five DoF of a hand are on one bus ({hand.dofs[0].bus!r})",
                    )
                )
    _expect_names(problems, ("head", "joints"), config.head.joints, HEAD_JOINTS)
    seen: dict[tuple[str, int], str] = {}
    for path, joint in config.all_joints():
        if joint.bus not in config.buses:
            known = ", ".join(sorted(config.buses)) or "none"
            problems.append(((*path, "bus"), f"no bus named {joint.bus!r} (buses: {known})"))
            continue
        key = (joint.bus, joint.id)
        if key in seen:
            problems.append(((*path, "id"), f"ID {joint.id} on bus {joint.bus!r} is already used by {seen[key]}"))
        else:
            seen[key] = joint.name
    ports: dict[str, str] = {}
    for name, bus in config.buses.items():
        if bus.port in ports:
            problems.append((("buses", name, "port"), f"port {bus.port} is already bus {ports[bus.port]!r}"))
        ports.setdefault(bus.port, name)
    for name, camera in config.cameras.items():
        if camera.pose_on_head is not None and name not in EYE_CAMERA_FRAMES:
            eyes = ", ".join(EYE_CAMERA_FRAMES)
            problems.append((("cameras", name, "pose_on_head"), f"only an eye camera ({eyes}) sits on the head"))
        if camera.lens is not None:
            lens = camera.lens
            if not (0 <= lens.cx_px < camera.width_px and 0 <= lens.cy_px < camera.height_px):
                problems.append(
                    (
                        ("cameras", name, "lens"),
                        f"the principal point ({lens.cx_px}, {lens.cy_px}) px lies outside the "
                        f"{camera.width_px}x{camera.height_px} frame",
                    )
                )
    if config.face_board_port is not None and config.face_board_port in ports:
        problems.append((("face_board_port",), f"port {config.face_board_port} is a DYNAMIXEL bus"))
    return problems


def missing_ports(config: RobotConfig) -> list[tuple[str, str]]:
    """(what uses it, port) for each configured serial device that is not present on this machine now."""
    wanted = [(f"bus {name}", bus.port) for name, bus in config.buses.items()]
    if config.face_board_port is not None:
        wanted.append(("the face board", config.face_board_port))
    return [(user, port) for user, port in wanted if not Path(port).exists()]


def validate_robot_config(config: RobotConfig) -> RobotConfig:
    """Run the cross-checks on a configuration built in code; ConfigError lists every problem."""
    problems = check_robot_config(config)
    if problems:
        raise ConfigError("; ".join(f"{format_path(path)}: {message}" for path, message in problems))
    return config


def load_robot_config(source: Path | str, *, source_name: str | None = None) -> RobotConfig:
    """A robot file (Path) or YAML text (str), checked; ConfigFileError names file:line:col and field per problem."""
    document = load_yaml_data(source, source_name=source_name)
    config = model_from_data(document.data, RobotConfig, document.source_map)
    problems = check_robot_config(config)
    if problems:
        source_map: SourceMap = document.source_map
        issues: list[ConfigIssue] = [source_map.issue(path, message) for path, message in problems]
        issues.sort(key=lambda issue: (issue.line, issue.column))
        raise ConfigFileError(issues)
    return config


def example_config_text() -> str:
    """The example robot file shipped with the package."""
    return resources.files("nicol.hardware.real").joinpath(EXAMPLE_CONFIG_NAME).read_text(encoding="utf-8")


# --- NICOL as the facts describe it ------------------------------------------------------------------------------
ARM_MODELS = ("PH54-200-S500-R",) * 2 + ("PH54-100-S500-R",) * 2 + ("PH42-020-S300-R",) * 2
HAND_FIRST_ID: dict[Side, int] = {"right": 30, "left": 40}  # the hand's main board; actuators follow
WRIST_ID_OFFSETS = (2, 3)  # joint7: wrist adduction, joint8: wrist flexion (the RH8D's own rotation is unused)
FINGER_ID_OFFSETS = (4, 5, 6, 7, 8)  # thumb adduction, thumb flexion, index, middle, ring + little
HEAD_IDS = (19, 20)


def default_robot_config(ports: dict[str, str] | None = None) -> RobotConfig:
    """NICOL's defaults: one bus per arm, per hand and for the head; `ports` renames the serial devices."""
    bus_ports = {
        "right_arm": "/dev/ttyUSB0",
        "left_arm": "/dev/ttyUSB1",
        "right_hand": "/dev/ttyUSB2",
        "left_hand": "/dev/ttyUSB3",
        "head": "/dev/ttyUSB4",
    }
    bus_ports.update(ports or {})
    arms: dict[Side, ArmConfig] = {}
    hands: dict[Side, HandConfig] = {}
    for side in SIDES:
        hand_bus, first = f"{side}_hand", HAND_FIRST_ID[side]
        names = arm_joint_names(side)
        joints = [
            JointConfig(name=names[index], bus=f"{side}_arm", id=index + 1, model=ARM_MODELS[index])
            for index in range(6)
        ]
        joints += [
            JointConfig(name=names[6 + index], bus=hand_bus, id=first + offset, model="RH8D-actuator")
            for index, offset in enumerate(WRIST_ID_OFFSETS)
        ]
        arms[side] = ArmConfig(joints=joints)
        dofs = [
            JointConfig(name=dof, bus=hand_bus, id=first + offset, model="RH8D-actuator")
            for dof, offset in zip(HAND_DOF_NAMES, FINGER_ID_OFFSETS, strict=True)
        ]
        hands[side] = HandConfig(dofs=dofs)
    head = HeadConfig(
        joints=[
            JointConfig(name=name, bus="head", id=dxl_id, model="MX-64-2.0")
            for name, dxl_id in zip(HEAD_JOINTS, HEAD_IDS, strict=True)
        ]
    )
    return validate_robot_config(
        RobotConfig(
            buses={name: BusConfig(port=port) for name, port in bus_ports.items()},
            arms=arms,
            hands=hands,
            head=head,
        )
    )
