"""NICOL's parts on the simulator: each implements its interface over the `SimWorld`."""

from __future__ import annotations

import copy
import math
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pybullet
from PIL import Image

from nicol.face import FaceFrame
from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.commands import CommandHandle
from nicol.hardware.errors import CommandError, SimulationError
from nicol.hardware.interfaces import (
    Arm,
    ArmMove,
    Camera,
    FaceDisplay,
    Head,
    HumanSensor,
    HumanState,
    RobotClock,
)
from nicol.hardware.model.camera import CameraModel, PinholeIntrinsics, Rectifier
from nicol.hardware.model.geometry import FACE_DISPLAY_SIZE_M
from nicol.hardware.model.parts import FACE_DISPLAY_LINK, HEAD_JOINTS, Side, arm_joint_names
from nicol.hardware.model.urdf import cached_text_file
from nicol.hardware.safety import ClipReport, JointGuard, JointTrajectory
from nicol.hardware.sim.bodies import matrix_to_quaternion
from nicol.hardware.sim.config import CameraConfig
from nicol.hardware.sim.fisheye import FisheyeRenderer
from nicol.hardware.sim.person import SimPerson
from nicol.hardware.sim.servo import JointServo
from nicol.hardware.sim.world import SimWorld
from nicol.hardware.workspace import EStop, WorkspaceConfig, WorkspaceFence

# Motor strength in the sim [N m]: OpenManipulator-P joints 1-4 (PH54), 5-6 (PH42), the RH8D wrist.
ARM_MAX_FORCE_NM = (160.0, 160.0, 90.0, 90.0, 30.0, 30.0, 8.0, 8.0)
HEAD_MAX_FORCE_NM = (8.0, 8.0)


class SimClock(RobotClock):
    """The physics clock: advancing it steps the world (after `before_advance`: the robot acts on its e-stop)."""

    def __init__(self, world: SimWorld, before_advance: Callable[[], None] | None = None) -> None:
        self.world = world
        self._target_s = world.time_s
        self._before_advance = before_advance

    def now_s(self) -> float:
        return self.world.time_s

    def advance(self, period_s: float) -> None:
        if period_s < 0:
            raise CommandError(f"the clock cannot go back: period {period_s} s")
        if self._before_advance is not None:
            self._before_advance()
        self._target_s += period_s
        self.world.step_until(self._target_s)


class SimArm(Arm):
    """An arm under the real driver's safety: the same limits, speed cap, workspace fence and e-stop."""

    def __init__(
        self,
        world: SimWorld,
        side: Side,
        speed_cap_rad_s: float,
        *,
        estop: EStop | None = None,
        workspace: WorkspaceConfig | None = None,
        on_clip: ClipReport | None = None,
    ) -> None:
        self.side = side
        self.joint_names = arm_joint_names(side)
        lower, upper = world.kinematics.limits(self.joint_names)
        self.guard = JointGuard(f"{side} arm", self.joint_names, lower, upper, speed_cap_rad_s, on_clip)
        self.fence = WorkspaceFence.from_config(side, workspace or WorkspaceConfig())
        self.servo = JointServo(
            world, self.guard, ARM_MAX_FORCE_NM, position_gain=0.3, estop=estop, fence=self.fence.path_refusal
        )

    def read_positions(self) -> FloatArray:
        return self.servo.read()

    def teleport(self, joints_rad: npt.ArrayLike) -> None:
        """Set-up only: put the arm at joint values (clamped to the limits) at once, without physics, and hold."""
        guarded = self.guard.guard_targets(joints_rad)
        self.servo.stop()
        self.servo.world.reset_joints(dict(zip(self.joint_names, guarded.targets_rad.tolist(), strict=True)))
        self.servo.hold()

    def move_to(self, targets_rad: npt.ArrayLike, speed_rad_s: float | None = None) -> CommandHandle[ArmMove]:
        return self.servo.move_to(targets_rad, speed_rad_s)

    def follow(self, trajectory: JointTrajectory) -> CommandHandle[JointTrajectory]:
        return self.servo.follow(trajectory)

    def stop(self) -> None:
        self.servo.stop()


