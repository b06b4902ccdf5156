"""`nicol-app camera capture | calibrate | extrinsics`: calibrating an eye and writing its robot.yaml fragments.

`capture` saves raw (never rectified) frames from a camera of the robot's configuration, at head angles the
operator sets; `calibrate` fits the lens (OpenCV's fisheye model) to chessboard pictures; `extrinsics` finds where
the eye sits on the head from pictures of a board lying at a known place, taken at known head angles. The
computation is `nicol.skills.vision.calibration`'s; each command writes the fragment of robot.yaml it found
(`cameras: NAME: ...`, in the schema `nicol.hardware.real.config` reads) to stdout or `--out`. A picture that cannot
be used is one line naming it and why; a calibration that cannot be made is one line and exit 2.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from pydantic import BaseModel, ConfigDict, Field
from rich.console import Console
from ruamel.yaml import YAML

from nicol.config.errors import ConfigError, NicolError, one_line
from nicol.config.loader import load_yaml_data, model_from_data
from nicol.hardware.arrays import UInt8Array
from nicol.hardware.model.camera import EYE_FISHEYE_FOV_RAD, EyeModel, FisheyeLens, PoseOnHead
from nicol.hardware.model.parts import EYE_CAMERA_FRAMES
from nicol.hardware.real.config import FisheyeLensConfig, PoseOnHeadConfig
from nicol.skills.vision.calibration import (
    BoardPlacement,
    Chessboard,
    EyePose,
    HeadView,
    LensCalibration,
    UnusedView,
    board_views,
    calibrate_lens,
    locate_eye,
)

camera_app = typer.Typer(no_args_is_help=True)
_console = Console(highlight=False, emoji=False)
_stderr = Console(stderr=True, highlight=False, emoji=False)

CameraOption = Annotated[str, typer.Option("--camera", help="the camera's name in robot.yaml (left_eye, right_eye)")]
BoardOption = Annotated[
    str,
    typer.Option("--board", help="the chessboard's inner corners, COLUMNSxROWS as OpenCV counts (9x6: 10 x 7 squares)"),
]
SquareOption = Annotated[float, typer.Option("--square-mm", help="edge of one printed square [mm], measured")]
OutOption = Annotated[Path | None, typer.Option("--out", help="write the robot.yaml fragment here (default: stdout)")]
PicturesArgument = Annotated[
    list[Path], typer.Argument(help="pictures of the board (PNG, JPEG), as the camera took them")
]


def parse_board(text: str, square_mm: float) -> Chessboard:
    """`9x6` and 25 -> the chessboard (inner corners along x and y, a square's edge)."""
    parts = text.lower().split("x")
    try:
        columns, rows = (int(part) for part in parts)
    except ValueError:
        raise ConfigError(f"expected COLUMNSxROWS of inner corners (e.g. 9x6), got {text!r}", field="--board") from None
    if not (2 <= columns <= 40 and 2 <= rows <= 40):
        raise ConfigError(f"a board has 2 to 40 inner corners each way, got {text!r}", field="--board")
    if not 1.0 <= square_mm <= 500.0:
        raise ConfigError(f"a square's edge lies within 1..500 mm, got {square_mm:g}", field="--square-mm")
    return Chessboard((columns, rows), square_mm / 1000.0)


def _numbers(text: str, count: int, field: str, example: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count or not all(math.isfinite(value) for value in values):
        raise ConfigError(f"expected {example}, got {text!r}", field=field)
    return values


def parse_head_poses(given: Sequence[str], pictures: int) -> list[tuple[float, float]]:
    """One head pose (yaw, pitch) [rad] per picture: one `YAW,PITCH` for all, or one per picture in order."""
    if len(given) not in (1, pictures):
        raise ConfigError(
            f"give one head pose for all pictures or one per picture ({pictures}), got {len(given)}", field="--head"
        )
    poses = []
    for text in given:
        yaw, pitch = _numbers(text, 2, "--head", "YAW,PITCH in rad (e.g. 0.0,0.9)")
        poses.append((yaw, pitch))
    return poses * pictures if len(poses) == 1 else poses


def parse_board_pose(text: str) -> BoardPlacement:
    """`X,Y,Z,YAW` [m, m, m, rad] -> where the board's middle lies in the world and its yaw."""
    x, y, z, yaw = _numbers(text, 4, "--board-pose", "X,Y,Z,YAW in m and rad (e.g. 0.55,0.05,0.804,0.25)")
    return BoardPlacement((x, y, z), yaw)


def _check_camera(camera: str, eye: bool) -> None:
    if eye and camera not in EYE_CAMERA_FRAMES:
        raise ConfigError(f"only an eye sits on the head: choose {' or '.join(EYE_CAMERA_FRAMES)}", field="--camera")
    if not camera or not camera.replace("_", "").isalnum():
        raise ConfigError(f"a camera's name is letters, digits and _, got {camera!r}", field="--camera")


def read_pictures(paths: Sequence[Path]) -> tuple[list[tuple[str, UInt8Array]], list[UnusedView]]:
    """The pictures that can be read, and one line for each that cannot (missing, not a picture, too large)."""
    from nicol.skills.vision.pictures import read_picture

    frames: list[tuple[str, UInt8Array]] = []
    unused: list[UnusedView] = []
    for path in paths:
        try:
            frames.append((str(path), read_picture(path)))
        except NicolError as error:
            text = one_line(error)
            prefix = f"{path}: "
            unused.append(UnusedView(str(path), text[len(prefix) :] if text.startswith(prefix) else text))
    return frames, unused


def _print_unused(unused: Sequence[UnusedView]) -> None:
    for item in unused:
        _stderr.print(f"{item.name}: not used: {item.reason}", soft_wrap=True, markup=False)


def _dump(fragment: dict[str, Any], comment: Sequence[str]) -> str:
    yaml = YAML(typ="safe", pure=True)
    yaml.default_flow_style = False
    buffer = io.StringIO()
    yaml.dump(fragment, buffer)
    return "".join(f"# {line}\n" for line in comment) + buffer.getvalue()


def _write(text: str, out: Path | None) -> None:
    if out is None:
        typer.echo(text, nl=False)
        return
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"cannot be written: {error.strerror or error}", source=str(out)) from None
    _console.print(f"wrote {out}", soft_wrap=True, markup=False)


def lens_fragment(camera: str, calibration: LensCalibration) -> dict[str, Any]:
    """`cameras: CAMERA: {width_px, height_px, lens}` as robot.yaml holds it (checked by its own model)."""
    lens = calibration.lens
    k1, k2, k3, k4 = (round(value, 8) for value in lens.k)
    config = FisheyeLensConfig(
        fx_px=round(lens.fx_px, 4),
        fy_px=round(lens.fy_px, 4),
        cx_px=round(lens.cx_px, 4),
        cy_px=round(lens.cy_px, 4),
        k1=k1,
        k2=k2,
        k3=k3,
        k4=k4,
        field_of_view_rad=round(lens.field_of_view_rad, 6),
    )
    width, height = calibration.resolution_px
    return {"cameras": {camera: {"width_px": width, "height_px": height, "lens": config.model_dump()}}}


def pose_fragment(camera: str, pose: PoseOnHead) -> dict[str, Any]:
    """`cameras: CAMERA: {pose_on_head}` as robot.yaml holds it (checked by its own model)."""
    x, y, z = (round(value, 6) for value in pose.translation_m)
    roll, pitch, yaw = (round(value, 7) for value in pose.rpy_rad)
    config = PoseOnHeadConfig(translation_m=(x, y, z), rpy_rad=(roll, pitch, yaw))
    dumped = config.model_dump()
    return {"cameras": {camera: {"pose_on_head": {key: list(value) for key, value in dumped.items()}}}}


@camera_app.command("calibrate")
def calibrate(
    pictures: PicturesArgument,
    camera: CameraOption = "left_eye",
    board: BoardOption = "9x6",
    square_mm: SquareOption = 25.0,
    field_of_view_deg: Annotated[
        float, typer.Option("--field-of-view-deg", help="what the lens sees [degrees]: where the calibration starts")
    ] = math.degrees(EYE_FISHEYE_FOV_RAD),
    out: OutOption = None,
) -> None:
    """Fit the camera's fisheye lens (OpenCV's model) to chessboard pictures and write its robot.yaml fragment."""
    _check_camera(camera, eye=False)
    chessboard = parse_board(board, square_mm)
    if not 10.0 <= field_of_view_deg <= 300.0:
        raise ConfigError(f"must lie within 10..300 degrees, got {field_of_view_deg:g}", field="--field-of-view-deg")
    frames, unreadable = read_pictures(pictures)
    views, unused, resolution = board_views(frames, chessboard)
    _print_unused([*unreadable, *unused])
    if resolution is None:
        raise ConfigError("none of the pictures could be read")
    calibration = calibrate_lens(views, chessboard, resolution, math.radians(field_of_view_deg))
    _print_unused(calibration.unused)
    lens = calibration.lens
    for name, rms in calibration.view_rms_px.items():
        _console.print(f"{name}: {rms:.3f} px RMS", soft_wrap=True, markup=False)
    _console.print(
        f"{camera}: lens at {resolution[0]}x{resolution[1]} px from {len(calibration.view_rms_px)} views: "
        f"fx {lens.fx_px:.3f} px, fy {lens.fy_px:.3f} px, principal point ({lens.cx_px:.2f}, {lens.cy_px:.2f}) px, "
        f"k {' '.join(f'{value:+.5f}' for value in lens.k)}; reprojection {calibration.rms_px:.3f} px RMS",
        soft_wrap=True,
        markup=False,
    )
    comment = [
        f"{camera}'s lens: nicol-app camera calibrate, {len(calibration.view_rms_px)} views, "
        f"reprojection {calibration.rms_px:.3f} px RMS",
        f"paste under cameras.{camera} of robot.yaml (keep its device); the lens holds at width_px x height_px",
    ]
    _write(_dump(lens_fragment(camera, calibration), comment), out)


class _CalibratedCamera(BaseModel):
    """What extrinsics needs of a camera entry (a robot.yaml's or a calibrate fragment's): its lens and size."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    width_px: int = Field(gt=0, le=8192)
    height_px: int = Field(gt=0, le=8192)
    lens: FisheyeLensConfig


def load_lens(path: Path, camera: str) -> tuple[FisheyeLens, tuple[int, int]]:
    """A camera's calibrated lens and the resolution it holds at, from robot.yaml or a `calibrate` fragment."""
    document = load_yaml_data(path)
    data = document.data
    cameras = data.get("cameras") if isinstance(data, dict) else None
    if not isinstance(cameras, dict) or not isinstance(cameras.get(camera), dict):
        raise document.source_map.error(("cameras",), f"no camera {camera!r} here (calibrate it first)")
    entry = model_from_data(cameras[camera], _CalibratedCamera, document.source_map.within(("cameras", camera)))
    return entry.lens.lens(), (entry.width_px, entry.height_px)


def _report_pose(camera: str, found: EyePose, eyes: EyeModel) -> None:
    for view in found.views:
        _console.print(
            f"{view.name}: {view.spread_mm:.1f} mm and {view.spread_deg:.2f} degrees from the combined pose, "
            f"reprojection {view.reprojection_px:.3f} px RMS",
            soft_wrap=True,
            markup=False,
        )
    model = eyes.model_pose_on_head(camera).matrix()
    pose = found.pose_on_head
    gap_mm = 1000.0 * math.dist(model[:3, 3], pose.matrix()[:3, 3])
    x, y, z = pose.translation_m
    roll, pitch, yaw = pose.rpy_rad
    _console.print(
        f"{camera} on {found.mount_link} from {len(found.views)} pictures: at ({x:.4f}, {y:.4f}, {z:.4f}) m, rpy "
        f"({roll:.4f}, {pitch:.4f}, {yaw:.4f}) rad; reprojection {found.reprojection_px:.3f} px RMS; "
        f"{gap_mm:.1f} mm from where the robot model has it",
        soft_wrap=True,
        markup=False,
    )


@camera_app.command("extrinsics")
def extrinsics(
    pictures: PicturesArgument,
    lens_file: Annotated[
        Path, typer.Option("--lens", help="robot.yaml or a `camera calibrate` fragment with the camera's lens")
    ],
    board_pose: Annotated[
        str,
        typer.Option(
            "--board-pose",
            help="X,Y,Z,YAW [m, rad]: the middle of the board's inner corners in the world (z: its printed face), "
            "its x (the first count of --board) turned YAW from the world's x",
        ),
    ],
    head: Annotated[
        list[str],
        typer.Option("--head", help="head YAW,PITCH [rad] of the pictures: one for all, or one per picture in order"),
    ],
    camera: CameraOption = "left_eye",
    board: BoardOption = "9x6",
    square_mm: SquareOption = 25.0,
    out: OutOption = None,
) -> None:
    """Find where the eye sits on the head (pose_on_head) from pictures of a board lying at a known place, each
    taken at known head angles, and write its robot.yaml fragment."""
    _check_camera(camera, eye=True)
    chessboard = parse_board(board, square_mm)
    placement = parse_board_pose(board_pose)
    heads = parse_head_poses(head, len(pictures))
    lens, lens_resolution = load_lens(lens_file, camera)
    frames, unreadable = read_pictures(pictures)
    head_of = dict(zip((str(path) for path in pictures), heads, strict=True))
    sized = [(name, frame) for name, frame in frames if (frame.shape[1], frame.shape[0]) == lens_resolution]
    wrong_size = [
        UnusedView(
            name,
            f"{frame.shape[1]}x{frame.shape[0]} px, another size than the lens's "
            f"({lens_resolution[0]}x{lens_resolution[1]})",
        )
        for name, frame in frames
        if (frame.shape[1], frame.shape[0]) != lens_resolution
    ]
    views, unused, _ = board_views(sized, chessboard)
    _print_unused([*unreadable, *wrong_size, *unused])
    eyes = EyeModel()
    found = locate_eye(
        [HeadView(view, head_of[view.name]) for view in views], chessboard, placement, lens, camera, eyes
    )
    _print_unused(found.unused)
    _report_pose(camera, found, eyes)
    comment = [
        f"{camera}'s pose on its head link ({found.mount_link}): nicol-app camera extrinsics, {len(found.views)} "
        f"pictures, reprojection {found.reprojection_px:.3f} px RMS",
        f"paste under cameras.{camera} of robot.yaml",
    ]
    _write(_dump(pose_fragment(camera, found.pose_on_head), comment), out)


@camera_app.command("capture")
def capture(
    robot_config: Annotated[Path, typer.Option("--robot-config", help="robot.yaml naming the camera's device")],
    out_dir: Annotated[Path, typer.Option("--out", help="folder the pictures are written to (made if missing)")],
    camera: CameraOption = "left_eye",
    count: Annotated[int, typer.Option("--count", help="pictures per head pose")] = 1,
    head: Annotated[
        list[str] | None,
        typer.Option("--head", help="head YAW,PITCH [rad] to take pictures at, in order (the operator sets each)"),
    ] = None,
    settle_frames: Annotated[
        int, typer.Option("--settle-frames", help="frames dropped before each pose's pictures (the device's buffer)")
    ] = 5,
    no_prompt: Annotated[bool, typer.Option("--no-prompt", help="do not wait for Enter before each head pose")] = False,
) -> None:
    """Take raw (never rectified) pictures through the camera's driver, for `camera calibrate` and `camera
    extrinsics`. The head is the operator's to set: before each --head pose the command waits for Enter."""
    from nicol.hardware.real.camera import OpenCvCamera
    from nicol.hardware.real.config import load_robot_config

    _check_camera(camera, eye=False)
    if not 1 <= count <= 1000:
        raise ConfigError(f"must lie within 1..1000, got {count}", field="--count")
    if not 0 <= settle_frames <= 100:
        raise ConfigError(f"must lie within 0..100, got {settle_frames}", field="--settle-frames")
    poses: list[tuple[float, float] | None] = list(parse_head_poses(head, len(head))) if head else [None]
    config = load_robot_config(robot_config)
    device = config.cameras.get(camera)
    if device is None:
        known = ", ".join(config.cameras) or "none"
        raise ConfigError(f"no camera {camera!r} under cameras (configured: {known})", source=str(robot_config))
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError("is not a folder", source=str(out_dir), field="--out")
    names = [out_dir / f"{camera}_{index:03d}.png" for index in range(len(poses) * count)]
    taken = [name for name in names if name.exists()]
    if taken:
        raise ConfigError(f"{taken[0]} is already there: choose another folder", field="--out")
    out_dir.mkdir(parents=True, exist_ok=True)
    driver = OpenCvCamera(camera, device)
    driver.open()
    written: list[tuple[Path, tuple[float, float] | None]] = []
    try:
        for pose in poses:
            if pose is not None and not no_prompt:
                typer.prompt(
                    f"put the head at yaw {pose[0]:g}, pitch {pose[1]:g} rad, then press Enter",
                    default="",
                    show_default=False,
                )
            for _ in range(settle_frames):
                driver.capture_raw()
            for _ in range(count):
                path = names[len(written)]
                _save_png(path, driver.capture_raw())
                written.append((path, pose))
                at = "" if pose is None else f" at head {pose[0]:g},{pose[1]:g}"
                _console.print(f"wrote {path}{at}", soft_wrap=True, markup=False)
    finally:
        driver.close()
    if head:
        heads = " ".join(f"--head {pose[0]:g},{pose[1]:g}" for _, pose in written if pose is not None)
        files = " ".join(str(path) for path, _ in written)
        _console.print(
            f"next: nicol-app camera extrinsics --camera {camera} --lens LENS.yaml --board ... --square-mm ... "
            f"--board-pose X,Y,Z,YAW {heads} {files}",
            soft_wrap=True,
            markup=False,
        )


def _save_png(path: Path, rgb: UInt8Array) -> None:
    import cv2

    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise ConfigError("cannot be written", source=str(path))
