"""The camera model of NICOL's cameras: the camera as data, the pinhole view its frames are given in, the eyes' poses.

One model for every reader of a frame: `locate` (described objects), the camera human sensor (a face's box to a
world point), the console, the simulator's and the lab's renderers. A camera is data (`CameraModel`): its lens
(OpenCV's fisheye model, `FisheyeLens`, or none for a pinhole camera), the resolution of its sensor, and where it
sits on the head (`PoseOnHead`, relative to the head link the eye hangs from). Every reader works on a pinhole
picture (`PinholeIntrinsics`) derived from that data: a fisheye eye's frames are rectified to a `RectifiedView`
(the pinhole image looking along the camera's axis, e.g. 640 x 480 over 2.5 rad; `Rectifier` does it, maps made
once) before anything looks at them. `frame_intrinsics` is the one place where a frame's pinhole model is chosen.
An eye's pose comes from the head's joint angles through the head's forward kinematics and the pose on the head.

Pixel conventions: the project's pinhole intrinsics count pixel centres at +0.5; a `FisheyeLens` is given as
OpenCV's calibration gives it (pixel centres at integers).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from nicol.hardware.arrays import FloatArray, UInt8Array
from nicol.hardware.errors import ModelError
from nicol.hardware.model.batch_fk import ChainFK, origin_transform
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES, HEAD_JOINTS
from nicol.hardware.model.table import KinematicsTable, load_table

# NICOL's eye cameras: the horizontal field of view of the rectified image the real eyes give, and the one the
# simulator renders the eyes with (as NICOL's Gazebo model does).
EYE_HORIZONTAL_FOV_RAD = 2.5
# Where the principal point lies from the frame's middle [px, right and down]: the simulator's renderer (an OpenGL
# grid, rows counted from the bottom) puts it half a pixel right and up; a real eye gives it from its calibration.
SIM_PRINCIPAL_OFFSET_PX = (0.5, -0.5)
# The eyes' sensor (See3CAM CU135) and lens: the frames' resolution and the field of view of the fisheye lens.
EYE_SENSOR_RESOLUTION_PX = (4096, 2160)
EYE_FISHEYE_FOV_RAD = math.radians(202.0)
# The rectified picture every reader of an eye's frames works on (and the simulator's pinhole eye renders).
EYE_RECTIFIED_RESOLUTION_PX = (640, 480)
Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class PinholeIntrinsics:
    """A pinhole image: its resolution, focal lengths and principal point [px] (pixel centres at +0.5)."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    @classmethod
    def from_fov(
        cls,
        width_px: int,
        height_px: int,
        horizontal_fov_rad: float,
        principal_offset_px: tuple[float, float] = (0.0, 0.0),
    ) -> PinholeIntrinsics:
        """Square pixels, the principal point `principal_offset_px` from the image's middle."""
        if width_px <= 0 or height_px <= 0:
            raise ModelError(f"a camera image needs a positive size, got {width_px}x{height_px} px")
        if not 0.0 < horizontal_fov_rad < math.pi:
            raise ModelError(
                f"a pinhole camera's horizontal field of view lies in (0, pi) rad, got {horizontal_fov_rad}"
            )
        focal_px = (width_px / 2.0) / math.tan(horizontal_fov_rad / 2.0)
        dx, dy = principal_offset_px
        return cls(width_px, height_px, focal_px, focal_px, width_px / 2.0 + dx, height_px / 2.0 + dy)

    @property
    def horizontal_fov_rad(self) -> float:
        return 2.0 * math.atan((self.width_px / 2.0) / self.fx_px)

    @property
    def vertical_fov_rad(self) -> float:
        """What a renderer's projection (OpenGL's, pybullet's) is given."""
        return 2.0 * math.atan((self.height_px / 2.0) / self.fy_px)

    def directions(self, u_px: FloatArray, v_px: FloatArray) -> FloatArray:
        """Camera-frame directions (N, 3) through pixel coordinates, scaled to depth 1 (z = 1)."""
        return np.stack(
            [(u_px - self.cx_px) / self.fx_px, (v_px - self.cy_px) / self.fy_px, np.ones_like(u_px)], axis=-1
        )

    def pixels(self, local_m: FloatArray) -> FloatArray:
        """Pixel coordinates (N, 2) of camera-frame points (N, 3); points behind the camera get NaN."""
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(local_m[:, 2] > 1e-6, local_m[:, 2], np.nan)
            u = self.fx_px * local_m[:, 0] / z + self.cx_px
            v = self.fy_px * local_m[:, 1] / z + self.cy_px
        return np.stack([u, v], axis=-1)

    def resized(self, width_px: int, height_px: int) -> PinholeIntrinsics:
        """The same view at another resolution: the field of view kept, the principal point as far [px] from the
        middle (a renderer's offset is half a pixel at any size)."""
        if (width_px, height_px) == (self.width_px, self.height_px):
            return self
        offset = (self.cx_px - self.width_px / 2.0, self.cy_px - self.height_px / 2.0)
        return PinholeIntrinsics.from_fov(width_px, height_px, self.horizontal_fov_rad, offset)

    def opencv_matrix(self) -> FloatArray:
        """The 3x3 camera matrix in OpenCV's convention (pixel centres at integers)."""
        return np.array([[self.fx_px, 0.0, self.cx_px - 0.5], [0.0, self.fy_px, self.cy_px - 0.5], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class FisheyeLens:
    """OpenCV's fisheye model (`cv2.fisheye`), as a calibration gives it: focal lengths and principal point [px,
    pixel centres at integers] and the distortion coefficients k1..k4. A ray theta off the axis lands
    theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8) focal lengths from the principal point; rays
    beyond half the lens's field of view give no light."""

    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    k: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    field_of_view_rad: float = EYE_FISHEYE_FOV_RAD

    def __post_init__(self) -> None:
        if not (self.fx_px > 0 and self.fy_px > 0):
            raise ModelError(f"a lens needs positive focal lengths, got fx {self.fx_px}, fy {self.fy_px} px")
        if not 0.0 < self.field_of_view_rad < 2.0 * math.pi:
            raise ModelError(f"a lens's field of view lies in (0, 2 pi) rad, got {self.field_of_view_rad}")

    @classmethod
    def ideal(cls, width_px: int, height_px: int, field_of_view_rad: float = EYE_FISHEYE_FOV_RAD) -> FisheyeLens:
        """An equidistant lens (k = 0) centred on the sensor whose field's circle just fits the sensor's height:
        the simulator's eyes (a real eye's lens comes from its calibration)."""
        focal_px = (height_px / 2.0) / (field_of_view_rad / 2.0)
        return cls(focal_px, focal_px, width_px / 2.0 - 0.5, height_px / 2.0 - 0.5, field_of_view_rad=field_of_view_rad)

    def scaled(self, width_factor: float, height_factor: float) -> FisheyeLens:
        """The lens on a sensor read at another resolution (the same picture, fewer or more pixels)."""
        return FisheyeLens(
            self.fx_px * width_factor,
            self.fy_px * height_factor,
            (self.cx_px + 0.5) * width_factor - 0.5,
            (self.cy_px + 0.5) * height_factor - 0.5,
            self.k,
            self.field_of_view_rad,
        )

    def camera_matrix(self) -> FloatArray:
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])

    def coefficients(self) -> FloatArray:
        return np.array(self.k, dtype=np.float64).reshape(4, 1)

    def _distorted(self, theta: FloatArray) -> FloatArray:
        k1, k2, k3, k4 = self.k
        t2 = theta * theta
        return np.asarray(theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)))), dtype=np.float64)

    def directions(self, u_px: FloatArray, v_px: FloatArray) -> FloatArray:
        """Unit camera-frame directions (..., 3) of the rays seen at pixel coordinates (OpenCV's convention), the
        model carried past 90 degrees off the axis; NaN beyond the lens's field."""
        a, b = (u_px - self.cx_px) / self.fx_px, (v_px - self.cy_px) / self.fy_px
        theta_d = np.hypot(a, b)
        theta = theta_d.copy()
        k1, k2, k3, k4 = self.k
        for _ in range(20 if any(self.k) else 0):  # Newton on theta (1 + k1 theta^2 + ...) = theta_d
            t2 = theta * theta
            slope = 1.0 + t2 * (3 * k1 + t2 * (5 * k2 + t2 * (7 * k3 + t2 * 9 * k4)))
            theta = theta - (self._distorted(theta) - theta_d) / slope
        scale = np.divide(np.sin(theta), theta_d, out=np.ones_like(theta_d), where=theta_d > 1e-12)
        directions = np.stack([a * scale, b * scale, np.cos(theta)], axis=-1)
        directions[theta > self.field_of_view_rad / 2.0] = np.nan
        return directions

    def pixels(self, local_m: FloatArray) -> FloatArray:
        """Pixel coordinates (N, 2, OpenCV's convention) of camera-frame points (N, 3); NaN beyond the field."""
        local = np.atleast_2d(np.asarray(local_m, dtype=np.float64))
        across = np.hypot(local[:, 0], local[:, 1])
        theta = np.arctan2(across, local[:, 2])
        scale = np.divide(self._distorted(theta), across, out=np.zeros_like(across), where=across > 1e-12)
        pixels = np.stack(
            [self.fx_px * local[:, 0] * scale + self.cx_px, self.fy_px * local[:, 1] * scale + self.cy_px], axis=-1
        )
        pixels[theta > self.field_of_view_rad / 2.0] = np.nan
        return pixels