class SimHead(Head):
    def __init__(
        self,
        world: SimWorld,
        speed_cap_rad_s: float,
        *,
        estop: EStop | None = None,
        on_clip: ClipReport | None = None,
    ) -> None:
        self.joint_names = HEAD_JOINTS
        lower, upper = world.kinematics.limits(list(HEAD_JOINTS))
        self.guard = JointGuard("head", list(HEAD_JOINTS), lower, upper, speed_cap_rad_s, on_clip)
        self.servo = JointServo(world, self.guard, HEAD_MAX_FORCE_NM, position_gain=0.3, estop=estop)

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
    # `brow_left` shows on the viewer's left, as `nicol.face.presets` draws them (anger slants down to the middle).
    draw(frame.brow_left, cell, margin)
    draw(frame.brow_right, cell, margin + 8 * cell)
    draw(frame.mouth, size_px - 9 * cell, margin)
    return image


def face_panel_obj(width_m: float, height_m: float) -> str:
    """A flat quad facing +x whose texture coordinates span the whole image, as an OBJ mesh.

    pybullet's box UVs tile a texture per face in a way that shows only a corner of it on a thin panel; this quad
    maps u from -y to +y (the viewer's left to right: `brow_left` first) and v from the bottom up.
    """
    y, z = width_m / 2.0, height_m / 2.0
    return (
        "# the face's LED panel\n"
        f"v 0 {-y!r} {-z!r}\nv 0 {y!r} {-z!r}\nv 0 {y!r} {z!r}\nv 0 {-y!r} {z!r}\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "vn 1 0 0\n"
        "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n"
    )


FACE_PANEL_GAP_M = 0.0005  # the textured quad floats this far in front of the panel box, so it is drawn on top


class SimFace(FaceDisplay):
    """The face frame shown as a texture on a quad over the head's LED panel.

    The quad has no mass and no collision (physics never sees it) and follows the head when a camera renders.
    TinyRenderer ignores `changeTexture`, and pybullet cannot free a texture, so each distinct frame becomes one
    texture (48 kB), loaded the first time a camera sees it and reused after: showing frames costs nothing until a
    picture is taken, and a morph's frames are loaded once however often it plays.
    """

    def __init__(self, world: SimWorld) -> None:
        self.world = world
        self._frame = FaceFrame.blank()
        client = world.client
        thickness_m, width_m, height_m = FACE_DISPLAY_SIZE_M
        self._offset_m = thickness_m / 2.0 + FACE_PANEL_GAP_M
        mesh = cached_text_file(face_panel_obj(width_m, height_m), "face_panel.obj")
        visual = client.createVisualShape(pybullet.GEOM_MESH, fileName=str(mesh), rgbaColor=[1.0, 1.0, 1.0, 1.0])
        self.panel_body = int(client.createMultiBody(0.0, -1, visual, [0.0, 0.0, 0.0]))
        self._placed: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        self._textures: dict[bytes, int] = {}
        self._drawn: bytes | None = None
        world.before_render(self._before_render)
        self._before_render()

    @staticmethod
    def _key(frame: FaceFrame) -> bytes:
        return b"".join(np.packbits(bits).tobytes() for bits in (frame.brow_left, frame.brow_right, frame.mouth))

    def _before_render(self) -> None:
        client = self.world.client
        pose = self.world.frame_pose(FACE_DISPLAY_LINK)
        position = tuple((pose.position_m + self._offset_m * pose.rotation[:, 0]).tolist())
        orientation = tuple(matrix_to_quaternion(pose.rotation))
        if (position, orientation) != self._placed:
            self._placed = (position, orientation)
            client.resetBasePositionAndOrientation(self.panel_body, position, orientation)
        key = self._key(self._frame)
        if key == self._drawn:
            return
        texture = self._textures.get(key)
        if texture is None:
            with tempfile.TemporaryDirectory() as folder:
                path = Path(folder) / "face.png"
                Image.fromarray(face_texture(self._frame)).save(path)
                texture = int(client.loadTexture(str(path)))
            self._textures[key] = texture
        client.changeVisualShape(self.panel_body, -1, textureUniqueId=texture)
        self._drawn = key

    def show(self, frame: FaceFrame) -> CommandHandle[FaceFrame]:
        self._frame = frame
        return CommandHandle.completed("show face", frame)

    @property
    def current(self) -> FaceFrame:
        return self._frame


OVERVIEW_EYE_M = (2.3, 1.45, 1.95)
OVERVIEW_TARGET_M = (0.45, 0.0, 1.0)


