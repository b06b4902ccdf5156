"""NICOL's parts on the simulator: each implements its interface over the `SimWorld`."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pybullet
from PIL import Image

from nicol.face import FaceFrame
from nicol.hardware.commands import CommandHandle
from nicol.hardware.errors import CommandError
from nicol.hardware.interfaces import (
    Arm,
    ArmMove,
    Camera,
    Clock,
    FaceDisplay,
    Head,
    HumanSensor,
    HumanState,
    UInt8Array,
)
from nicol.hardware.model.parts import HEAD_JOINTS, Side, arm_joint_names
from nicol.hardware.safety import JointGuard, JointTrajectory
from nicol.hardware.sim.config import CameraConfig
from nicol.hardware.sim.person import SimPerson
from nicol.hardware.sim.servo import JointServo
from nicol.hardware.sim.world import SimWorld

FloatArray = npt.NDArray[np.float64]

# Motor strength in the sim [N m]: OpenManipulator-P joints 1-4 (PH54), 5-6 (PH42), the RH8D wrist.
ARM_MAX_FORCE_NM = (160.0, 160.0, 90.0, 90.0, 30.0, 30.0, 8.0, 8.0)
HEAD_MAX_FORCE_NM = (8.0, 8.0)


class SimClock(Clock):
    """The physics clock: advancing it steps the world."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._target_s = world.time_s

    def now_s(self) -> float:
        return self.world.time_s

    def advance(self, period_s: float) -> None:
        if period_s < 0:
            raise CommandError(f"the clock cannot go back: period {period_s} s")
        self._target_s += period_s
        self.world.step_until(self._target_s)