@dataclass(frozen=True)
class PoseOnHead:
    """Where a camera's optical frame (x right, y down, z ahead) sits on the head: translation [m] and rotation
    (roll, pitch, yaw [rad], URDF's convention) relative to the head link the eye hangs from (`EyeModel.mount_link`)."""

    translation_m: Vector3
    rpy_rad: Vector3

    def matrix(self) -> FloatArray:
        return origin_transform(self.translation_m, self.rpy_rad)

    @classmethod
    def from_matrix(cls, transform: FloatArray) -> PoseOnHead:
        rotation = transform[:3, :3]
        pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))
        if abs(math.cos(pitch)) > 1e-9:
            roll = math.atan2(rotation[2, 1], rotation[2, 2])
            yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        else:  # gimbal lock: the roll folds into the yaw
            roll, yaw = 0.0, math.atan2(-rotation[0, 1], rotation[1, 1])
        x, y, z = (float(value) for value in transform[:3, 3])
        return cls((x, y, z), (roll, pitch, yaw))


@dataclass(frozen=True)
class RectifiedView:
    """The pinhole picture rectified from a fisheye camera's frames, looking along the camera's axis with its
    principal point in the middle: the pinhole model of every frame the camera gives."""

    lens: FisheyeLens
    fisheye_resolution_px: tuple[int, int]
    intrinsics: PinholeIntrinsics

    @classmethod
    def looking_ahead(
        cls,
        lens: FisheyeLens,
        fisheye_resolution_px: tuple[int, int],
        resolution_px: tuple[int, int] = EYE_RECTIFIED_RESOLUTION_PX,
        horizontal_fov_rad: float = EYE_HORIZONTAL_FOV_RAD,
    ) -> RectifiedView:
        return cls(lens, fisheye_resolution_px, PinholeIntrinsics.from_fov(*resolution_px, horizontal_fov_rad))

    def maps(self) -> tuple[npt.NDArray[np.int16], npt.NDArray[np.uint16]]:
        """For each rectified pixel, where it lies in the fisheye frame (OpenCV's fixed-point maps, for `cv2.remap`)."""
        first, second = cv2.fisheye.initUndistortRectifyMap(
            self.lens.camera_matrix(),
            self.lens.coefficients(),
            np.eye(3),
            self.intrinsics.opencv_matrix(),
            (self.intrinsics.width_px, self.intrinsics.height_px),
            cv2.CV_16SC2,
        )
        return np.asarray(first, dtype=np.int16), np.asarray(second, dtype=np.uint16)