class SimCamera(Camera):
    """A camera rendered headless with pybullet's TinyRenderer.

    Three mounts: on a frame (`link`, an optical frame: z ahead, y down), fixed in the world (`fixed_eye_m` looking
    at `fixed_target_m`), or facing a frame (`facing`: `facing_distance_m` out along the frame's x axis, looking
    back at it with the frame's z up; a portrait of the face that follows the head).
    """

    def __init__(
        self,
        world: SimWorld,
        name: str,
        config: CameraConfig,
        link: str | None = None,
        fixed_eye_m: tuple[float, float, float] | None = None,
        fixed_target_m: tuple[float, float, float] | None = None,
        facing: str | None = None,
        facing_distance_m: float = 0.45,
    ) -> None:
        self.world = world
        self.name = name
        self.config = config
        self.width_px = config.width_px
        self.height_px = config.height_px
        self.link = link
        self.fixed = (fixed_eye_m, fixed_target_m)
        self.facing = facing
        self.facing_distance_m = facing_distance_m
        intrinsics = PinholeIntrinsics.from_fov(config.width_px, config.height_px, config.horizontal_fov_rad)
        self._projection = world.client.computeProjectionMatrixFOV(
            math.degrees(intrinsics.vertical_fov_rad), config.width_px / config.height_px, config.near_m, config.far_m
        )

    def view_matrix(self) -> list[float]:
        client = self.world.client
        if self.facing is not None:
            seen = self.world.frame_pose(self.facing)
            centre = seen.position_m
            in_front = centre + self.facing_distance_m * seen.rotation[:, 0]
            return list(client.computeViewMatrix(in_front.tolist(), centre.tolist(), seen.rotation[:, 2].tolist()))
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

    def preview(self, width_px: int) -> Camera:
        """A copy with fewer pixels and the same mount, view and projection: a picture costs a fraction of a frame."""
        if self.width_px <= width_px:
            return self
        smaller = copy.copy(self)
        smaller.width_px, smaller.height_px = width_px, max(1, round(self.height_px * width_px / self.width_px))
        return smaller


class SimFisheyeEye(SimCamera):
    """An eye seen through its fisheye lens: each frame rendered as the fisheye the real eye gives (from a cube of
    pinhole renders, `nicol.hardware.sim.fisheye`), then rectified to the eye's pinhole view as the real eye's
    driver does; `capture_fisheye` gives the fisheye frame itself (what a calibration looks at)."""

    def __init__(self, world: SimWorld, name: str, config: CameraConfig, link: str, model: CameraModel) -> None:
        super().__init__(world, name, config, link=link)
        view = model.rectified_view()
        if model.lens is None or view is None:
            raise SimulationError(f"camera {name}: a fisheye eye needs a lens")
        self.camera_model = model
        self.width_px, self.height_px = model.view.width_px, model.view.height_px
        self.renderer = FisheyeRenderer(world, model.lens, model.resolution_px, config.near_m, config.far_m)
        self.rectifier = Rectifier(view)

    def capture_fisheye(self) -> UInt8Array:
        assert self.link is not None
        pose = self.world.frame_pose(self.link)
        transform = np.eye(4)
        transform[:3, :3], transform[:3, 3] = pose.rotation, pose.position_m
        return self.renderer.render(transform)

    def capture(self) -> UInt8Array:
        return self.rectifier.rectify(self.capture_fisheye())

    def preview(self, width_px: int) -> Camera:
        """The same eye with fewer pixels everywhere: a fisheye frame and its rectified view scaled alike."""
        model = self.camera_model
        if model is None or model.lens is None or self.width_px <= width_px:
            return self
        factor = width_px / self.width_px
        fisheye_px = (max(16, round(model.resolution_px[0] * factor)), max(16, round(model.resolution_px[1] * factor)))
        lens = model.lens.scaled(fisheye_px[0] / model.resolution_px[0], fisheye_px[1] / model.resolution_px[1])
        view_px = (width_px, max(1, round(self.height_px * factor)))
        smaller = CameraModel.fisheye(lens, fisheye_px, model.pose_on_head, view_px, model.view.horizontal_fov_rad)
        assert self.link is not None
        return SimFisheyeEye(self.world, self.name, self.config, self.link, smaller)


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