class SimArm(Arm):
    def __init__(self, world: SimWorld, side: Side, speed_cap_rad_s: float) -> None:
        self.side = side
        self.joint_names = arm_joint_names(side)
        lower, upper = world.kinematics.limits(self.joint_names)
        self.guard = JointGuard(f"{side} arm", self.joint_names, lower, upper, speed_cap_rad_s)
        self.servo = JointServo(world, self.guard, ARM_MAX_FORCE_NM, position_gain=0.3)

    def read_positions(self) -> FloatArray:
        return self.servo.read()

    def move_to(self, targets_rad: npt.ArrayLike, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        return self.servo.move_to(targets_rad, speed_rad_s)

    def follow(self, trajectory: JointTrajectory) -> CommandHandle[JointTrajectory]:
        return self.servo.follow(trajectory)

    def stop(self) -> None:
        self.servo.stop()


class SimHead(Head):
    def __init__(self, world: SimWorld, speed_cap_rad_s: float) -> None:
        self.joint_names = HEAD_JOINTS
        lower, upper = world.kinematics.limits(list(HEAD_JOINTS))
        self.guard = JointGuard("head", list(HEAD_JOINTS), lower, upper, speed_cap_rad_s)
        self.servo = JointServo(world, self.guard, HEAD_MAX_FORCE_NM, position_gain=0.3)

    def read(self) -> FloatArray:
        return self.servo.read()

    def move_to(self, yaw_rad: float, pitch_rad: float, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        return self.servo.move_to([yaw_rad, pitch_rad], speed_rad_s)

    def stop(self) -> None:
        self.servo.stop()


FACE_TEXTURE_PX = 128
_SHELL_RGB = np.array([238, 232, 220], dtype=np.uint8)
_LED_ON_RGB = np.array([255, 128, 16], dtype=np.uint8)
_LED_OFF_RGB = np.array([224, 214, 198], dtype=np.uint8)


def face_texture(frame: FaceFrame, size_px: int = FACE_TEXTURE_PX) -> UInt8Array:
    """The LED panel as an RGB image: the two brows side by side on top, the mouth below, the eye band between."""
    image = np.empty((size_px, size_px, 3), dtype=np.uint8)
    image[:] = _SHELL_RGB
    cell = size_px // 20  # 16 mouth columns plus margins span the width

    def draw(bitmap: npt.NDArray[np.bool_], top: int, left: int) -> None:
        for row, column in np.ndindex(bitmap.shape):
            y, x = top + row * cell, left + column * cell
            image[y + 1 : y + cell, x + 1 : x + cell] = _LED_ON_RGB if bitmap[row, column] else _LED_OFF_RGB

    margin = (size_px - 16 * cell) // 2
    draw(frame.brow_right, cell, margin)  # the robot's right brow is on the viewer's left
    draw(frame.brow_left, cell, margin + 8 * cell)
    draw(frame.mouth, size_px - 9 * cell, margin)
    return image


class SimFace(FaceDisplay):
    """The face frame shown as a texture on the head's LED panel."""

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._frame = FaceFrame.blank()
        ref = world.bodies.link("face_display_link")
        self._texture: int | None = None
        self._display = ref
        self._show_texture()

    def _show_texture(self) -> None:
        image = face_texture(self._frame)
        client = self.world.client
        if self._texture is None:
            with tempfile.TemporaryDirectory() as folder:
                path = Path(folder) / "face.png"
                Image.fromarray(image).save(path)
                self._texture = int(client.loadTexture(str(path)))
            client.changeVisualShape(self._display.body, self._display.index, textureUniqueId=self._texture)
        else:
            client.changeTexture(self._texture, image.flatten().tolist(), image.shape[1], image.shape[0])

    def show(self, frame: FaceFrame) -> CommandHandle[FaceFrame]:
        self._frame = frame
        self._show_texture()
        return CommandHandle.completed("show face", frame)

    @property
    def current(self) -> FaceFrame:
        return self._frame


OVERVIEW_EYE_M = (2.3, 1.45, 1.95)
OVERVIEW_TARGET_M = (0.45, 0.0, 1.0)


class SimCamera(Camera):
    """A camera rendered headless with pybullet's TinyRenderer: on a link (optical frame: z ahead, y down) or fixed."""

    def __init__(
        self,
        world: SimWorld,
        name: str,
        config: CameraConfig,
        link: str | None = None,
        fixed_eye_m: tuple[float, float, float] | None = None,
        fixed_target_m: tuple[float, float, float] | None = None,
    ) -> None:
        self.world = world
        self.name = name
        self.config = config
        self.width_px = config.width_px
        self.height_px = config.height_px
        self.link = link
        self.fixed = (fixed_eye_m, fixed_target_m)
        aspect = config.width_px / config.height_px
        vertical_fov_deg = math.degrees(2.0 * math.atan(math.tan(config.horizontal_fov_rad / 2.0) / aspect))
        self._projection = world.client.computeProjectionMatrixFOV(
            vertical_fov_deg, aspect, config.near_m, config.far_m
        )

    def view_matrix(self) -> list[float]:
        client = self.world.client
        if self.link is None:
            eye, target = self.fixed
            assert eye is not None and target is not None
            return list(client.computeViewMatrix(list(eye), list(target), [0.0, 0.0, 1.0]))
        pose = self.world.frame_pose(self.link)
        ahead, down = pose.rotation[:, 2], pose.rotation[:, 1]
        eye_m = pose.position_m
        return list(client.computeViewMatrix(eye_m.tolist(), (eye_m + ahead).tolist(), (-down).tolist()))

    def capture(self) -> UInt8Array:
        self.world.prepare_render()
        _, _, rgba, _, _ = self.world.client.getCameraImage(
            self.width_px,
            self.height_px,
            self.view_matrix(),
            self._projection,
            renderer=pybullet.ER_TINY_RENDERER,
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
        )
        pixels = np.asarray(rgba, dtype=np.uint8).reshape(self.height_px, self.width_px, 4)
        return np.ascontiguousarray(pixels[:, :, :3])


class SimHumanSensor(HumanSensor):
    """Where the simulated person's head and hand are, straight from the simulator."""

    def __init__(self, world: SimWorld, person: SimPerson | None) -> None:
        self.world = world
        self.person = person

    def sense(self) -> HumanState:
        if self.person is None:
            return HumanState(self.world.time_s, None, {})
        return HumanState(
            self.world.time_s,
            self.person.head_position_m.copy(),
            {"right": self.person.hand_position_m.copy()},
            self.person.holding,
        )