class Rectifier:
    """Fisheye frames to their `RectifiedView`: the maps are made once, each frame costs one `cv2.remap`."""

    def __init__(self, view: RectifiedView) -> None:
        self.view = view
        self._first, self._second = view.maps()

    def rectify(self, fisheye: UInt8Array) -> UInt8Array:
        height, width = fisheye.shape[:2]
        if (width, height) != self.view.fisheye_resolution_px:
            expected = "x".join(map(str, self.view.fisheye_resolution_px))
            raise ModelError(f"the fisheye frame is {width}x{height} px, its lens was given for {expected} px")
        rectified = cv2.remap(fisheye, self._first, self._second, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
        return np.asarray(rectified, dtype=np.uint8)


@dataclass(frozen=True)
class CameraModel:
    """A camera as data: its lens (None: a pinhole camera whose frames are given as taken), the resolution of its
    sensor, where it sits on the head (None: not on the head), and the pinhole view of the frames it gives (the
    rectified view where it has a lens)."""

    lens: FisheyeLens | None
    resolution_px: tuple[int, int]
    pose_on_head: PoseOnHead | None
    view: PinholeIntrinsics

    @classmethod
    def fisheye(
        cls,
        lens: FisheyeLens,
        resolution_px: tuple[int, int],
        pose_on_head: PoseOnHead | None,
        view_resolution_px: tuple[int, int] = EYE_RECTIFIED_RESOLUTION_PX,
        view_horizontal_fov_rad: float = EYE_HORIZONTAL_FOV_RAD,
    ) -> CameraModel:
        """A fisheye camera; its view derived from the lens: looking along its axis at the given size and field."""
        view = RectifiedView.looking_ahead(lens, resolution_px, view_resolution_px, view_horizontal_fov_rad)
        return cls(lens, resolution_px, pose_on_head, view.intrinsics)

    def rectified_view(self) -> RectifiedView | None:
        return None if self.lens is None else RectifiedView(self.lens, self.resolution_px, self.view)


@dataclass(frozen=True)
class CameraView:
    """A camera where it is: its intrinsics and its optical frame's world pose (position [m]; rotation, columns
    the frame's x right, y down, z ahead in the image)."""

    intrinsics: PinholeIntrinsics
    position_m: FloatArray
    rotation: FloatArray

    @classmethod
    def from_pose(cls, intrinsics: PinholeIntrinsics, pose: FloatArray) -> CameraView:
        """From the optical frame's 4x4 world pose."""
        return cls(intrinsics, np.array(pose[:3, 3], dtype=np.float64), np.array(pose[:3, :3], dtype=np.float64))

    @property
    def width_px(self) -> int:
        return self.intrinsics.width_px

    @property
    def height_px(self) -> int:
        return self.intrinsics.height_px

    @property
    def focal_px(self) -> float:
        """The horizontal focal length: what an object's width in pixels is measured with."""
        return self.intrinsics.fx_px

    def rays(self, u_px: FloatArray, v_px: FloatArray) -> FloatArray:
        """World directions (N, 3) of the rays through pixel coordinates, scaled to depth 1 along the optical axis."""
        return np.asarray(self.intrinsics.directions(u_px, v_px) @ self.rotation.T, dtype=np.float64)

    def unproject(self, u_px: FloatArray, v_px: FloatArray, depth_m: FloatArray | float) -> FloatArray:
        """World points (N, 3) seen at pixel coordinates, `depth_m` ahead along the optical axis."""
        depth = np.asarray(depth_m, dtype=np.float64).reshape(-1, 1)
        return np.asarray(self.position_m + depth * self.rays(u_px, v_px), dtype=np.float64)

    def project(self, points_m: FloatArray) -> FloatArray:
        """Pixel coordinates (N, 2) of world points; points behind the camera get NaN."""
        return self.intrinsics.pixels((np.atleast_2d(points_m) - self.position_m) @ self.rotation)


def _mount_link(table: KinematicsTable, frame: str) -> str:
    """The moving link a frame hangs from: the child of the last revolute joint on its way from the root."""
    revolute = [joint for joint in table.chain(table.root_link, frame) if joint.is_revolute]
    if not revolute:
        raise ModelError(f"{frame!r} hangs on no joint")
    return revolute[-1].child


class EyeModel:
    """The eye cameras' poses from the head joints (forward kinematics of the kinematics table).

    An eye sits where the robot model puts it, or where a camera's data puts it on the head (`PoseOnHead`, relative
    to `mount_link`: the head link the eye frame hangs from)."""

    def __init__(self, table: KinematicsTable | None = None) -> None:
        table = table or load_table()
        self._chains = {eye: ChainFK(frame, table) for eye, frame in EYE_CAMERA_FRAMES.items()}
        for eye, chain in self._chains.items():
            if tuple(chain.joint_names) != HEAD_JOINTS:
                raise ModelError(f"the {eye} frame should hang on {HEAD_JOINTS}, not {chain.joint_names}")
        self._mount_links = {eye: _mount_link(table, frame) for eye, frame in EYE_CAMERA_FRAMES.items()}
        self._mounts = {eye: ChainFK(link, table) for eye, link in self._mount_links.items()}

    def _chain(self, eye: str) -> ChainFK:
        chain = self._chains.get(eye)
        if chain is None:
            raise ModelError(f"{eye!r} is not an eye camera; choose {', '.join(self._chains)}")
        return chain

    def mount_link(self, eye: str) -> str:
        self._chain(eye)
        return self._mount_links[eye]

    def model_pose_on_head(self, eye: str) -> PoseOnHead:
        """Where the robot model puts the eye on its head link (the simulator's eye sits exactly there)."""
        head_rad = np.zeros(len(HEAD_JOINTS))
        self._chain(eye)
        mount = self._mounts[eye].forward(head_rad)
        return PoseOnHead.from_matrix(np.linalg.inv(mount) @ self._chain(eye).forward(head_rad))

    def mount_pose(self, eye: str, head_rad: Sequence[float] | FloatArray) -> FloatArray:
        """The head link the eye hangs from (4x4, world) at the head's angles (yaw, pitch): what a calibration of
        the eye's pose on the head measures from."""
        self._chain(eye)
        return self._mounts[eye].forward(np.asarray(head_rad, dtype=np.float64))

    def pose(self, eye: str, head_rad: Sequence[float] | FloatArray, on_head: PoseOnHead | None = None) -> FloatArray:
        """The eye's optical frame (4x4, world) at the head's angles (yaw, pitch): where the model puts it, or
        `on_head` on its head link."""
        head = np.asarray(head_rad, dtype=np.float64)
        if on_head is None:
            return self._chain(eye).forward(head)
        return np.asarray(self.mount_pose(eye, head) @ on_head.matrix(), dtype=np.float64)

    def view(
        self,
        eye: str,
        head_rad: Sequence[float] | FloatArray,
        intrinsics: PinholeIntrinsics,
        on_head: PoseOnHead | None = None,
    ) -> CameraView:
        return CameraView.from_pose(intrinsics, self.pose(eye, head_rad, on_head))

    def camera_view(
        self, eye: str, camera: object, head_rad: Sequence[float] | FloatArray, width_px: int, height_px: int
    ) -> CameraView:
        """The view of a frame an eye camera gave: its pinhole model (`frame_intrinsics`) where its data puts it."""
        model = camera_model_of(camera)
        on_head = None if model is None else model.pose_on_head
        return self.view(eye, head_rad, frame_intrinsics(camera, width_px, height_px), on_head)


def camera_model_of(camera: object) -> CameraModel | None:
    """A camera's data, where it has any (every robot's eyes do; a stand-in camera of a test may not)."""
    model = getattr(camera, "camera_model", None)
    return model if isinstance(model, CameraModel) else None


def frame_intrinsics(
    camera: object, width_px: int, height_px: int, horizontal_fov_rad: float | None = None
) -> PinholeIntrinsics:
    """The pinhole model of a frame a camera gave, for every reader of its frames (`locate`, the human sensor, the
    console): the view its data derives (`CameraModel.view`: a fisheye eye's rectified view), at the frame's size.

    A camera without data (a stand-in): the horizontal field of view of its configuration where it has one, else
    NICOL's eye, the principal point where the simulator's renderer puts it. `horizontal_fov_rad`, where a reader's
    configuration gives one, overrides the field of view."""
    model = camera_model_of(camera)
    if model is not None:
        view = model.view.resized(width_px, height_px)
        if horizontal_fov_rad is None:
            return view
        offset = (view.cx_px - width_px / 2.0, view.cy_px - height_px / 2.0)
        return PinholeIntrinsics.from_fov(width_px, height_px, horizontal_fov_rad, offset)
    if horizontal_fov_rad is None:
        config = getattr(camera, "config", None)
        value = getattr(config, "horizontal_fov_rad", None)
        horizontal_fov_rad = float(value) if isinstance(value, int | float) else EYE_HORIZONTAL_FOV_RAD
    return PinholeIntrinsics.from_fov(width_px, height_px, horizontal_fov_rad, SIM_PRINCIPAL_OFFSET_PX)
